"""Per-episode gait metrics for a quadruped (footfall fidelity, duty, energy and stability), and
their mean and spread over episodes.

Everything here is pure numpy and works on what the env records at each control step, so the
same functions score a simulated episode, a logged hardware run or a synthetic test sequence.
The footfall figures, and the conventions they count by (leg order, touchdowns, phases on the
CPG's cycle), live in :mod:`cpg_env.lab.footfalls`; the episode record in
:mod:`cpg_env.lab.trace`. Both are importable from here, as they always were.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from cpg_env.core.contacts import (
    DEFAULT_CONTACT_DEBOUNCE_S,
    debounce_contacts,
    debounce_samples,
)
from cpg_env.core.gaits import LEGS
from cpg_env.lab.footfalls import (
    CLEAN_WINDOW_CYCLES,
    ENTRAINED_MAX_LAG_ERROR_CYCLES,
    ENTRAINED_MIN_CLEAN_FRACTION,
    ENTRAINED_MIN_LOCKING,
    ENTRAINED_TOUCHDOWNS_PER_CYCLE,
    SPLIT_PAIR_MAX_CYCLES,
    FootfallFidelity,
    FootfallMarks,
    cycle_starts,
    cycles_until_entrained,
    duty_factors,
    footfall_fidelity,
    footfall_marks,
    phase_errors,
    split_order_violation,
    stride_frequency_hz,
    table_touchdowns,
    touchdown_times,
)
from cpg_env.lab.trace import EpisodeTrace, _as_phase_array

__all__ = [
    "CLEAN_WINDOW_CYCLES",
    "DEFAULT_CONTACT_DEBOUNCE_S",
    "ENTRAINED_MAX_LAG_ERROR_CYCLES",
    "ENTRAINED_MIN_CLEAN_FRACTION",
    "ENTRAINED_MIN_LOCKING",
    "ENTRAINED_TOUCHDOWNS_PER_CYCLE",
    "LEGS",
    "SPLIT_PAIR_MAX_CYCLES",
    "STANDARD_GRAVITY_M_S2",
    "EpisodeTrace",
    "FootfallFidelity",
    "FootfallMarks",
    "cost_of_transport",
    "cycle_starts",
    "cycles_until_entrained",
    "debounce_contacts",
    "debounce_samples",
    "duty_factors",
    "episode_metrics",
    "footfall_fidelity",
    "footfall_marks",
    "format_summary",
    "froude_number",
    "heading_change_turns",
    "phase_errors",
    "split_order_violation",
    "stride_frequency_hz",
    "summarize",
    "table_touchdowns",
    "touchdown_times",
]
"""This module's own names, and the footfall and trace names it has always offered."""

STANDARD_GRAVITY_M_S2 = 9.81


def _require_positive(value: float, name: str) -> float:
    """Return value as a float, raising if it is not finite and > 0."""
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


# ---------------------------------------------------------------------------------------------
# Energetics and dynamic similarity
# ---------------------------------------------------------------------------------------------


def cost_of_transport(
    energy_j: float,
    mass_kg: float,
    distance_m: float,
    gravity: float = STANDARD_GRAVITY_M_S2,
) -> float:
    """Dimensionless cost of transport energy / (m g d); inf if distance_m <= 0."""
    energy = float(energy_j)
    if not (math.isfinite(energy) and energy >= 0):
        raise ValueError(f"energy_j must be a finite number >= 0, got {energy_j!r}")
    mass = _require_positive(mass_kg, "mass_kg")
    g = _require_positive(gravity, "gravity")
    distance = float(distance_m)
    if math.isnan(distance):
        raise ValueError(f"distance_m must be a number, got {distance_m!r}")
    # Going nowhere (or backwards) for any energy is infinitely costly; callers comparing
    # gaits then rank such episodes last rather than getting a negative cost.
    if distance <= 0:
        return math.inf
    return energy / (mass * g * distance)


def froude_number(speed_m_s: float, leg_length_m: float, gravity: float = STANDARD_GRAVITY_M_S2) -> float:
    """Froude number v^2 / (g L), so gaits of differently sized animals can be compared."""
    speed = float(speed_m_s)
    if not math.isfinite(speed):
        raise ValueError(f"speed_m_s must be finite, got {speed_m_s!r}")
    leg = _require_positive(leg_length_m, "leg_length_m")
    g = _require_positive(gravity, "gravity")
    return speed**2 / (g * leg)


# ---------------------------------------------------------------------------------------------
# One episode, many episodes
# ---------------------------------------------------------------------------------------------


def _rms(values: np.ndarray) -> float:
    """Root mean square of an array."""
    return float(np.sqrt(np.mean(np.square(values))))


def episode_metrics(
    trace: EpisodeTrace,
    *,
    target_phases: Mapping[str, float] | np.ndarray | Sequence[float],
    mass_kg: float,
    leg_length_m: float,
    warmup_s: float = 0.0,
) -> dict[str, float]:
    """All per-episode metrics as a flat dict of floats, ready for summarize() and tables.

    The gait figures are :func:`footfall_fidelity`'s (its :meth:`FootfallFidelity.as_row`),
    scored on samples with ``t_s >= t_s[0] + warmup_s`` (nan, and not entrained, if fewer than
    two remain), as is the contacts' own stride frequency. ``phase_error_cycles`` is the mean
    |lag error| of LH, RH and RF, a leg that never lands counting 0.5 cycle. Distance, speed,
    energy, cost of transport, roll/pitch RMS, drift and the heading change use the whole episode. Contacts are taken
    as they are: debounce them first (:func:`debounce_contacts`).
    """
    if not isinstance(trace, EpisodeTrace):
        raise ValueError(f"trace must be an EpisodeTrace, got {type(trace).__name__}")
    target = _as_phase_array(target_phases, "target_phases")
    mass = _require_positive(mass_kg, "mass_kg")
    leg_length = _require_positive(leg_length_m, "leg_length_m")
    warmup = float(warmup_s)
    if not (math.isfinite(warmup) and warmup >= 0):
        raise ValueError(f"warmup_s must be a finite number >= 0, got {warmup_s!r}")

    t = trace.t_s
    duration_s = float(t[-1] - t[0])
    distance_m = float(trace.x_m[-1] - trace.x_m[0])
    mean_speed_m_s = distance_m / duration_s if duration_s > 0 else math.nan
    # Trapezoid rule written out so it does not depend on numpy's trapz -> trapezoid rename.
    energy_j = float(np.sum(0.5 * (trace.power_w[1:] + trace.power_w[:-1]) * np.diff(t)))

    steady = t >= t[0] + warmup
    if np.count_nonzero(steady) >= 2 and np.ptp(np.unwrap(trace.oscillator_phase_rad[steady])) > 0:
        fidelity = footfall_fidelity(t, trace.contacts, trace.oscillator_phase_rad, target, warmup_s=warmup)
        gait = fidelity.as_row()
        freq_hz = stride_frequency_hz(t[steady], trace.contacts[steady])
    else:
        # nothing to score: no leg is entrained, and every figure is unknown
        gait = dict.fromkeys(FootfallFidelity.row_keys(), math.nan) | {
            "entrained": 0.0,
            "legs_entrained": 0.0,
        }
        freq_hz = math.nan

    metrics: dict[str, float] = {
        "duration_s": duration_s,
        "fell": float(trace.fell),
        "distance_m": distance_m,
        "mean_speed_m_s": mean_speed_m_s,
        "cost_of_transport": cost_of_transport(energy_j, mass, distance_m),
        "energy_j": energy_j,
    }
    metrics |= gait
    metrics["stride_frequency_hz"] = freq_hz
    if math.isfinite(gait["cycles"]):
        errors = np.abs(np.array([gait[f"lag_error_{leg}"] for leg in LEGS[1:]]))
        metrics["phase_error_cycles"] = float(np.mean(np.where(np.isfinite(errors), errors, 0.5)))
    else:
        metrics["phase_error_cycles"] = math.nan
    metrics["roll_rms_rad"] = _rms(trace.roll_rad)
    metrics["pitch_rms_rad"] = _rms(trace.pitch_rad)
    metrics["froude_number"] = (
        froude_number(mean_speed_m_s, leg_length) if math.isfinite(mean_speed_m_s) else math.nan
    )
    metrics["lateral_drift_m"] = float(abs(trace.y_m[-1] - trace.y_m[0]))
    metrics["heading_change_turns"] = heading_change_turns(trace.yaw_rad)
    return metrics


def heading_change_turns(yaw_rad: np.ndarray | None) -> float:
    """How far the torso turned over the episode, in whole turns (signed, + to the left): the
    mark of a gait that circles, whose x-speed reads ~0 however fast it runs. nan if unrecorded."""
    if yaw_rad is None or len(yaw_rad) < 2:
        return math.nan
    unwrapped = np.unwrap(np.asarray(yaw_rad, dtype=float))
    return float((unwrapped[-1] - unwrapped[0]) / (2 * math.pi))


def summarize(rows: Sequence[Mapping[str, float]]) -> dict[str, tuple[float, float]]:
    """Per key, (mean, std) over episodes, ignoring nan; a key that is nan in every row is nan.

    The std is the population std (``ddof=0``, as ``np.nanstd``), so a single episode gives 0.
    A key missing from some rows counts as nan in those rows. Keys keep first-seen order.
    """
    if len(rows) == 0:
        raise ValueError("rows is empty; summarize needs at least one episode's metrics")
    keys: dict[str, None] = {}
    for row in rows:
        keys.update(dict.fromkeys(row))
    summary: dict[str, tuple[float, float]] = {}
    for key in keys:
        values = np.array([float(row.get(key, math.nan)) for row in rows])
        if np.all(np.isnan(values)):
            summary[key] = (math.nan, math.nan)
            continue
        with warnings.catch_warnings():
            # inf - inf inside nanstd (e.g. cost_of_transport of a robot that went nowhere)
            # warns; the nan it returns is the honest answer.
            warnings.simplefilter("ignore", RuntimeWarning)
            summary[key] = (float(np.nanmean(values)), float(np.nanstd(values)))
    return summary


def format_summary(
    summary: Mapping[str, tuple[float, float]],
    keys: Iterable[str] | None = None,
    *,
    decimals: int = 3,
) -> str:
    """One line per key, "key  0.412 ± 0.031", aligned for tables and logs."""
    chosen = list(summary) if keys is None else list(keys)
    missing = [key for key in chosen if key not in summary]
    if missing:
        raise ValueError(f"keys {missing} are not in the summary; available: {list(summary)}")
    if decimals < 0:
        raise ValueError(f"decimals must be >= 0, got {decimals}")
    width = max((len(key) for key in chosen), default=0)
    lines = []
    for key in chosen:
        mean, std = summary[key]
        lines.append(f"{key:<{width}}  {mean:.{decimals}f} ± {std:.{decimals}f}")
    return "\n".join(lines)
