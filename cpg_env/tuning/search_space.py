"""The tuner's search space: the bounds of the hip mapping (and optionally the frequency) and
the normalised [0, 1]^d coordinates every optimiser searches in.

A point decodes to the values mapping.yaml will hold (rounded to :data:`DECIMALS`), so every
figure of a search is of the values written.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import Annotated

import numpy as np

from cpg_env.core.checks import is_real_number
from cpg_env.core.cpg import MAX_FREQUENCY_HZ, check_frequency
from cpg_env.core.extras import require
from cpg_env.core.mapping import TRIMS, HipMapping
from cpg_env.core.robot import HIP_RANGE_RAD

# tyro names the tuner's command-line flags from these fields' annotations (the tuning extra)
tyro = require("tyro", extra="tuning", needed_by="cpg_env.tuning")

MAPPING_PARAMS: tuple[str, ...] = (
    "front_offset_rad",
    "front_scale_rad",
    "hind_offset_rad",
    "hind_scale_rad",
    "hind_delay_cycles",
)
LEFT_RIGHT_PARAM = TRIMS[0]
PER_LEG_PARAMS: tuple[str, ...] = TRIMS[1:]
"""With the steering trim, what gives every leg its own offset and scale (``tune_per_leg``)."""
FREQUENCY_PARAM = "frequency_hz"
DECIMALS = 4
"""Decimals of every tuned value."""


def _interval(name: str, bounds: Sequence[float], lowest: float, highest: float) -> tuple[float, float]:
    pair = tuple(bounds) if isinstance(bounds, Sequence) and not isinstance(bounds, str) else ()
    if len(pair) != 2 or not all(map(is_real_number, pair)):
        raise ValueError(f"{name} bounds must be two numbers (low, high), got {bounds!r}")
    low, high = (float(b) for b in pair)
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"{name} bounds must be finite with low < high, got {bounds!r}")
    if low < lowest or high > highest:
        raise ValueError(f"{name} bounds {bounds!r} must lie within [{lowest}, {highest}]")
    return low, high


@dataclass(frozen=True)
class SearchSpace:
    """Bounds of the tuned parameters, and the frequency used when it is not tuned."""

    # (the names are scripts/tune_mapping.py's flags, which tyro generates from these fields)
    offset_rad: Annotated[tuple[float, float], tyro.conf.arg(name="offset-bounds")] = (-0.8, 0.8)
    """Front and hind hip offsets."""
    scale_rad: Annotated[tuple[float, float], tyro.conf.arg(name="scale-bounds")] = (0.0, 1.0)
    """Front and hind hip scales (rad per unit of CPG output; hip amplitude = scale * r0)."""
    delay_cycles: Annotated[tuple[float, float], tyro.conf.arg(name="delay-bounds")] = (-0.45, 0.45)
    """The hind legs' hip-to-footfall delay the chain lags compensate (cycles)."""
    left_right_rad: Annotated[tuple[float, float], tyro.conf.arg(name="left-right-bounds")] = (-0.3, 0.3)
    """The steering trim (left hips + it, right hips - it), when ``tune_left_right``."""
    tune_left_right: bool = False
    """Search the left/right steering trim too (gaits whose left and right feet land apart turn
    without it); otherwise it stays at ``fixed_left_right_rad``."""
    fixed_left_right_rad: Annotated[float, tyro.conf.arg(name="left-right-rad")] = 0.0
    """The steering trim: where its search starts, or its value when it is not searched."""
    tune_per_leg: bool = False
    """Search every leg's own offset and scale (4 + 4): the steering trim, the left/right scale
    trim and the diagonal offset and scale trims (HipMapping's); otherwise those last three stay 0."""
    diagonal_rad: Annotated[tuple[float, float], tyro.conf.arg(name="diagonal-bounds")] = (-0.3, 0.3)
    """The diagonal offset trim (LF and RH + it, LH and RF - it), when ``tune_per_leg``."""
    scale_trim_frac: Annotated[tuple[float, float], tyro.conf.arg(name="scale-trim-bounds")] = (-0.6, 0.6)
    """The left/right and diagonal scale trims (fractions of the scale), when ``tune_per_leg``."""
    fixed_per_leg: Annotated[tuple[float, float, float], tyro.conf.arg(name="per-leg-trims")] = (
        0.0,
        0.0,
        0.0,
    )
    """LR_SCALE_FRAC DIAGONAL_OFFSET DIAGONAL_SCALE_FRAC: where their search starts, or their values
    when they are not searched."""
    frequency_hz: Annotated[tuple[float, float], tyro.conf.arg(name="frequency-bounds")] = (0.5, 3.0)
    """CPG frequency, when ``tune_frequency``."""
    tune_frequency: bool = False
    """Search the frequency too; otherwise it stays at ``fixed_frequency_hz``."""
    fixed_frequency_hz: Annotated[float, tyro.conf.arg(name="frequency-hz")] = 1.0
    """The frequency when it is not tuned."""

    def __post_init__(self) -> None:
        hip_low, hip_high = HIP_RANGE_RAD
        object.__setattr__(self, "offset_rad", _interval("offset_rad", self.offset_rad, hip_low, hip_high))
        object.__setattr__(self, "scale_rad", _interval("scale_rad", self.scale_rad, 0.0, hip_high))
        object.__setattr__(self, "delay_cycles", _interval("delay_cycles", self.delay_cycles, -0.499, 0.499))
        object.__setattr__(
            self, "left_right_rad", _interval("left_right_rad", self.left_right_rad, hip_low, hip_high)
        )
        object.__setattr__(
            self, "diagonal_rad", _interval("diagonal_rad", self.diagonal_rad, hip_low, hip_high)
        )
        object.__setattr__(
            self, "scale_trim_frac", _interval("scale_trim_frac", self.scale_trim_frac, -0.99, 0.99)
        )
        # (the env takes no frequency above MAX_FREQUENCY_HZ: a search past it would fail midway)
        object.__setattr__(
            self, "frequency_hz", _interval("frequency_hz", self.frequency_hz, 1e-3, MAX_FREQUENCY_HZ)
        )
        given = self.fixed_per_leg
        held = (
            tuple(map(float, given))
            if isinstance(given, Sequence) and all(map(is_real_number, given))
            else ()
        )
        if len(held) != len(PER_LEG_PARAMS) or not all(map(math.isfinite, held)):
            raise ValueError(
                f"fixed_per_leg must be three finite numbers {PER_LEG_PARAMS}, got {self.fixed_per_leg!r}"
            )
        HipMapping(**dict(zip(PER_LEG_PARAMS, held, strict=True)))  # a scale trim outside (-1, 1) raises
        object.__setattr__(self, "fixed_per_leg", held)
        trim = self.fixed_left_right_rad
        if not (is_real_number(trim) and math.isfinite(trim) and hip_low <= trim <= hip_high):
            raise ValueError(
                f"fixed_left_right_rad must be a finite number within {HIP_RANGE_RAD}, got {self.fixed_left_right_rad!r}"
            )
        object.__setattr__(
            self, "fixed_frequency_hz", check_frequency(self.fixed_frequency_hz, "fixed_frequency_hz")
        )

    @property
    def names(self) -> tuple[str, ...]:
        """The searched parameters, in vector order."""
        return (
            MAPPING_PARAMS
            + ((LEFT_RIGHT_PARAM,) if self.searches_left_right else ())
            + (PER_LEG_PARAMS if self.tune_per_leg else ())
            + ((FREQUENCY_PARAM,) if self.tune_frequency else ())
        )

    @property
    def searches_left_right(self) -> bool:
        """Whether the steering trim is searched (on its own, or as one of the per-leg trims)."""
        return self.tune_left_right or self.tune_per_leg

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds, vector order."""
        return np.array([self._bounds(n)[0] for n in self.names])

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds, vector order."""
        return np.array([self._bounds(n)[1] for n in self.names])

    def _bounds(self, name: str) -> tuple[float, float]:
        if name == FREQUENCY_PARAM:
            return self.frequency_hz
        if name == "hind_delay_cycles":
            return self.delay_cycles
        if name == LEFT_RIGHT_PARAM:
            return self.left_right_rad
        if name == "diagonal_offset_rad":
            return self.diagonal_rad
        if name.endswith("scale_frac"):
            return self.scale_trim_frac
        return self.offset_rad if name.endswith("offset_rad") else self.scale_rad

    def encode(self, mapping: HipMapping, frequency_hz: float | None = None) -> np.ndarray:
        """A mapping (and frequency) as a point of [0, 1]^d, checking it lies within the bounds."""
        if not self.searches_left_right and mapping.left_right_offset_rad != self.fixed_left_right_rad:
            raise ValueError(
                f"start point left_right_offset_rad={mapping.left_right_offset_rad!r} differs from the "
                f"fixed trim {self.fixed_left_right_rad!r}: set fixed_left_right_rad to it, or search it"
            )
        held = [
            f"{n}={getattr(mapping, n)!r}"
            for n, fixed in self.per_leg_defaults.items()
            if getattr(mapping, n) != fixed
        ]
        if held and not self.tune_per_leg:
            raise ValueError(
                f"start point {', '.join(held)} differs from fixed_per_leg {self.fixed_per_leg}: set "
                "fixed_per_leg to it, or search it with tune_per_leg"
            )
        values = asdict(mapping) | {
            FREQUENCY_PARAM: self.fixed_frequency_hz if frequency_hz is None else frequency_hz
        }
        raw = np.array([float(values[n]) for n in self.names])
        outside = [
            f"{n}={float(v)!r}"
            for n, v, lo, hi in zip(self.names, raw, self.lower, self.upper, strict=True)
            if not lo <= v <= hi
        ]
        if outside:
            raise ValueError(f"start point {', '.join(outside)} lies outside the search bounds")
        return (raw - self.lower) / (self.upper - self.lower)

    def clip(self, mapping: HipMapping) -> HipMapping:
        """The nearest mapping within the bounds (a trim that is not searched: the fixed one)."""
        values = {n: float(np.clip(v, *self._bounds(n))) for n, v in asdict(mapping).items()}
        if not self.searches_left_right:
            values[LEFT_RIGHT_PARAM] = self.fixed_left_right_rad
        if not self.tune_per_leg:
            values |= self.per_leg_defaults
        return HipMapping(**values)

    @property
    def per_leg_defaults(self) -> dict[str, float]:
        """``fixed_per_leg`` as HipMapping fields."""
        return dict(zip(PER_LEG_PARAMS, self.fixed_per_leg, strict=True))

    def held_fixed(self, mapping: HipMapping) -> HipMapping:
        """``mapping`` with the space's fixed trims: where a search starts from five numbers."""
        return replace(mapping, left_right_offset_rad=self.fixed_left_right_rad, **self.per_leg_defaults)

    def decode(self, unit: np.ndarray) -> tuple[HipMapping, float]:
        """A point of [0, 1]^d as (mapping, frequency_hz); out-of-range coordinates are clipped."""
        raw = self.lower + np.clip(unit, 0.0, 1.0) * (self.upper - self.lower)
        # Rounded to what mapping.yaml will hold, so every figure is of the values written there
        # (the gaits are chaotic enough that the fifth decimal can decide a fall).
        values = dict(zip(self.names, (round(float(v), DECIMALS) for v in raw), strict=True))
        frequency = values.pop(FREQUENCY_PARAM, self.fixed_frequency_hz)
        values.setdefault(LEFT_RIGHT_PARAM, self.fixed_left_right_rad)
        for name, fixed in self.per_leg_defaults.items():
            values.setdefault(name, fixed)
        return HipMapping(**values), float(frequency)


__all__ = [
    "DECIMALS",
    "FREQUENCY_PARAM",
    "LEFT_RIGHT_PARAM",
    "MAPPING_PARAMS",
    "PER_LEG_PARAMS",
    "SearchSpace",
]
