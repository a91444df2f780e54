"""What one episode recorded at each control step (:class:`EpisodeTrace`), and the checks of the
time, contact and phase arrays that every gait metric takes."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cpg_env.core.contacts import validate_contacts as _validate_contacts
from cpg_env.core.gaits import LEGS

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
    oscillator_phase_rad: np.ndarray
    """(N,) the rhythm generator's LF oscillator phase (wrapped or not): the cycle footfalls are
    counted on."""
    fell: bool
    """Whether the episode ended because the robot fell."""
    yaw_rad: np.ndarray | None = None
    """(N,) torso heading (yaw away from +x, wrapped or not), if it was recorded: a gait that
    turns in circles covers ground but not distance along x."""

    def __post_init__(self) -> None:
        """Check shapes and coerce fields to numpy arrays."""
        t_s = _validate_times(self.t_s)
        n = t_s.shape[0]
        # The dataclass is frozen so callers cannot mutate a trace after it has been checked;
        # object.__setattr__ is the sanctioned way to store the coerced arrays.
        object.__setattr__(self, "t_s", t_s)
        series = ("x_m", "y_m", "power_w", "roll_rad", "pitch_rad", "oscillator_phase_rad")
        for name in series + (() if self.yaw_rad is None else ("yaw_rad",)):  # yaw is optional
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
