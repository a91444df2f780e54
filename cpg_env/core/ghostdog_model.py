"""The GhostDog model's names and figures in one place, the loading of its MJCF, and its own bound.

The MJCF lives in ``cpg_env/assets/ghostdog.xml``. Every leg array here is in :data:`LEGS` order.

Why the model looks the way it does (knee directions, splayed femurs, hip servo gains): a sweep
over the free design choices, scored on the GhostDog bound (1.7 Hz) and a 1 Hz trot, each run for
20 s from the stand pose. Dog-like knees (front pointing back, hind pointing forward) were the only
combination that both walked forward; feet under the hips rolled over in the trot, so the femurs
splay outward; hips mounted near the bottom of the body keep the belly off the floor in the bound.
"""

from __future__ import annotations

import logging
import math
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np

from cpg_env.core.gaits import LEGS

MUJOCO_LOGGER = logging.getLogger("cpg_env.mujoco")
"""Where MuJoCo's warnings go (as WARNING records), instead of a MUJOCO_LOG.TXT in the working directory."""


def _mujoco_warning(message: str) -> None:
    MUJOCO_LOGGER.warning("MuJoCo: %s", message.strip())


# MuJoCo's default handler prints a warning and appends it to MUJOCO_LOG.TXT in whatever directory
# the user runs from. A process-wide setting, so one that a caller has installed is left alone.
if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(_mujoco_warning)

FRONT_LEGS: tuple[int, ...] = (0, 3)
"""Indices of LF and RF in :data:`LEGS`."""
HIND_LEGS: tuple[int, ...] = (1, 2)
"""Indices of LH and RH in :data:`LEGS`."""

ASSETS_DIR: Path = Path(str(files("cpg_env") / "assets"))
DEFAULT_XML = "ghostdog.xml"

# Names in the MJCF.
TORSO_BODY = "torso"
PELVIS_BODY = "pelvis"
FLOOR_GEOM = "floor"
SPINE = "spine"
STAND_KEYFRAME = "stand"
BODY_TOUCH_SENSORS = ("torso", "head", "pelvis")
"""Touch sensors (``<name>_touch``) enclosing the geoms whose floor contact means a fall."""
POWER_ACTUATORS = (*(f"{leg}_hip" for leg in LEGS), SPINE)
"""Actuators whose |torque x speed| is the mechanical power; each has ``<name>_torque`` and
``<name>_speed`` sensors."""

HIP_RANGE_RAD: tuple[float, float] = (-math.pi / 2, math.pi / 2)
SPINE_RANGE_RAD: tuple[float, float] = (-0.6, 0.6)

# Leg geometry, as written in the MJCF.
FEMUR_LENGTH_M = 0.14
FEMUR_SPLAY_M = 0.07
"""How far outward the femur reaches over its length (a 30 degree splay)."""
TIBIA_LENGTH_M = 0.14
FOOT_RADIUS_M = 0.04
KNEE_REST_RAD = 0.7
KNEE_STIFFNESS_NM_PER_RAD = 25.0

LEG_LENGTH_M: float = (
    math.sqrt(FEMUR_LENGTH_M**2 - FEMUR_SPLAY_M**2) + TIBIA_LENGTH_M * math.cos(KNEE_REST_RAD) + FOOT_RADIUS_M
)
"""Hip to foot bottom, vertically, standing with hips at 0 and knees at rest (for Froude numbers)."""

GHOSTDOG_FREQUENCY_HZ = 1.7
"""Frequency of GhostDog's own procedural bound (:func:`ghostdog_hip_targets`)."""

FOOT_TOUCH_THRESHOLD_N = 1e-3
"""A touch sensor above this counts as a contact (a resting foot carries tens of newtons)."""


def resolve_xml(xml_file: str | Path) -> Path:
    """The MJCF file: a path that exists (a relative one in the working directory, as Gymnasium
    looks it up), else a file of that name in :data:`ASSETS_DIR`."""
    path = Path(xml_file).expanduser()
    if path.is_file():
        return path
    packaged = ASSETS_DIR / path
    if not path.is_absolute() and packaged.is_file():
        return packaged
    available = sorted(p.name for p in ASSETS_DIR.glob("*.xml")) if ASSETS_DIR.is_dir() else []
    raise FileNotFoundError(
        f"MJCF file {xml_file!s} not found, neither as {path.resolve()} nor in {ASSETS_DIR}, "
        f"which holds {available or 'no .xml files'}"
    )


def load_model(xml_file: str | Path = DEFAULT_XML) -> mujoco.MjModel:
    """Compile the MJCF (found by :func:`resolve_xml`)."""
    return mujoco.MjModel.from_xml_path(str(resolve_xml(xml_file)))


def ghostdog_hip_targets(time_s: float) -> np.ndarray:
    """GhostDog's own procedural bound (Webots demo): hip targets in LEGS order at ``time_s``."""
    phase = 2.0 * math.pi * GHOSTDOG_FREQUENCY_HZ * time_s
    front = 0.5 * math.sin(phase) + 0.1
    hind = 0.8 * math.sin(phase + 2.0) - 0.2
    # Left and right legs in phase: a bound.
    return np.array([front, hind, hind, front])
