"""Foot contacts as the env and the metrics read them: a bool (N, 4) array in leg order, and the
debounce that turns a foot's landing bounce into one stance.

It lives in ``core`` because the env's gait-keeping reward debounces online what the metrics
debounce over a whole episode, and both must use the same rule.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cpg_env.core.gaits import LEGS

_N_LEGS = len(LEGS)

DEFAULT_CONTACT_DEBOUNCE_S = 0.06
"""Contact or no-contact runs this short, between longer ones, count as chatter (see debounce_contacts)."""


def validate_contacts(contacts: np.ndarray | Sequence, n: int | None = None) -> np.ndarray:
    """Return contacts as a bool (N, 4) array, raising on a wrong shape or non-binary values."""
    c = np.asarray(contacts)
    expected = f"({n}, {_N_LEGS})" if n is not None else f"(N, {_N_LEGS})"
    if c.ndim != 2 or c.shape[1] != _N_LEGS or (n is not None and c.shape[0] != n):
        raise ValueError(f"contacts has shape {c.shape}, expected {expected} with legs in order {LEGS}")
    if c.dtype != bool:
        # Accept 0/1 integer or float logs, but not e.g. contact forces passed by mistake.
        if not np.all((c == 0) | (c == 1)):
            raise ValueError("contacts must be bool (or 0/1), got values other than 0 and 1")
        c = c.astype(bool)
    return c


def _flip_short_runs(column: np.ndarray, value: bool, max_len: int) -> np.ndarray:
    """Flip interior runs of ``value`` no longer than ``max_len`` samples (runs at either end stay)."""
    out = column.copy()
    edges = np.flatnonzero(np.diff(column.astype(np.int8))) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [column.size]])
    for start, end in zip(starts[1:-1], ends[1:-1], strict=True):
        if column[start] == value and end - start <= max_len:
            out[start:end] = not value
    return out


def debounce_contacts(contacts: np.ndarray | Sequence, max_run_samples: int) -> np.ndarray:
    """Contacts with chatter removed: gaps, then touches, of <= ``max_run_samples`` are flipped.

    A foot bouncing on landing reads as several touchdowns a few milliseconds apart, which would
    multiply the touchdowns per cycle; gait analysis treats such runs as one stance (a gap) or as
    no stance (a brief touch in swing).
    """
    c = validate_contacts(contacts)
    if max_run_samples <= 0:
        return c.copy()
    out = np.empty_like(c)
    for leg in range(c.shape[1]):
        closed = _flip_short_runs(c[:, leg], False, max_run_samples)
        out[:, leg] = _flip_short_runs(closed, True, max_run_samples)
    return out


def debounce_samples(control_dt_s: float, debounce_s: float) -> int:
    """How many control steps ``debounce_s`` spans (0 turns debouncing off)."""
    if not (math.isfinite(control_dt_s) and control_dt_s > 0):
        raise ValueError(f"control_dt_s must be a finite number > 0, got {control_dt_s!r}")
    if not (math.isfinite(debounce_s) and debounce_s >= 0):
        raise ValueError(f"debounce_s must be a finite number >= 0, got {debounce_s!r}")
    return math.floor(debounce_s / control_dt_s + 1e-9) if debounce_s > 0 else 0
