"""Footfall fidelity: how well each foot follows the CPG's cycle and the gait table, from contacts.

Everything here is pure numpy and works on what the env records at each control step, so the
same functions score a simulated episode, a logged hardware run or a synthetic test sequence.

Conventions
-----------
* Legs are ordered ``LEGS = ("LF", "LH", "RH", "RF")``; every (4,) array follows that order.
* A *touchdown* is the first sample at which a foot is in contact after a sample without
  contact. A foot already down at the first sample has no touchdown there, because when it
  landed is unknown.
* Footfalls are counted on the CPG's own cycle, the unwrapped phase of its LF oscillator, never
  on a stride period estimated from the contacts: a foot that steps twice a cycle then shows as
  two touchdowns per cycle instead of as a faster stride. A leg's *touchdown phase* is where on
  that cycle it lands (circular mean, in [0, 1)), and its *lag* is its touchdown phase less LF's.
  This matches gait tables such as trot = {LF: 0, LH: .5, RH: 0, RF: .5}: a leg in contact while
  ``((cycle - phase) % 1) < duty`` has lag ``phase``.
* Phases are compared on the circle: 0.9 and 0.1 are 0.2 cycle apart, not 0.8.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cpg_env.core.contacts import (
    DEFAULT_CONTACT_DEBOUNCE_S,
    debounce_contacts,
    debounce_samples,
)
from cpg_env.core.contacts import validate_contacts as _validate_contacts
from cpg_env.core.gaits import LEGS
from cpg_env.lab.trace import EpisodeTrace, _as_phase_array, _validate_times_and_contacts

_N_LEGS = len(LEGS)


# ---------------------------------------------------------------------------------------------
# Circular helpers (phases in cycles)
# ---------------------------------------------------------------------------------------------


def _wrap_unit(phase: np.ndarray | float) -> np.ndarray:
    """Wrap phases into [0, 1), guarding against -1e-17 % 1 == 1.0."""
    wrapped = np.mod(phase, 1.0)
    return np.where(wrapped >= 1.0, 0.0, wrapped)


def _wrap_signed(phase: np.ndarray | float) -> np.ndarray:
    """Wrap phase differences into [-0.5, 0.5) cycle."""
    return _wrap_unit(np.asarray(phase) + 0.5) - 0.5


# ---------------------------------------------------------------------------------------------
# Gait statistics from contact sequences
# ---------------------------------------------------------------------------------------------


def touchdown_times(t_s: np.ndarray | Sequence[float], contacts: np.ndarray | Sequence) -> list[np.ndarray]:
    """Per leg (LEGS order), the times of the samples where contact goes False -> True."""
    t, c = _validate_times_and_contacts(t_s, contacts)
    # A touchdown is stamped at the first sample in contact; every leg shares this one-sample
    # lag, so it cancels out of phases and periods.
    landed = c[1:] & ~c[:-1]
    return [t[1:][landed[:, leg]] for leg in range(_N_LEGS)]


def duty_factors(contacts: np.ndarray | Sequence) -> np.ndarray:
    """(4,) fraction of samples in which each leg is in contact."""
    c = _validate_contacts(contacts)
    if c.shape[0] == 0:
        raise ValueError("contacts has no samples (shape (0, 4)); duty factors are undefined")
    # Counting samples assumes a fixed control step, which is how the env records.
    return c.mean(axis=0)


def _leg_periods_s(touchdowns: list[np.ndarray]) -> np.ndarray:
    """Mean touchdown interval per leg, nan for legs with fewer than two touchdowns."""
    periods = np.full(_N_LEGS, np.nan)
    for leg, times in enumerate(touchdowns):
        if times.shape[0] >= 2:
            # (last - first) / count telescopes the intervals, so quantisation error of one
            # sample is spread over all strides instead of showing up in each interval.
            periods[leg] = (times[-1] - times[0]) / (times.shape[0] - 1)
    return periods


def stride_frequency_hz(t_s: np.ndarray | Sequence[float], contacts: np.ndarray | Sequence) -> float:
    """Stride frequency from the contacts alone: median over stepping legs of 1 / mean
    touchdown interval; nan if none. A foot that steps twice a cycle doubles it, so set beside
    the CPG's frequency it shows extra footfalls."""
    periods = _leg_periods_s(touchdown_times(t_s, contacts))
    stepping = periods[np.isfinite(periods)]
    if stepping.size == 0:
        return math.nan
    return float(1.0 / np.median(stepping))


# ---------------------------------------------------------------------------------------------
# Footfall fidelity, measured against the CPG's own cycle
# ---------------------------------------------------------------------------------------------

ENTRAINED_TOUCHDOWNS_PER_CYCLE: tuple[float, float] = (0.9, 1.1)
"""A leg entrained to the CPG lands this many times per oscillator cycle."""
ENTRAINED_MIN_LOCKING = 0.9
"""Smallest phase locking R of an entrained leg's touchdowns (1: the same phase every cycle)."""
ENTRAINED_MIN_CLEAN_FRACTION = 0.8
"""Smallest fraction of an entrained leg's cycles that hold one touchdown near its mean phase."""
CLEAN_WINDOW_CYCLES = 0.1
"""How far from its mean phase a clean cycle's single touchdown may be."""
ENTRAINED_MAX_LAG_ERROR_CYCLES = 0.1
"""Largest |footfall lag behind LF - the table's| of an entrained gait."""
SPLIT_PAIR_MAX_CYCLES = 2 * ENTRAINED_MAX_LAG_ERROR_CYCLES
"""Two feet the table puts this close apart (but not together) must land in its order: within
the lag bound alone, the gallops' 0.1-cycle splits could close or turn round, and a bound would
pass for a gallop."""


@dataclass(frozen=True)
class FootfallFidelity:
    """How well each foot follows the CPG: per leg (LEGS order) figures and one verdict.

    Every figure is counted on the oscillator's own cycle (its unwrapped phase), never on a
    stride period estimated from the contacts, so a foot that steps twice a cycle, lands at a
    drifting phase or never lands cannot hide.
    """

    cycles: float
    """Oscillator cycles in the scored window."""
    touchdowns_per_cycle: np.ndarray
    """(4,) touchdowns divided by cycles (1 in an entrained gait)."""
    locking: np.ndarray
    """(4,) phase locking R = |mean exp(2 pi i phase)| of the touchdowns (0 with none)."""
    clean_cycle_fraction: np.ndarray
    """(4,) fraction of whole cycles, centred on the leg's mean touchdown phase, that hold exactly
    one touchdown, within ``CLEAN_WINDOW_CYCLES`` of that phase."""
    duty_factor: np.ndarray
    """(4,) fraction of the window's samples in contact."""
    touchdown_phase: np.ndarray
    """(4,) circular-mean touchdown phase on the oscillator cycle, in [0, 1); nan with none."""
    lag: np.ndarray
    """(4,) mean footfall lag behind LF in cycles, in [0, 1) (LF: 0); nan if either never lands."""
    lag_error: np.ndarray
    """(4,) lag - table, wrapped to [-0.5, 0.5) (positive: lands late); nan if lag is nan."""
    leg_entrained: np.ndarray
    """(4,) bool, the leg meets every per-leg bound (rate, locking, clean cycles, lag)."""
    order_violation: float = 0.0
    """Summed cycles by which the feet of each split pair (:data:`SPLIT_PAIR_MAX_CYCLES`) land on
    the wrong side of each other (0: every such pair in the table's order; nan if a leg never lands)."""

    @property
    def order_kept(self) -> bool:
        """Every pair the table splits by at most SPLIT_PAIR_MAX_CYCLES lands in its order."""
        return self.order_violation == 0.0

    @property
    def entrained(self) -> bool:
        """Every leg lands once a cycle, phase-locked, cleanly and at the table's lag, and the
        table's split pairs land in its order."""
        return bool(np.all(self.leg_entrained)) and self.order_kept

    _ROW_FIELDS: ClassVar[tuple[tuple[str, str], ...]] = (
        ("touchdowns_per_cycle", "touchdowns_per_cycle"),
        ("locking", "locking"),
        ("clean_cycles", "clean_cycle_fraction"),
        ("duty", "duty_factor"),
        ("touchdown_phase", "touchdown_phase"),
        ("lag", "lag"),
        ("lag_error", "lag_error"),
    )

    @classmethod
    def row_keys(cls) -> list[str]:
        """The keys of :meth:`as_row`, in order."""
        keys = ["cycles", "entrained", "legs_entrained", "max_abs_lag_error_cycles", "order_violation_cycles"]
        return keys + [f"{prefix}_{leg}" for prefix, _ in cls._ROW_FIELDS for leg in LEGS]

    def as_row(self) -> dict[str, float]:
        """Flat figures for result tables: ``entrained`` (1.0 or 0.0), ``touchdowns_per_cycle_LF``,
        ``locking_LF``, ``clean_cycles_LF``, ``duty_LF``, ``touchdown_phase_LF``, ``lag_LF``,
        ``lag_error_LF``, ... (see :meth:`row_keys`)."""
        lag_errors = np.abs(self.lag_error[1:])
        row: dict[str, float] = {
            "cycles": self.cycles,
            "entrained": float(self.entrained),
            "legs_entrained": float(np.sum(self.leg_entrained)),
            # nan if a leg never lands: its lag is unknown, not small
            "max_abs_lag_error_cycles": float(np.max(lag_errors))
            if np.all(np.isfinite(lag_errors))
            else math.nan,
            "order_violation_cycles": float(self.order_violation),
        }
        for prefix, field_name in self._ROW_FIELDS:
            values = getattr(self, field_name)
            row.update({f"{prefix}_{leg}": float(v) for leg, v in zip(LEGS, values, strict=True)})
        return row


def footfall_fidelity(
    t_s: np.ndarray | Sequence[float],
    contacts: np.ndarray | Sequence,
    oscillator_phase_rad: np.ndarray | Sequence[float],
    target_phases: Mapping[str, float] | np.ndarray | Sequence[float],
    *,
    warmup_s: float = 0.0,
    debounce_samples: int = 0,
) -> FootfallFidelity:
    """Score each foot's touchdowns against the oscillator's cycle and the gait table.

    ``oscillator_phase_rad`` is the LF oscillator's phase at each sample (wrapped or not: it is
    unwrapped here, which needs less than half a cycle between samples; a phase reset may step it
    back now and then). Contacts are debounced
    over the whole episode (runs of at most ``debounce_samples`` are chatter), then only samples
    with ``t_s >= t_s[0] + warmup_s`` are scored. A touchdown is stamped at its first sample in
    contact, at that sample's oscillator phase.
    """
    t, c = _validate_times_and_contacts(t_s, contacts)
    phase = np.asarray(oscillator_phase_rad, dtype=float)
    if phase.shape != t.shape:
        raise ValueError(f"oscillator_phase_rad has shape {phase.shape}, expected {t.shape} to match t_s")
    if not np.all(np.isfinite(phase)):
        k = int(np.argmax(~np.isfinite(phase)))
        raise ValueError(f"oscillator_phase_rad must be finite, got {phase[k]!r} at sample {k}")
    target = _as_phase_array(target_phases, "target_phases")
    warmup = float(warmup_s)
    if not (math.isfinite(warmup) and warmup >= 0):
        raise ValueError(f"warmup_s must be a finite number >= 0, got {warmup_s!r}")
    cycle = np.unwrap(phase) / (2.0 * np.pi)
    # A phase-resetting generator may step back a little at a reset; a phase that mostly runs
    # backwards is a sign convention turned round (or the wrong signal), not a gait.
    if np.count_nonzero(np.diff(cycle) < 0) > 0.5 * (cycle.size - 1):
        raise ValueError("oscillator_phase_rad runs backwards; the CPG's phase advances")
    c = debounce_contacts(c, debounce_samples)
    steady = np.flatnonzero(t >= t[0] + warmup)
    if steady.size < 2:
        raise ValueError(f"warmup_s={warmup_s!r} leaves fewer than two samples of {t.shape[0]} to score")
    first = int(steady[0])
    c, cycle = c[first:], cycle[first:]
    n_cycles = float(cycle[-1] - cycle[0])
    if n_cycles <= 0:
        raise ValueError("the oscillator did not advance in the scored window; footfalls need its cycle")

    landed = c[1:] & ~c[:-1]
    rate, locking, clean = np.zeros(_N_LEGS), np.zeros(_N_LEGS), np.zeros(_N_LEGS)
    mean_phase = np.full(_N_LEGS, np.nan)
    for leg in range(_N_LEGS):
        at = cycle[1:][landed[:, leg]]
        rate[leg] = at.size / n_cycles
        if at.size == 0:
            continue
        unit = np.exp(2j * np.pi * at)
        resultant = unit.mean()
        locking[leg] = abs(resultant)
        mean_phase[leg] = float(_wrap_unit(np.angle(resultant) / (2.0 * np.pi)))
        clean[leg] = _clean_cycle_fraction(at, mean_phase[leg], cycle[0], cycle[-1])
    lag = _wrap_unit(mean_phase - mean_phase[0])  # nan propagates
    # the table's lags behind LF (every shipped table has LF at 0, a custom one need not)
    lag_error = _wrap_signed(lag - (target - target[0]))
    low, high = ENTRAINED_TOUCHDOWNS_PER_CYCLE
    with np.errstate(invalid="ignore"):
        leg_ok = (
            (rate >= low)
            & (rate <= high)
            & (locking >= ENTRAINED_MIN_LOCKING)
            & (clean >= ENTRAINED_MIN_CLEAN_FRACTION)
            & (np.abs(lag_error) <= ENTRAINED_MAX_LAG_ERROR_CYCLES)
        )
    return FootfallFidelity(
        cycles=n_cycles,
        touchdowns_per_cycle=rate,
        locking=locking,
        clean_cycle_fraction=clean,
        duty_factor=c.mean(axis=0),
        touchdown_phase=mean_phase,
        lag=lag,
        lag_error=lag_error,
        leg_entrained=leg_ok,
        order_violation=split_order_violation(lag, target),
    )


def split_order_violation(lag: np.ndarray, target: np.ndarray) -> float:
    """Cycles by which the table's split pairs land on the wrong side of each other, summed.

    For every two legs the table puts 0 < |d| <= SPLIT_PAIR_MAX_CYCLES apart (d wrapped to
    [-0.5, 0.5)), the measured lag difference m must have d's sign; each pair adds max(0, -m sign d).
    Only the gallops have such pairs among the shipped tables. nan if a leg of a pair never lands.
    """
    total = 0.0
    for i in range(_N_LEGS):
        for j in range(i + 1, _N_LEGS):
            d = float(_wrap_signed(target[j] - target[i]))
            if d == 0.0 or abs(d) > SPLIT_PAIR_MAX_CYCLES + 1e-9:
                continue
            wrong_way = -float(_wrap_signed(lag[j] - lag[i])) * math.copysign(1.0, d)
            if not math.isfinite(wrong_way):
                return math.nan  # a leg of the pair never landed: its order is unknown, not kept
            total += max(0.0, wrong_way)
    return total


def cycles_until_entrained(
    t_s: np.ndarray | Sequence[float],
    contacts: np.ndarray | Sequence,
    oscillator_phase_rad: np.ndarray | Sequence[float],
    target_phases: Mapping[str, float] | np.ndarray | Sequence[float],
    start_s: float,
    end_s: float,
    *,
    window_cycles: int = 3,
    debounce_samples: int = 0,
) -> float:
    """Whole CPG cycles after ``start_s`` (a gait switch) until the feet are entrained on the table.

    A window of ``window_cycles`` cycles slides forward one cycle at a time from ``start_s``; the
    answer is how many cycles it had moved when :func:`footfall_fidelity` first calls the window
    entrained (0: entrained from the switch on). nan if no window that ends by ``end_s`` is.
    """
    t, c = _validate_times_and_contacts(t_s, contacts)
    cycle = np.unwrap(np.asarray(oscillator_phase_rad, dtype=float)) / (2.0 * np.pi)
    if cycle.shape != t.shape:
        raise ValueError(f"oscillator_phase_rad has shape {cycle.shape}, expected {t.shape} to match t_s")
    if not (isinstance(window_cycles, int) and window_cycles >= 1):
        raise ValueError(f"window_cycles must be an int >= 1, got {window_cycles!r}")
    c = debounce_contacts(c, debounce_samples)  # over the whole episode, as footfall_fidelity would
    inside = (t >= start_s - 1e-9) & (t <= end_s + 1e-9)
    if np.count_nonzero(inside) < 2:
        return math.nan
    first, last = cycle[inside][0], cycle[inside][-1]
    shift = 0
    while first + shift + window_cycles <= last + 1e-9:
        window = inside & (cycle >= first + shift) & (cycle <= first + shift + window_cycles)
        if np.count_nonzero(window) >= 2:
            fidelity = footfall_fidelity(t[window], c[window], cycle[window] * 2.0 * np.pi, target_phases)
            if fidelity.entrained:
                return float(shift)
        shift += 1
    return math.nan


def cycle_starts(t_s: np.ndarray, oscillator_phase_rad: np.ndarray) -> np.ndarray:
    """Times at which the unwrapped oscillator phase passes a whole cycle (linear in between);
    none without a phase (direct mode runs no generator: its phase is nan) or with one that does
    not advance."""
    phase = np.asarray(oscillator_phase_rad, dtype=float)
    if phase.size < 2 or not np.all(np.isfinite(phase)):
        return np.empty(0)
    cycles = np.unwrap(phase) / (2.0 * np.pi)
    if not np.all(np.diff(cycles) > 0):
        return np.empty(0)
    whole = np.arange(math.ceil(cycles[0]), math.floor(cycles[-1]) + 1)
    return np.interp(whole, cycles, np.asarray(t_s, dtype=float))


def table_touchdowns(
    fidelity: FootfallFidelity | None, starts: np.ndarray, table: Sequence[float]
) -> list[np.ndarray]:
    """Per leg, the times the table puts its touchdowns: one a cycle, at LF's mean touchdown phase
    plus the leg's lag, from one cycle before the first of ``starts`` (:func:`cycle_starts`) on;
    none without a verdict, an LF touchdown or two cycle starts."""
    if fidelity is None or not math.isfinite(fidelity.touchdown_phase[0]) or starts.size < 2:
        return [np.empty(0) for _ in table]
    period = float(np.mean(np.diff(starts)))
    starts = np.concatenate([[starts[0] - period], starts])  # so the ticks do not begin late
    return [starts + (fidelity.touchdown_phase[0] + lag) * period for lag in table]


@dataclass(frozen=True)
class FootfallMarks:
    """What a footfall chart draws of one episode (the diagram and the video's panel alike)."""

    stance: np.ndarray
    """(N, 4) debounced contacts: the black bars."""
    fidelity: FootfallFidelity | None
    """The verdict from ``warmup_s`` on; None if there is nothing to score (too short, or direct
    mode, which runs no generator)."""
    cycle_starts: np.ndarray
    """:func:`cycle_starts`: the dotted lines."""
    table_touchdowns: list[np.ndarray]
    """:func:`table_touchdowns`, per leg: the red ticks."""


def footfall_marks(
    trace: EpisodeTrace,
    table: Sequence[float],
    dt_s: float,
    warmup_s: float,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
) -> FootfallMarks:
    """The bars, verdict, cycle lines and table ticks of ``trace`` against ``table`` (LEGS order)."""
    k = debounce_samples(dt_s, contact_debounce_s)
    try:
        fidelity = footfall_fidelity(
            trace.t_s,
            trace.contacts,
            trace.oscillator_phase_rad,
            table,
            warmup_s=warmup_s,
            debounce_samples=k,
        )
    except ValueError:  # too short, or a generator that never ran (direct mode)
        fidelity = None
    starts = cycle_starts(trace.t_s, trace.oscillator_phase_rad)
    return FootfallMarks(
        debounce_contacts(trace.contacts, k), fidelity, starts, table_touchdowns(fidelity, starts, table)
    )


def _clean_cycle_fraction(touchdowns: np.ndarray, mean_phase: float, start: float, end: float) -> float:
    """Fraction of the whole cycles [mean + j - 1/2, mean + j + 1/2) inside [start, end] that hold
    exactly one of ``touchdowns`` (unwrapped cycles), and that one within the clean window."""
    first = math.ceil(start - mean_phase + 0.5)
    last = math.floor(end - mean_phase - 0.5)  # the last j whose cycle ends by ``end``
    if last < first:
        return 0.0
    centres = mean_phase + np.arange(first, last + 1)
    index = np.floor(touchdowns - mean_phase + 0.5).astype(int) - first
    inside = (index >= 0) & (index < centres.size)
    counts = np.bincount(index[inside], minlength=centres.size)
    near = np.abs(touchdowns[inside] - centres[index[inside]]) <= CLEAN_WINDOW_CYCLES + 1e-12
    near_counts = np.bincount(index[inside][near], minlength=centres.size)
    return float(np.mean((counts == 1) & (near_counts == 1)))


# ---------------------------------------------------------------------------------------------
# Comparing phases with a gait table
# ---------------------------------------------------------------------------------------------


def phase_errors(
    measured: Mapping[str, float] | np.ndarray | Sequence[float],
    target: Mapping[str, float] | np.ndarray | Sequence[float],
) -> np.ndarray:
    """(4,) signed measured - target phase in cycles, wrapped to [-0.5, 0.5); nan stays nan."""
    m = _as_phase_array(measured, "measured")
    g = _as_phase_array(target, "target")
    # Positive means the leg lands later in the stride than the table asks for.
    return _wrap_signed(m - g)
