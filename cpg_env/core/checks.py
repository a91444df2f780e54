"""What every argument check in CPGQuad starts from: is the value a real number at all.

``float()`` would take ``"0.5"``, ``True`` and ``np.True_`` as numbers and answer ``"fast"`` with
a bare "could not convert string to float"; the checks built on :func:`real_number`
(:func:`cpg_env.core.cpg.check_positive_finite`, the env's settings, the hip mapping, the gait tables)
refuse them with the setting's name instead.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from dataclasses import fields
from typing import TypeVar

import numpy as np

T = TypeVar("T")


def is_real_number(value: object) -> bool:
    """Whether ``value`` is an int, a float or a numpy one (or a 0-d array of one), but not a
    bool: True is not a phase, a frequency or a weight."""
    if isinstance(value, numbers.Real):
        return not isinstance(value, bool)
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def real_number(name: str, value: object, what: str = "a number") -> float:
    """``value`` as a float, or a ValueError ``{name} must be {what}, got <type> <value>`` unless
    it is a real number (:func:`is_real_number`)."""
    if not is_real_number(value):
        raise ValueError(f"{name} must be {what}, got {type(value).__name__} {value!r}")
    return float(value)  # type: ignore[arg-type]


def real_array(name: str, value: object) -> np.ndarray:
    """``value`` as a new float64 array, or a ValueError naming it unless it is a regular array of
    real numbers (not bools, strings, complex numbers or a ragged nesting)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as error:  # ragged nesting
        raise ValueError(f"{name} must be an array of real numbers, got {value!r} ({error})") from None
    if array.dtype.kind not in "iuf":
        raise ValueError(
            f"{name} must be an array of real numbers, got dtype {array.dtype} ({value!r}); "
            "bools, strings and complex numbers are not taken"
        )
    return np.array(array, dtype=np.float64)


def dataclass_from(name: str, value: object, cls: type[T], example: str = "") -> T:
    """``value`` as a ``cls``: itself, or a plain mapping of its fields (an unknown key is a
    ValueError naming it and the valid ones); anything else a ValueError naming ``name``, the
    value and, where given, an ``example`` mapping. Every settings dataclass that also takes a
    plain mapping (the env's, the perturbations', the terrain's) comes through here."""
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(value) - set(valid))
        if unknown:
            raise ValueError(f"{name}: unknown keys {unknown}; valid keys are {valid}")
        return cls(**value)
    such_as = f" such as {example}" if example else ""
    raise ValueError(
        f"{name} must be a {cls.__name__}, a mapping of its fields{such_as} or None, got {value!r}"
    )


__all__ = ["dataclass_from", "is_real_number", "real_array", "real_number"]
