"""CPG output -> hip angle: hip_i = offset_i + scale_i * y_i, set front and hind.

The seed calls these "scaling/H, offset/H" and tunes them by hand; ``cpg_env/configs/mapping.yaml``
holds one shared set and optional per-gait overrides (see scripts/tune_mapping.py).

A gait table describes footfalls, but the CPG sets hip phases, and on this body a hind foot lands
at a different point of its hip's swing than a front foot does (its arc sits elsewhere, its knee
bends the other way and it carries another load). ``hind_delay_cycles`` is that measured
difference: how much later in its own hip cycle a hind foot lands than a front one. The chains are
given the table's lags less this delay (:meth:`HipMapping.commanded`), so the footfalls, not the
hips, follow the table. 0 is the seed's plain network.

``left_right_offset_rad`` steers: it leans the left hips forward and the right ones back (or the
reverse). A gait whose left and right feet land at different times (the gallops) turns on this
body: the shipped rotary gallop turns 8.2 times in 20 s, so its x-speed reads ~0 although it
keeps its footfalls. The trim can stop the turning, but on this body only by moving the feet off
the gallop's table (:mod:`cpg_env.lab.turning`). 0 leaves every hip as the seed's mapping has it.

Three more trims make every leg's offset and scale its own (4 + 4 instead of front/hind pairs),
in a basis that says what each one does to the body: ``left_right_scale_frac`` lengthens the left
strides and shortens the right ones (differential steering, without moving where in its swing a
foot lands), and ``diagonal_offset_rad`` / ``diagonal_scale_frac`` do the same between the
diagonal pairs (LF with RH, LH with RF). Scale trims are fractions, so no trim can turn a scale
negative (which would run that leg half a cycle off its chain). :meth:`HipMapping.from_legs`
builds a mapping from four offsets and four scales; every trim at 0 is the seed's front/hind map.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from cpg_env.core.checks import is_real_number, real_number
from cpg_env.core.cpg import check_frequency
from cpg_env.core.gaits import CONFIG_DIR, LEGS, Gait, gait_names, phase_table
from cpg_env.core.robot import HIP_RANGE_RAD
from cpg_env.core.yaml_loader import parse_yaml

MAPPING_FILE = CONFIG_DIR / "mapping.yaml"
"""The tuned sets shipped as package data (``cpg_env/configs/mapping.yaml``); the loaders take any path."""
SHARED_KEY = "shared"
"""The mapping.yaml key of the set used for every gait without its own entry."""
DEFAULT_FREQUENCY_HZ = 1.0
"""The stride frequency of a set that names none."""
FRONT = np.array([leg.endswith("F") for leg in LEGS])
"""Mask of the front legs in LEGS order (LF and RF)."""
FILE_KEYS: tuple[str, ...] = (SHARED_KEY, "gaits")
"""The top-level keys of a mapping.yaml: the shared set and the per-gait ones."""
ENTRY_KEYS: tuple[str, ...] = ("front", "hind", "left_right", "diagonal", "frequency_hz", "figures")
"""The keys a mapping.yaml entry may have."""
PAIR_KEYS: dict[str, tuple[str, ...]] = {
    "front": ("offset_rad", "scale_rad"),
    "hind": ("offset_rad", "scale_rad", "delay_cycles"),
}
"""The keys of an entry's ``front`` and ``hind`` sets (offset_rad and scale_rad required)."""
TRIM_KEYS: tuple[str, ...] = ("offset_rad", "scale_frac")
"""The keys of an entry's ``left_right`` and ``diagonal`` trims."""
MAX_SCALE_RAD = HIP_RANGE_RAD[1]
"""The largest front or hind scale: half the hip range. A hip swings scale * r0 either side of
its offset, so at r0 = 1 a larger swing is clipped at both ends of the range wherever it sits."""
MAX_TRIM_OFFSET_RAD = HIP_RANGE_RAD[1]
"""The largest offset trim (either sign): half the hip range. A trim moves one side's hips up by it
and the other's down, so past half the range it puts both sides' swing centres (from a 0 offset)
beyond their servo's reach, and every hip stays pinned at a limit."""
LEFT = np.array([leg.startswith("L") for leg in LEGS])
"""Mask of the left legs in LEGS order (LF and LH)."""
DIAGONAL = np.array([leg in ("LF", "RH") for leg in LEGS])
"""Mask of the LF-RH diagonal in LEGS order (the other diagonal is LH-RF)."""
TRIMS: tuple[str, ...] = (
    "left_right_offset_rad",
    "left_right_scale_frac",
    "diagonal_offset_rad",
    "diagonal_scale_frac",
)
"""The HipMapping fields that set a leg apart from its front/hind partner (all 0: the seed's map)."""

_REACH = "the hip range HIP_RANGE_RAD: the swing's centre must be within the servo's reach"
_SWING = "0 stands; a swing wider than half the hip range is clipped at both ends"
_TRIM = "half the hip range HIP_RANGE_RAD: a larger trim pins every hip at a limit"
_FIELD_RANGES: tuple[tuple[str, float, float, str], ...] = (
    ("front_offset_rad", *HIP_RANGE_RAD, _REACH),
    ("hind_offset_rad", *HIP_RANGE_RAD, _REACH),
    ("front_scale_rad", 0.0, MAX_SCALE_RAD, _SWING),
    ("hind_scale_rad", 0.0, MAX_SCALE_RAD, _SWING),
    ("left_right_offset_rad", -MAX_TRIM_OFFSET_RAD, MAX_TRIM_OFFSET_RAD, _TRIM),
    ("diagonal_offset_rad", -MAX_TRIM_OFFSET_RAD, MAX_TRIM_OFFSET_RAD, _TRIM),
)
"""The angle fields' ranges, with why (:data:`MAX_SCALE_RAD`, :data:`MAX_TRIM_OFFSET_RAD`)."""


def _signs(mask: np.ndarray) -> np.ndarray:
    return np.where(mask, 1.0, -1.0)


@dataclass(frozen=True)
class HipMapping:
    """Offsets (rad) and scales (rad per unit neuron output) for the front and hind hips, and the
    hind legs' hip-to-footfall delay (cycles) that the chain lags compensate."""

    front_offset_rad: float = 0.1
    front_scale_rad: float = 0.5
    hind_offset_rad: float = -0.2
    hind_scale_rad: float = 0.8
    hind_delay_cycles: float = 0.0
    """How much later in its hip cycle a hind foot lands than a front foot; in (-0.5, 0.5)."""
    left_right_offset_rad: float = 0.0
    """Added to both left hips' offsets and taken from both right hips': a steering trim."""
    left_right_scale_frac: float = 0.0
    """The left hips' scales times (1 + it), the right hips' times (1 - it); in (-1, 1)."""
    diagonal_offset_rad: float = 0.0
    """Added to the LF and RH offsets and taken from the LH and RF ones."""
    diagonal_scale_frac: float = 0.0
    """The LF and RH scales times (1 + it), the LH and RF ones times (1 - it); in (-1, 1)."""

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (is_real_number(value) and math.isfinite(value)):
                raise ValueError(f"HipMapping.{name} must be a finite number, got {value!r}")
            if type(value) is not float:  # an int or a numpy number: a plain float, as YAML writes it
                object.__setattr__(self, name, float(value))
        for name, lowest, highest, why in _FIELD_RANGES:
            if not lowest <= getattr(self, name) <= highest:
                raise ValueError(
                    f"HipMapping.{name} must lie in [{lowest:.4f}, {highest:.4f}] rad ({why}), "
                    f"got {getattr(self, name)!r}"
                )
        if not -0.5 < self.hind_delay_cycles < 0.5:
            raise ValueError(
                f"HipMapping.hind_delay_cycles must lie in (-0.5, 0.5) cycle, got {self.hind_delay_cycles!r}"
            )
        for name in ("left_right_scale_frac", "diagonal_scale_frac"):
            if not -1.0 < getattr(self, name) < 1.0:
                raise ValueError(f"HipMapping.{name} must lie in (-1, 1), got {getattr(self, name)!r}")

    def offsets(self) -> np.ndarray:
        """Per-leg offsets (4,), LEGS order."""
        return (
            np.where(FRONT, self.front_offset_rad, self.hind_offset_rad)
            + self.left_right_offset_rad * _signs(LEFT)
            + self.diagonal_offset_rad * _signs(DIAGONAL)
        )

    def scales(self) -> np.ndarray:
        """Per-leg scales (4,), LEGS order."""
        return (
            np.where(FRONT, self.front_scale_rad, self.hind_scale_rad)
            * (1.0 + self.left_right_scale_frac * _signs(LEFT))
            * (1.0 + self.diagonal_scale_frac * _signs(DIAGONAL))
        )

    def with_residual(
        self, action: np.ndarray, max_offset_rad: float, max_scale_frac: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The offsets and scales under a residual action ``a`` (8,), legs in LEGS order:
        ``offset_i + a_i * max_offset_rad`` and ``scale_i * (1 + a_{4+i} * max_scale_frac)``."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (8,):
            raise ValueError(
                f"a residual action has shape (8,) (4 offset shifts, 4 scale factors), got {a.shape}"
            )
        return self.offsets() + a[:4] * max_offset_rad, self.scales() * (1.0 + a[4:] * max_scale_frac)

    @property
    def per_leg(self) -> bool:
        """Whether any leg's offset or scale differs from its front/hind partner's."""
        return any(getattr(self, name) != 0.0 for name in TRIMS)

    @classmethod
    def from_legs(
        cls, offsets_rad: Mapping[str, float], scales_rad: Mapping[str, float], hind_delay_cycles: float = 0.0
    ) -> HipMapping:
        """The mapping whose :meth:`offsets` and :meth:`scales` are these, keyed by leg code
        (every scale > 0): the inverse of the trims' basis."""
        for name, given in (("offsets_rad", offsets_rad), ("scales_rad", scales_rad)):
            if not isinstance(given, Mapping):
                raise ValueError(f"{name} must be a mapping of {list(LEGS)} to angles, got {given!r}")
            if sorted(given) != sorted(LEGS):
                raise ValueError(f"{name} must name each of {list(LEGS)} once, got {sorted(given)}")
        o = {leg: real_number(f"offsets_rad[{leg!r}]", v) for leg, v in offsets_rad.items()}
        s = {leg: real_number(f"scales_rad[{leg!r}]", v) for leg, v in scales_rad.items()}
        if not all(v > 0 for v in s.values()):
            raise ValueError(f"every scale must be > 0 (a trim cannot flip one), got {s}")
        # offsets: LF = f + a + d, RF = f - a - d, LH = h + a - d, RH = h - a + d
        front_diff, hind_diff = (o["LF"] - o["RF"]) / 2, (o["LH"] - o["RH"]) / 2
        # scales the same in logs: log LF = log f + log(1 + a) + log(1 + d), ...
        lf, rf, lh, rh = (math.log(s[leg]) for leg in ("LF", "RF", "LH", "RH"))
        lr_log = ((lf - rf) + (lh - rh)) / 4  # atanh(a), since log((1 + a) / (1 - a)) / 2 = atanh(a)
        diagonal_log = ((lf - rf) - (lh - rh)) / 4
        a, d = math.tanh(lr_log), math.tanh(diagonal_log)
        return cls(
            front_offset_rad=(o["LF"] + o["RF"]) / 2,
            front_scale_rad=math.sqrt(s["LF"] * s["RF"] / ((1 - a * a) * (1 - d * d))),
            hind_offset_rad=(o["LH"] + o["RH"]) / 2,
            hind_scale_rad=math.sqrt(s["LH"] * s["RH"] / ((1 - a * a) * (1 - d * d))),
            hind_delay_cycles=hind_delay_cycles,
            left_right_offset_rad=(front_diff + hind_diff) / 2,
            left_right_scale_frac=a,
            diagonal_offset_rad=(front_diff - hind_diff) / 2,
            diagonal_scale_frac=d,
        )

    def commanded(self, gait: Gait) -> Gait:
        """The gait the CPG runs so that the feet land on ``gait``'s table: each hind leg's
        phase moved ``hind_delay_cycles`` earlier (the same gait when the delay is 0)."""
        if self.hind_delay_cycles == 0.0:
            return gait
        shifted = {
            leg: phase - (self.hind_delay_cycles if leg.endswith("H") else 0.0)
            for leg, phase in gait.as_dict().items()
        }
        # the gait stays itself (its name, min_duty, named), running other phases
        return replace(gait, phases=phase_table(shifted, name=gait.name).phases)

    @classmethod
    def from_config(cls, entry: Mapping) -> HipMapping:
        """From a ``{front: {offset_rad, scale_rad}, hind: {offset_rad, scale_rad,
        delay_cycles}, left_right: {offset_rad, scale_frac}, diagonal: {offset_rad, scale_frac}}``
        entry of mapping.yaml (a missing ``delay_cycles`` or trim is 0)."""
        if not isinstance(entry, Mapping):
            raise ValueError(
                f"a mapping entry must be a mapping with front and hind, each with offset_rad and "
                f"scale_rad, got {entry!r}"
            )
        # a misspelt key would otherwise leave its value at the default without a word
        unknown = sorted(set(entry) - set(ENTRY_KEYS), key=str)
        if unknown:
            raise ValueError(f"mapping entry has unknown keys {unknown}; valid keys are {list(ENTRY_KEYS)}")
        front = _numbers_from_config(entry, "front", PAIR_KEYS["front"], required=True)
        hind = _numbers_from_config(entry, "hind", PAIR_KEYS["hind"], required=True)
        return cls(
            front_offset_rad=front["offset_rad"],
            front_scale_rad=front["scale_rad"],
            hind_offset_rad=hind["offset_rad"],
            hind_scale_rad=hind["scale_rad"],
            hind_delay_cycles=hind.get("delay_cycles", 0.0),
            **{
                f"{key}_{k}": v
                for key in ("left_right", "diagonal")
                for k, v in _trims_from_config(entry, key).items()
            },
        )

    def to_config(self) -> dict:
        """The inverse of :meth:`from_config` (each trim only when it is not 0, so a front/hind set
        reads as the seed's mapping)."""
        config: dict = {
            "front": {"offset_rad": self.front_offset_rad, "scale_rad": self.front_scale_rad},
            "hind": {
                "offset_rad": self.hind_offset_rad,
                "scale_rad": self.hind_scale_rad,
                "delay_cycles": self.hind_delay_cycles,
            },
        }
        for key in ("left_right", "diagonal"):
            trims = {k: getattr(self, f"{key}_{k}") for k in TRIM_KEYS if getattr(self, f"{key}_{k}") != 0.0}
            if trims:
                config[key] = trims
        return config


def interpolate_mappings(start: HipMapping, end: HipMapping, fraction: float) -> HipMapping:
    """The mapping ``fraction`` of the way from ``start`` (0) to ``end`` (1): every field on a straight line.

    A gait switch moves the hips from one gait's tuned set to the next's through these. The
    offsets are linear in the fields, so every leg's offset moves on a straight line too; a scale
    is its pair's scale times the trims' factors (1 +- trim), each on its own straight line, so
    between two sets with no scale trims the scales are straight lines as well. Every field's range
    is an interval, so each mapping on the way is a valid one. 0 and 1 give ``start`` and ``end``
    themselves, bit for bit.
    """
    if not isinstance(start, HipMapping) or not isinstance(end, HipMapping):
        raise ValueError(
            f"interpolate_mappings needs two HipMappings, got {type(start).__name__} and {type(end).__name__}"
        )
    s = real_number("interpolate_mappings: fraction", fraction, "a number in [0, 1]")
    if not 0.0 <= s <= 1.0:
        raise ValueError(f"interpolate_mappings: fraction must lie in [0, 1], got {fraction!r}")
    if s == 0.0:
        return start
    if s == 1.0:
        return end
    a, b = asdict(start), asdict(end)
    # held between the two ends, so that rounding cannot step past a range's bound that both sit on
    return HipMapping(
        **{
            name: min(max((1.0 - s) * a[name] + s * b[name], min(a[name], b[name])), max(a[name], b[name]))
            for name in a
        }
    )


def _trims_from_config(entry: Mapping, key: str) -> dict[str, float]:
    """An entry's ``left_right`` or ``diagonal`` trims, keyed as in TRIM_KEYS (absent: none)."""
    return _numbers_from_config(entry, key, TRIM_KEYS, required=False)


def _numbers_from_config(
    entry: Mapping, key: str, valid: tuple[str, ...], required: bool
) -> dict[str, float]:
    """``entry[key]``, a mapping of some of ``valid`` to numbers (``required``: it must be there,
    with ``valid``'s first two, offset_rad and scale_rad), checked with errors naming ``key.name``."""
    section = entry.get(key)
    if section is None:
        if required:
            raise ValueError(
                f"mapping entry needs {key}: {{offset_rad, scale_rad}}, got {'an empty ' + key if key in entry else 'none'}"
            )
        return {}
    if not isinstance(section, Mapping):
        raise ValueError(f"mapping entry's {key} must be a mapping of {list(valid)}, got {section!r}")
    unknown = sorted(set(section) - set(valid), key=str)
    if unknown:
        raise ValueError(f"mapping entry's {key} has unknown keys {unknown}; valid keys are {list(valid)}")
    missing = [k for k in valid[:2] if k not in section] if required else []
    if missing:
        raise ValueError(f"mapping entry's {key} needs {missing} (it has {sorted(section, key=str)})")
    return {k: real_number(f"mapping entry's {key}.{k}", v, "a number") for k, v in section.items()}


@dataclass(frozen=True)
class TunedGait:
    """A gait's mapping and, if it was tuned too, its frequency."""

    mapping: HipMapping
    frequency_hz: float | None = None
    """In (0, MAX_FREQUENCY_HZ] Hz, or None (an entry written by hand without one)."""

    def __post_init__(self) -> None:
        if self.frequency_hz is not None:
            object.__setattr__(self, "frequency_hz", check_frequency(self.frequency_hz))

    @property
    def frequency_hz_or_default(self) -> float:
        """The tuned frequency, else DEFAULT_FREQUENCY_HZ (an entry written by hand without one)."""
        return DEFAULT_FREQUENCY_HZ if self.frequency_hz is None else float(self.frequency_hz)


@dataclass(frozen=True)
class TunedMappings:
    """The sets of a mapping.yaml: the shared one and the per-gait overrides."""

    shared: TunedGait
    per_gait: Mapping[str, TunedGait]
    path: Path

    def for_gait(self, gait_name: str | None) -> TunedGait:
        """``gait_name``'s override, else the shared set (None: the shared set)."""
        return self.per_gait.get(gait_name, self.shared) if gait_name else self.shared

    def settings_for(
        self, gait: Gait | None, mapping: HipMapping | None = None, frequency_hz: float | None = None
    ) -> tuple[HipMapping, float]:
        """The mapping and frequency ``gait`` runs with: ``mapping`` and ``frequency_hz`` where
        given, else its tuned set's (an unnamed table's or None's: the shared set), else
        DEFAULT_FREQUENCY_HZ. The one place this rule is written (the env and pinned configs use it)."""
        tuned = self.for_gait(gait.name if gait is not None and gait.named else None)
        frequency = tuned.frequency_hz_or_default if frequency_hz is None else frequency_hz
        return mapping or tuned.mapping, check_frequency(frequency)


def load_mapping_table(path: str | Path = MAPPING_FILE) -> TunedMappings:
    """Every set in mapping.yaml, parsed and checked once.

    Each distinct text is parsed only once (parsing takes ~20 ms and every env reads the file
    when it is made), but an edited file is picked up by the next call.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(
            f"mapping file {path} not found (the shipped one is cpg_env/configs/mapping.yaml, "
            "package data of the cpgquad distribution)"
        ) from None
    return _parsed(text, str(path))


def load_mapping(gait_name: str | None = None, path: str | Path = MAPPING_FILE) -> TunedGait:
    """The mapping for ``gait_name`` from mapping.yaml (its override, else the shared set)."""
    return load_mapping_table(path).for_gait(gait_name)


def _tuned(entry: Mapping, where: str) -> TunedGait:
    """One entry of the file at ``where`` (``"<file>: gaits.trot"``), with errors that say so."""
    try:
        tuned = HipMapping.from_config(entry)
        return TunedGait(tuned, entry.get("frequency_hz"))
    except ValueError as error:
        raise ValueError(f"mapping file {where}: {error}") from None


@functools.lru_cache(maxsize=8)
def _parsed(text: str, path: str) -> TunedMappings:
    # shared by every caller: frozen sets, only read
    raw = parse_yaml(text, path, "mapping file")
    layout = f"it needs {SHARED_KEY}: (the set every gait without its own uses) and optionally gaits:"
    if not isinstance(raw, Mapping):
        raise ValueError(f"mapping file {path} must be a mapping, got {raw!r}; {layout}")
    unknown = sorted(set(raw) - set(FILE_KEYS), key=str)
    if unknown:
        raise ValueError(
            f"mapping file {path} has unknown top-level keys {unknown}; valid keys are {list(FILE_KEYS)}"
        )
    if raw.get(SHARED_KEY) is None:
        raise ValueError(f"mapping file {path} has no {SHARED_KEY} set; {layout}")
    gaits = raw.get("gaits") or {}
    if not isinstance(gaits, Mapping):
        raise ValueError(f"mapping file {path}: gaits must be a mapping of gait names to sets, got {gaits!r}")
    valid = gait_names()
    for name in gaits:
        if name not in valid:
            # an entry no gait looks up would be loaded and never used
            raise ValueError(
                f"mapping file {path}: gaits.{name}: unknown gait {name!r}; valid gaits are {list(valid)}"
            )
    per_gait = {name: _tuned(entry, f"{path}: gaits.{name}") for name, entry in gaits.items()}
    return TunedMappings(_tuned(raw[SHARED_KEY], f"{path}: {SHARED_KEY}"), per_gait, Path(path))
