"""CPG output -> hip angle: hip_i = offset_i + scale_i * y_i, set front and hind.

The seed calls these "scaling/H, offset/H" and tunes them by hand; ``configs/mapping.yaml``
holds one shared set and optional per-gait overrides (see scripts/tune_mapping.py).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

from cpg_env.gaits import CONFIG_DIR, LEGS

MAPPING_FILE = CONFIG_DIR / "mapping.yaml"
FRONT = np.array([leg.endswith("F") for leg in LEGS])
"""Mask of the front legs in LEGS order (LF and RF)."""


@dataclass(frozen=True)
class HipMapping:
    """Offsets (rad) and scales (rad per unit neuron output) for the front and hind hips."""

    front_offset_rad: float = 0.1
    front_scale_rad: float = 0.5
    hind_offset_rad: float = -0.2
    hind_scale_rad: float = 0.8

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ValueError(f"HipMapping.{name} must be a finite number, got {value!r}")

    def offsets(self) -> np.ndarray:
        """Per-leg offsets (4,), LEGS order."""
        return np.where(FRONT, self.front_offset_rad, self.hind_offset_rad)

    def scales(self) -> np.ndarray:
        """Per-leg scales (4,), LEGS order."""
        return np.where(FRONT, self.front_scale_rad, self.hind_scale_rad)

    @classmethod
    def from_config(cls, entry: Mapping) -> HipMapping:
        """From a ``{front: {offset_rad, scale_rad}, hind: {...}}`` entry of mapping.yaml."""
        try:
            return cls(
                front_offset_rad=float(entry["front"]["offset_rad"]),
                front_scale_rad=float(entry["front"]["scale_rad"]),
                hind_offset_rad=float(entry["hind"]["offset_rad"]),
                hind_scale_rad=float(entry["hind"]["scale_rad"]),
            )
        except (KeyError, TypeError) as error:
            raise ValueError(
                f"mapping entry {entry!r} needs front and hind, each with offset_rad and scale_rad"
            ) from error

    def to_config(self) -> dict:
        """The inverse of :meth:`from_config`."""
        return {
            "front": {"offset_rad": self.front_offset_rad, "scale_rad": self.front_scale_rad},
            "hind": {"offset_rad": self.hind_offset_rad, "scale_rad": self.hind_scale_rad},
        }


@dataclass(frozen=True)
class TunedGait:
    """A gait's mapping and, if it was tuned too, its frequency."""

    mapping: HipMapping
    frequency_hz: float | None = None


def load_mapping(gait_name: str | None = None, path: Path = MAPPING_FILE) -> TunedGait:
    """The mapping for ``gait_name`` from mapping.yaml (its override, else the shared set).

    The file is read on every call, so an edit is picked up at once, but each distinct text is
    parsed only once: parsing mapping.yaml takes ~20 ms, and the env loads it on every reset.
    """
    raw = _parsed(Path(path).read_text())
    entry = raw.get("gaits", {}).get(gait_name) if gait_name else None
    if entry is None:
        return TunedGait(HipMapping.from_config(raw["shared"]), raw["shared"].get("frequency_hz"))
    return TunedGait(HipMapping.from_config(entry), entry.get("frequency_hz"))


@functools.lru_cache(maxsize=8)
def _parsed(text: str) -> dict:
    # shared by every caller: only read, never changed
    return yaml.safe_load(text)
