"""Gait phase tables: loaded from ``cpg_env/configs/gaits.yaml``, keyed by name, never by integer.

A gait is a table of each leg's phase after LF, as a fraction of a cycle. Anywhere a gait
name is accepted, a mapping ``{"LF": 0, "LH": .5, "RH": 0, "RF": .5}`` is accepted too.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

from cpg_env.core.checks import is_real_number
from cpg_env.core.yaml_loader import parse_yaml

LEGS: tuple[str, ...] = ("LF", "LH", "RH", "RF")
"""Leg order everywhere in CPGQuad: the order in which the CPG's chains visit the legs."""

CONFIG_DIR = Path(str(files("cpg_env") / "configs"))
"""The default gait tables and mappings, shipped as package data (``cpg_env/configs/``). Found through
importlib.resources; an installed wheel is unpacked, so this is a real folder."""
GAITS_FILE = CONFIG_DIR / "gaits.yaml"

GaitSpec = str | Mapping[str, float]
"""A gait name from ``cpg_env/configs/gaits.yaml`` or a leg -> phase mapping."""


@dataclass(frozen=True)
class Gait:
    """A resolved gait: its name, each leg's phase after LF (cycles, in [0, 1)), and what
    ``cpg_env/configs/gaits.yaml`` says of it beside the table."""

    name: str
    phases: tuple[float, float, float, float]
    min_duty: float = 0.0
    """The smallest duty factor the gait asks of every foot (gaits.yaml's ``min_duty``: 0.5 for the
    walks, which have no flight phase); 0 for a gait without one and for an unnamed table."""
    named: bool = False
    """Whether the gait is one of gaits.yaml's, by name (a table given as a mapping is not)."""

    @property
    def chain_lags(self) -> tuple[float, float, float]:
        """The three chain lags (theta12, theta23, theta34) in cycles, each in [0, 1).

        The seed's wrap rule: walking LF -> LH -> RH -> RF, each lag is the phase still to add
        to reach the next leg, with one cycle subtracted past 1.0.
        """
        lf, lh, rh, rf = self.phases
        return ((lh - lf) % 1.0, (rh - lh) % 1.0, (rf - rh) % 1.0)

    def as_dict(self) -> dict[str, float]:
        """The table as a plain ``{leg: phase}`` dict (for ``info`` and YAML)."""
        return dict(zip(LEGS, self.phases, strict=True))


@functools.cache
def _load_tables(path: Path) -> dict[str, Gait]:
    if not path.is_file():
        raise FileNotFoundError(
            f"gait table {path} not found; CPGQuad reads its gaits from cpg_env/configs/gaits.yaml, "
            "package data of the cpgquad distribution (reinstall it: `pip install .`)"
        )
    tables = {}
    for name, entry in _raw_tables(path)["gaits"].items():
        if not (isinstance(entry, Mapping) and "phases" in entry):
            raise ValueError(f"gait table {path}: gaits.{name} must be a mapping with phases, got {entry!r}")
        try:
            min_duty = float(entry.get("min_duty", 0.0))
            tables[name] = dataclasses.replace(
                phase_table(entry["phases"], name=name), min_duty=min_duty, named=True
            )
        except ValueError as error:
            raise ValueError(f"gait table {path}: gaits.{name}: {error}") from None
    return tables


@functools.cache
def _raw_tables(path: Path) -> dict:
    # shared by every caller: only read, never changed
    raw = parse_yaml(path.read_text(), path, "gait table")
    if not (isinstance(raw, Mapping) and isinstance(raw.get("gaits"), Mapping)):
        raise ValueError(
            f"gait table {path} must hold a mapping gaits: of gait names to entries, got {raw!r}"
        )
    return raw


def gait_names() -> tuple[str, ...]:
    """Names of the gaits in ``cpg_env/configs/gaits.yaml``, in file order."""
    return tuple(_load_tables(GAITS_FILE))


def check_gaits(gaits: Sequence[str]) -> tuple[str, ...]:
    """Gait names (one name or several), validated against ``cpg_env/configs/gaits.yaml``."""
    if isinstance(gaits, str):
        gaits = [gaits]
    if not isinstance(gaits, Sequence):
        raise ValueError(f"gaits must be a gait name or a list of them, got {gaits!r}")
    names = tuple(gaits)
    if not names:
        raise ValueError("need at least one gait")
    valid = gait_names()
    for name in names:
        if name not in valid:
            raise ValueError(f"unknown gait {name!r}; valid gaits are {list(valid)}")
    return names


def gait_sources() -> dict[str, str]:
    """Each named gait's literature source, as written in ``cpg_env/configs/gaits.yaml``."""
    raw = _raw_tables(GAITS_FILE)
    return {name: str(entry.get("source", "")) for name, entry in raw["gaits"].items()}


def phase_table(phases: Mapping[str, float], name: str = "custom") -> Gait:
    """Validate a leg -> phase mapping and wrap each phase into [0, 1)."""
    if not isinstance(phases, Mapping):
        raise ValueError(f"a phase table must be a mapping of {list(LEGS)} to phases, got {phases!r}")
    missing = [leg for leg in LEGS if leg not in phases]
    unknown = [key for key in phases if key not in LEGS]
    if missing or unknown:
        raise ValueError(
            f"phase table {dict(phases)!r}: missing legs {missing}, unknown keys {unknown}; "
            f"it needs exactly the legs {list(LEGS)}"
        )
    values = []
    for leg in LEGS:
        value = phases[leg]
        # not float(value): True would read as phase 1 = 0 and "0.5" as a number
        if not is_real_number(value):
            raise ValueError(
                f"phase of {leg} must be a number of cycles, got {type(value).__name__} {value!r}"
            )
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"phase of {leg} must be finite, got {value!r}")
        values.append(value % 1.0)
    return Gait(name=name, phases=tuple(values))  # type: ignore[arg-type]


def resolve_gait(gait: GaitSpec | Gait) -> Gait:
    """A gait name or leg -> phase mapping, as a validated :class:`Gait`."""
    if isinstance(gait, Gait):
        return gait
    if isinstance(gait, str):
        tables = _load_tables(GAITS_FILE)
        if gait not in tables:
            raise ValueError(f"unknown gait {gait!r}; valid gaits are {sorted(tables)}")
        return tables[gait]
    if not isinstance(gait, Mapping):
        raise ValueError(
            f"a gait must be a name (one of {sorted(_load_tables(GAITS_FILE))}) or a mapping of "
            f"{list(LEGS)} to phases, got {gait!r}"
        )
    return phase_table(gait)


def phase_vector(gait: GaitSpec | Gait) -> np.ndarray:
    """Each leg's phase after LF as a (4,) array in :data:`LEGS` order."""
    return np.array(resolve_gait(gait).phases)
