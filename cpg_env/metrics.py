"""Per-episode gait metrics for a quadruped: duty, stride, phase, energy and stability.

Everything here is pure numpy and works on what the env records at each control step, so the
same functions score a simulated episode, a logged hardware run or a synthetic test sequence.

Conventions
-----------
* Legs are ordered ``LEGS = ("LF", "LH", "RH", "RF")``; every (4,) array follows that order.
* A *touchdown* is the first sample at which a foot is in contact after a sample without
  contact. A foot already down at the first sample has no touchdown there, because when it
  landed is unknown.
* A *touchdown phase* is how far, as a fraction of a stride in [0, 1), a leg's touchdown comes
  after LF's. This matches gait tables such as trot = {LF: 0, LH: .5, RH: 0, RF: .5}, and a
  leg in contact while ``((t * f - phase) % 1) < duty`` has touchdown phase ``phase``.
* Phases are compared on the circle: 0.9 and 0.1 are 0.2 cycle apart, not 0.8.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

LEGS: tuple[str, ...] = ("LF", "LH", "RH", "RF")
STANDARD_GRAVITY_M_S2 = 9.81

_N_LEGS = len(LEGS)


@dataclass(frozen=True)
class EpisodeTrace:
    """What one episode recorded at each control step (arrays of length N)."""

    t_s: np.ndarray
    """(N,) time of each control step, strictly increasing."""
    x_m: np.ndarray
    """(N,) torso x position (forward)."""
    y_m: np.ndarray
    """(N,) torso y position (lateral)."""
    power_w: np.ndarray
    """(N,) mechanical power, sum over joints of |torque * joint velocity|."""
    contacts: np.ndarray
    """(N, 4) bool, foot contact per leg in LEGS order."""
    roll_rad: np.ndarray
    """(N,) torso roll."""
    pitch_rad: np.ndarray
    """(N,) torso pitch."""
    fell: bool
    """Whether the episode ended because the robot fell."""

    def __post_init__(self) -> None:
        """Check shapes and coerce fields to numpy arrays."""
        t_s = _validate_times(self.t_s)
        n = t_s.shape[0]
        # The dataclass is frozen so callers cannot mutate a trace after it has been checked;
        # object.__setattr__ is the sanctioned way to store the coerced arrays.
        object.__setattr__(self, "t_s", t_s)
        for name in ("x_m", "y_m", "power_w", "roll_rad", "pitch_rad"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (n,):
                raise ValueError(f"EpisodeTrace.{name} has shape {value.shape}, expected ({n},) to match t_s")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "contacts", _validate_contacts(self.contacts, n))
        if not isinstance(self.fell, bool | np.bool_):
            raise ValueError(f"EpisodeTrace.fell must be a bool, got {self.fell!r}")
        object.__setattr__(self, "fell", bool(self.fell))


# ---------------------------------------------------------------------------------------------
# Input checking
# ---------------------------------------------------------------------------------------------


def _validate_times(t_s: np.ndarray | Sequence[float]) -> np.ndarray:
    """Return t_s as a float (N,) array, raising if it is empty, non-finite or not increasing."""
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.shape[0] == 0:
        raise ValueError(f"t_s must be a non-empty 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t_s must be finite, got nan or inf values")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise ValueError(f"t_s must be strictly increasing, but t_s[{k}]={t[k]} and t_s[{k + 1}]={t[k + 1]}")
    return t


def _validate_contacts(contacts: np.ndarray | Sequence, n: int | None = None) -> np.ndarray:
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


def _validate_times_and_contacts(
    t_s: np.ndarray | Sequence[float], contacts: np.ndarray | Sequence
) -> tuple[np.ndarray, np.ndarray]:
    """Check t_s and contacts together, so their lengths must agree."""
    t = _validate_times(t_s)
    return t, _validate_contacts(contacts, t.shape[0])


def _as_phase_array(phases: Mapping[str, float] | np.ndarray | Sequence[float], name: str) -> np.ndarray:
    """Return a (4,) float array in LEGS order from a leg -> phase mapping or a sequence."""
    if isinstance(phases, Mapping):
        missing = [leg for leg in LEGS if leg not in phases]
        unknown = [key for key in phases if key not in LEGS]
        if missing or unknown:
            raise ValueError(
                f"{name} must give a phase for exactly the legs {LEGS}; missing {missing}, unknown {unknown}"
            )
        return np.array([float(phases[leg]) for leg in LEGS])
    arr = np.asarray(phases, dtype=float)
    if arr.shape != (_N_LEGS,):
        raise ValueError(f"{name} has shape {arr.shape}, expected ({_N_LEGS},) in leg order {LEGS}")
    return arr


def _require_positive(value: float, name: str) -> float:
    """Return value as a float, raising if it is not finite and > 0."""
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


# ---------------------------------------------------------------------------------------------
# Circular helpers (phases in cycles)
# ---------------------------------------------------------------------------------------------


def _wrap_unit(phase: np.ndarray | float) -> np.ndarray:
    """Wrap phases into [0, 1), guarding against -1e-17 % 1 == 1.0."""
    wrapped = np.mod(phase, 1.0)
    return np.where(wrapped >= 1.0, 0.0, wrapped)


def _circular_mean_cycles(phases: np.ndarray) -> float:
    """Circular mean of phases given in cycles, in [0, 1)."""
    angle = 2.0 * np.pi * np.asarray(phases, dtype=float)
    mean = math.atan2(float(np.mean(np.sin(angle))), float(np.mean(np.cos(angle))))
    return float(_wrap_unit(mean / (2.0 * np.pi)))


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
    """Stride frequency: median over stepping legs of 1 / mean touchdown interval; nan if none."""
    return _measured_stride_frequency_hz(t_s, contacts)


def _measured_stride_frequency_hz(
    t_s: np.ndarray | Sequence[float], contacts: np.ndarray | Sequence
) -> float:
    """Body of stride_frequency_hz, named apart so touchdown_phases' argument can't shadow it."""
    periods = _leg_periods_s(touchdown_times(t_s, contacts))
    stepping = periods[np.isfinite(periods)]
    if stepping.size == 0:
        return math.nan
    return float(1.0 / np.median(stepping))


def touchdown_phases(
    t_s: np.ndarray | Sequence[float],
    contacts: np.ndarray | Sequence,
    stride_frequency_hz: float | None = None,
) -> np.ndarray:
    """(4,) circular-mean touchdown phase of each leg after LF, in cycles in [0, 1).

    For each LF touchdown at t0, each leg's first touchdown in [t0, t0 + T) with T = 1 / f
    gives phase (t - t0) / T; the leg's phase is the circular mean of those over strides.
    LF is 0 by definition. A leg is nan if it never lands in such a window (e.g. never touches
    down), and every leg is nan if LF never touches down or no stride frequency can be found.
    ``stride_frequency_hz`` defaults to the value measured from the same contacts.
    """
    t, c = _validate_times_and_contacts(t_s, contacts)
    if stride_frequency_hz is None:
        freq_hz = _measured_stride_frequency_hz(t, c)
    else:
        freq_hz = _require_positive(stride_frequency_hz, "stride_frequency_hz")
    touchdowns = touchdown_times(t, c)
    phases = np.full(_N_LEGS, np.nan)
    lf_times = touchdowns[0]
    if lf_times.size == 0 or not math.isfinite(freq_hz):
        return phases
    period_s = 1.0 / freq_hz
    phases[0] = 0.0
    for leg in range(1, _N_LEGS):
        times = touchdowns[leg]
        if times.size == 0:
            continue
        # First touchdown of this leg at or after each LF touchdown.
        idx = np.searchsorted(times, lf_times, side="left")
        has_next = idx < times.size
        lag_s = times[idx[has_next]] - lf_times[has_next]
        in_stride = lag_s < period_s
        if not np.any(in_stride):
            continue
        phases[leg] = _circular_mean_cycles(lag_s[in_stride] / period_s)
    return phases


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
    return _wrap_unit(m - g + 0.5) - 0.5


def circular_mean_abs_error(
    measured: Mapping[str, float] | np.ndarray | Sequence[float],
    target: Mapping[str, float] | np.ndarray | Sequence[float],
) -> float:
    """Mean |phase error| in cycles over LH, RH, RF, skipping nan legs; nan if none remain."""
    # LF is the reference (phase 0 by definition), so including it would only dilute the mean.
    errors = np.abs(phase_errors(measured, target))[1:]
    errors = errors[np.isfinite(errors)]
    if errors.size == 0:
        return math.nan
    return float(np.mean(errors))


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

    ``warmup_s`` is measured from the first sample: duty factors, stride frequency and
    phases use only samples with ``t_s >= t_s[0] + warmup_s``, so start-up transients do not
    bias them (they are nan if no samples remain). Distance, speed, energy, cost of transport,
    roll/pitch RMS and drift use the whole episode.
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
    if np.any(steady):
        t_gait, c_gait = t[steady], trace.contacts[steady]
        duty = duty_factors(c_gait)
        freq_hz = stride_frequency_hz(t_gait, c_gait)
        phases = touchdown_phases(t_gait, c_gait)
    else:
        duty = np.full(_N_LEGS, np.nan)
        freq_hz = math.nan
        phases = np.full(_N_LEGS, np.nan)

    metrics: dict[str, float] = {
        "duration_s": duration_s,
        "fell": float(trace.fell),
        "distance_m": distance_m,
        "mean_speed_m_s": mean_speed_m_s,
        "cost_of_transport": cost_of_transport(energy_j, mass, distance_m),
        "energy_j": energy_j,
    }
    metrics.update({f"duty_{leg}": float(d) for leg, d in zip(LEGS, duty, strict=True)})
    metrics["stride_frequency_hz"] = freq_hz
    metrics.update({f"phase_{leg}": float(p) for leg, p in zip(LEGS, phases, strict=True)})
    metrics["phase_error_cycles"] = circular_mean_abs_error(phases, target)
    metrics["roll_rms_rad"] = _rms(trace.roll_rad)
    metrics["pitch_rms_rad"] = _rms(trace.pitch_rad)
    metrics["froude_number"] = (
        froude_number(mean_speed_m_s, leg_length) if math.isfinite(mean_speed_m_s) else math.nan
    )
    metrics["lateral_drift_m"] = float(abs(trace.y_m[-1] - trace.y_m[0]))
    return metrics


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
