"""CPG output -> hip angle: hip_i = offset_i + scale_i * y_i, set front and hind.

The seed calls these "scaling/H, offset/H" and tunes them by hand; ``configs/mapping.yaml``
holds one shared set and optional per-gait overrides (see scripts/tune_mapping.py).
"""

from __future__ import annotations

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
    """The mapping for ``gait_name`` from mapping.yaml (its override, else the shared set)."""
    raw = _read_mapping_file(Path(path))
    entry = raw.get("gaits", {}).get(gait_name) if gait_name else None
    if entry is None:
        return TunedGait(HipMapping.from_config(raw["shared"]), raw["shared"].get("frequency_hz"))
    return TunedGait(HipMapping.from_config(entry), entry.get("frequency_hz"))


_parsed_files: dict[tuple[str, int, int, int], dict] = {}


def _read_mapping_file(path: Path) -> dict:
    """The parsed file, cached until it changes on disk.

    The env asks at every reset, and parsing the YAML (with its figures) costs ~15 ms, more than
    50 control steps. Keying on inode, mtime and size keeps a rewritten file visible (the tuner
    replaces it by a rename, which gives it a new inode).
    """
    stat = path.stat()
    key = (str(path.resolve()), stat.st_ino, stat.st_mtime_ns, stat.st_size)
    if key not in _parsed_files:
        _parsed_files.clear()
        _parsed_files[key] = yaml.safe_load(path.read_text())
    return _parsed_files[key]
