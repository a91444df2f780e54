"""The wrong body, drawn at reset (:class:`BodySettings`): mass and its centre, foot friction,
knee springs, hip servo gains, a control latency and observation noise; how a drawn body is
written into the model and undone bit for bit (:class:`ModelChanges`), the servo delay
(:class:`HipLatency`) and the noise (:class:`ObservationNoise`). The env's
:class:`cpg_env.core.perturbations.Perturbations` draws and applies them each episode.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields

import mujoco
import numpy as np

from cpg_env.core.checks import is_real_number
from cpg_env.core.gaits import LEGS
from cpg_env.core.ghostdog_model import TORSO_BODY
from cpg_env.core.observation import DIRECT_OBSERVATION_PARTS, OBSERVATION_PARTS
from cpg_env.core.ranges import Range, draw, finite_value, is_pair, value_range
from cpg_env.core.robot import GhostDog


@dataclass(frozen=True)
class BodySettings:
    """The wrong body, drawn at reset: each field a (low, high) range (or one number), None the
    model's own; each range is kept as a (low, high) pair. Scales multiply the model's values;
    every change is undone at the next reset.

    Given as this class or a plain mapping of its fields, e.g. ``{"mass_scale": [0.7, 1.3],
    "latency_s": 0.02, "observation_noise": {"torso_angular_velocity": 0.1}}``.
    """

    mass_scale: float | Range | None = None
    """Every body's mass and inertia times this (so the total mass too), > 0."""
    com_offset_m: float | Range | tuple[float | Range, float | Range, float | Range] | None = None
    """The torso's centre of mass moved by this, in its own frame, m: one range for each of x, y
    and z, or one range for all three."""
    friction_scale: float | Range | None = None
    """The feet's sliding friction times this, > 0; the feet's friction then decides their
    contacts (MuJoCo would otherwise take the larger of foot and floor)."""
    knee_stiffness_scale: float | Range | None = None
    """The knee springs' stiffness times this, >= 0."""
    knee_damping_scale: float | Range | None = None
    """The knees' damping times this, >= 0."""
    hip_gain_scale: float | Range | None = None
    """The hip servos' kp and kv times this, > 0 (a weaker or stronger servo, same time constant)."""
    latency_s: float | Range | None = None
    """How late the hip targets reach the servos, s >= 0, rounded to whole physics steps (the
    servos hold the stand's targets until the first arrive; ``info["hip_targets"]`` stays the
    commanded ones, and ``info["body"]["latency_s"]`` is the rounded delay)."""
    observation_noise: float | dict[str, float] | None = None
    """Gaussian noise on the observation, drawn each step: one std for every sensed part (rows of
    :data:`DIRECT_OBSERVATION_PARTS`), or a std per part name of :data:`OBSERVATION_PARTS`."""

    def __post_init__(self) -> None:
        bounds = {
            "mass_scale": (0.0, True),
            "friction_scale": (0.0, True),
            "knee_stiffness_scale": (0.0, False),
            "knee_damping_scale": (0.0, False),
            "hip_gain_scale": (0.0, True),
            "latency_s": (0.0, False),
        }
        for name, (low, open_low) in bounds.items():
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(
                    self, name, value_range(f"BodySettings.{name}", value, low, open_low=open_low)
                )
        if self.com_offset_m is not None:
            object.__setattr__(self, "com_offset_m", _com_ranges(self.com_offset_m))
        if self.observation_noise is not None:
            object.__setattr__(self, "observation_noise", _noise_stds(self.observation_noise))


def _com_ranges(value: object) -> tuple[Range, Range, Range]:
    where = "BodySettings.com_offset_m"
    if isinstance(value, Sequence) and not isinstance(value, str | bytes) and len(value) == 3:
        return tuple(
            value_range(f"{where}[{axis}]", v, -math.inf) for axis, v in zip("xyz", value, strict=True)
        )
    if is_real_number(value) or (is_pair(value) and all(map(is_real_number, value))):
        one = value_range(where, value, -math.inf)
        return one, one, one
    raise ValueError(
        f"{where} must be one offset range in m for all of x, y and z (a number or a (low, high) "
        f"pair), or three of them (x, y, z), got {value!r}"
    )


def _noise_stds(value: object) -> float | dict[str, float]:
    where, what = "BodySettings.observation_noise", "a finite std >= 0"
    valid = [name for name, _ in OBSERVATION_PARTS]
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(valid))
        if unknown:
            raise ValueError(f"{where}: unknown observation parts {unknown}; valid parts are {valid}")
        stds = {name: finite_value(f"{where}[{name!r}]", std, what) for name, std in value.items()}
        negative = {name: std for name, std in stds.items() if std < 0.0}
        if negative:
            raise ValueError(f"{where}: stds must be finite and >= 0, got {negative}")
        return stds
    std = finite_value(where, value, f"{what}, or a mapping of observation part names {valid} to stds")
    if std < 0.0:
        raise ValueError(f"{where} must be a finite std >= 0, got {value!r}")
    return std


class ModelChanges:
    """A change to the model, its derived constants brought up to date, and its undoing.

    Changing a mass needs ``mj_setConst`` (the total and subtree masses, the constraint
    regularisers, ``stat.meaninertia``...), so instead of listing what that writes, every array of
    the model is compared before and after the change, and the undoing puts back exactly the
    elements that moved (what else changes the model between episodes is left as it is).
    """

    _STAT = ("center", "extent", "meaninertia", "meanmass", "meansize")

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self._names = [
            name
            for name in dir(model)
            if not name.startswith("_") and isinstance(getattr(model, name), np.ndarray)
        ]
        self._scratch = mujoco.MjData(model)  # mj_setConst runs the model at qpos0 in a data of its own
        self._undo: list[tuple[str, np.ndarray, np.ndarray]] = []
        self._undo_stat: dict[str, np.ndarray] = {}

    def apply(self, change: Callable[[mujoco.MjModel], None]) -> None:
        """Run ``change`` on the model and ``mj_setConst``; note what moved, to undo it."""
        model = self.model
        before = {name: getattr(model, name).copy() for name in self._names}
        stat_before = {name: np.copy(getattr(model.stat, name)) for name in self._STAT}
        change(model)
        mujoco.mj_setConst(model, self._scratch)
        self._undo = [
            (name, moved, old[moved])
            for name, old in before.items()
            if (moved := getattr(model, name) != old).any()
        ]
        self._undo_stat = {
            name: old
            for name, old in stat_before.items()
            if not np.array_equal(getattr(model.stat, name), old)
        }

    def undo(self) -> None:
        """Put back every element the last change moved (bit for bit), once."""
        for name, moved, old in self._undo:
            getattr(self.model, name)[moved] = old
        for name, old in self._undo_stat.items():
            setattr(self.model.stat, name, old)
        self._undo, self._undo_stat = [], {}


@dataclass(frozen=True)
class BodyParts:
    """The model addresses a body changes."""

    torso: int
    feet: np.ndarray
    ground_priority: int
    knee_joints: np.ndarray
    knee_dofs: np.ndarray
    hip_actuators: np.ndarray

    @classmethod
    def of(cls, robot: GhostDog) -> BodyParts:
        model = robot.model
        joint, geom = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_GEOM
        knees = np.array([mujoco.mj_name2id(model, joint, f"{leg}_knee") for leg in LEGS])
        return cls(
            torso=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY),
            feet=np.array([mujoco.mj_name2id(model, geom, f"{leg}_foot") for leg in LEGS]),
            ground_priority=int(model.geom_priority.max()),
            knee_joints=knees,
            knee_dofs=model.jnt_dofadr[knees].copy(),
            hip_actuators=robot.hip_actuator_ids,
        )


def draw_body(settings: BodySettings, np_random: np.random.Generator) -> dict[str, float]:
    """One episode's body values by name (only those ``settings`` gives), in field order."""
    values: dict[str, float] = {}
    for f in fields(BodySettings):
        bounds = getattr(settings, f.name)
        if bounds is None or f.name == "observation_noise":
            continue
        if f.name == "com_offset_m":
            for axis, axis_bounds in zip("xyz", bounds, strict=True):
                values[f"com_offset_{axis}_m"] = draw(np_random, axis_bounds)
        else:
            values[f.name] = draw(np_random, bounds)
    return values


def apply_body(model: mujoco.MjModel, parts: BodyParts, values: Mapping[str, float]) -> None:
    """Write a drawn body into the model (on its nominal values: restore first)."""
    if "mass_scale" in values:
        model.body_mass[1:] *= values["mass_scale"]
        model.body_inertia[1:] *= values["mass_scale"]
    if "com_offset_x_m" in values:
        model.body_ipos[parts.torso] += [values[f"com_offset_{axis}_m"] for axis in "xyz"]
    if "friction_scale" in values:
        model.geom_friction[parts.feet, 0] *= values["friction_scale"]
        # above every other geom's: the feet's own friction decides their contacts
        model.geom_priority[parts.feet] = parts.ground_priority + 1
    if "knee_stiffness_scale" in values:
        model.jnt_stiffness[parts.knee_joints] *= values["knee_stiffness_scale"]
    if "knee_damping_scale" in values:
        model.dof_damping[parts.knee_dofs] *= values["knee_damping_scale"]
    if "hip_gain_scale" in values:
        # a position servo: force = kp * ctrl - kp * q - kv * qdot
        model.actuator_gainprm[parts.hip_actuators, 0] *= values["hip_gain_scale"]
        model.actuator_biasprm[parts.hip_actuators, 1:3] *= values["hip_gain_scale"]


class HipLatency:
    """Hip targets delayed by a whole number of physics steps: a FIFO of the last ``n_steps`` rows."""

    def __init__(self, n_steps: int, held_rad: np.ndarray) -> None:
        self.n_steps = n_steps
        self._pending = np.tile(np.asarray(held_rad, dtype=float), (n_steps, 1))
        """The targets not yet applied, oldest first; the servos' held targets to begin with."""

    def __call__(self, targets_rad: np.ndarray) -> np.ndarray:
        """The rows the servos get at these physics steps, (n, 4): the targets of ``n_steps`` earlier."""
        stream = np.concatenate([self._pending, targets_rad])
        n = len(targets_rad)
        self._pending = stream[n:]
        return stream[:n]


class ObservationNoise:
    """Gaussian noise on given observation rows, drawn from the env's generator each call."""

    def __init__(self, stds: float | Mapping[str, float], parts: Sequence[tuple[str, int]]) -> None:
        names = [name for name, _ in parts]
        if isinstance(stds, Mapping):
            missing = sorted(set(stds) - set(names))
            if missing:
                raise ValueError(
                    f"BodySettings.observation_noise names parts {missing} this env does not observe; "
                    f"its parts are {names}"
                )
            per_part = dict(stds)
        else:
            sensed = {name for name, _ in DIRECT_OBSERVATION_PARTS}
            per_part = {name: stds for name in names if name in sensed}
        std = np.concatenate([np.full(size, per_part.get(name, 0.0)) for name, size in parts])
        self.rows = np.flatnonzero(std > 0.0)
        self.std = std[self.rows]

    def __call__(self, obs: np.ndarray, np_random: np.random.Generator) -> None:
        """Add the noise to ``obs`` in place."""
        if len(self.rows):
            obs[self.rows] += self.std * np_random.standard_normal(len(self.rows))


__all__ = [
    "BodyParts",
    "BodySettings",
    "HipLatency",
    "ModelChanges",
    "ObservationNoise",
    "apply_body",
    "draw_body",
]
