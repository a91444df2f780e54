"""Settings drawn from ranges: a value or a (low, high) pair, checked, and drawn uniformly from
the env's generator (the perturbations' and the body's settings share these).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cpg_env.core.checks import is_real_number

Range = tuple[float, float]
"""A (low, high) range a value is drawn from, uniformly; low == high is that value, drawn without
using the generator."""


def finite_value(where: str, value: object, what: str) -> float:
    """``value`` as a float if it is a finite real number, else a ValueError naming ``where`` and ``what``."""
    if not (is_real_number(value) and math.isfinite(value)):
        raise ValueError(f"{where} must be {what}, got {value!r}")
    return float(value)


def value_range(where: str, value: object, low_bound: float, *, open_low: bool = False) -> Range:
    """``value`` (a number, or a (low, high) pair) as a checked range within [low_bound, inf)
    (or (low_bound, inf) with ``open_low``), or a ValueError naming it and the valid range."""
    bound = f"({low_bound:g}, inf)" if open_low else f"[{low_bound:g}, inf)"
    what = "a number or a (low, high) pair of finite numbers" + (
        f" in {bound}" if low_bound > -math.inf else ""
    )
    if is_real_number(value):
        pair = (value, value)
    elif is_pair(value):
        pair = tuple(value)
    else:
        raise ValueError(f"{where} must be {what}, got {value!r}")
    if not all(is_real_number(v) and math.isfinite(v) for v in pair):
        raise ValueError(f"{where} must be {what}, got {value!r}")
    low, high = (float(v) for v in pair)
    for v in (low, high):
        if v < low_bound or (open_low and v == low_bound):
            raise ValueError(f"{where} must be {what}, got {value!r}: {v!r} lies outside {bound}")
    if low > high:
        raise ValueError(
            f"{where} must be {what} with low <= high, got {value!r}: low {low!r} > high {high!r}"
        )
    return low, high


def is_pair(value: object) -> bool:
    """Whether ``value`` is a two-element sequence (not a string)."""
    return isinstance(value, Sequence) and not isinstance(value, str | bytes) and len(value) == 2


def draw(np_random: np.random.Generator, bounds: Range) -> float:
    """A uniform draw from ``bounds``; a fixed value (low == high) is returned without a draw, so
    fixed settings leave the episode's other draws where they were."""
    low, high = bounds
    return low if low == high else float(np_random.uniform(low, high))


__all__ = ["Range", "draw", "finite_value", "is_pair", "value_range"]
