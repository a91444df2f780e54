"""The gait-keeping reward: an online footfall score against the CPG's own cycle.

:func:`cpg_env.lab.metrics.footfall_fidelity` judges a whole episode after the fact. A reward has to
be paid at every step from what the env knows then, so :class:`FootfallScore` follows the same
rules online:

* contacts are debounced the same way (a contact or a gap must last longer than the debounce
  window to count), and a touchdown is stamped at the first sample of its contact run, at that
  sample's oscillator phase;
* phases are counted on the unwrapped LF-oscillator cycle, never on a stride estimated from the
  feet.

Each touchdown of leg ``i`` at cycle ``c`` gets a score in [-1, 1]:

* **rhythm**, ``cos(pi * clip(c - c_prev - 1, -1, 1))``: 1 for one touchdown a cycle after the
  leg's previous one, 0 for a double step half a cycle after it, -1 for a step that came at once
  or a cycle late;
* **lag** (not LF), ``cos(2 pi (lag - table lag))`` with ``lag = (c - c_LF) mod 1``, ``c_LF`` LF's
  latest touchdown: 1 at the table's lag, -1 half a cycle off.

* **duty** (only for a gait with a ``min_duty``, the walks: no flight phase),
  ``clip(1 - 2 (min_duty - duty) / DUTY_TOLERANCE, -1, 1)`` over the stride that this touchdown
  ends: 1 at or above the least duty, -1 for a foot ``DUTY_TOLERANCE`` short of it.

LF's score is the mean of its rhythm (and duty); every other leg's the mean of its rhythm, its
lag (and its duty). A leg *holds*
its latest touchdown's score until it lands again, and one that has not landed for
``MISSING_AFTER_CYCLES`` cycles holds -1 (a foot that never lands or never lifts). The per-step
value is the mean held score of the four legs, so a perfectly entrained gait earns 1 per step and
a double-stepping one about 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cpg_env.core.contacts import debounce_samples

MISSING_AFTER_CYCLES = 1.5
"""A leg with no touchdown for this many cycles holds a score of -1."""
DUTY_TOLERANCE = 0.1
"""How far below a walk's ``min_duty`` a stride's duty may fall before its duty score is -1."""
_TWO_PI = 2.0 * math.pi


class FootfallScore:
    """Online footfall score of four feet against a gait table (see the module docstring).

    ``debounce_s`` matches :data:`cpg_env.lab.metrics.DEFAULT_CONTACT_DEBOUNCE_S` by default, so the
    touchdowns scored here are the ones the fidelity metric counts.
    """

    def __init__(self, control_dt_s: float, debounce_s: float) -> None:
        # a run must last longer than the debounce window (footfall_fidelity drops runs of at
        # most that many samples)
        self._confirm = debounce_samples(control_dt_s, debounce_s) + 1
        self.reset((0.0, 0.0, 0.0, 0.0), 0.0, (False,) * 4)

    def reset(
        self, table: Sequence[float], phase_rad: float, contacts: Sequence[bool], min_duty: float = 0.0
    ) -> None:
        """Start an episode on ``table`` (each leg's footfall lag behind LF, LEGS order); ``min_duty``
        > 0 also scores each stride's duty factor (the walks')."""
        self.set_table(table, min_duty)
        self._phase = float(phase_rad)
        self.cycle = 0.0
        """Unwrapped oscillator cycles since reset."""
        # a foot down at reset has not landed: when it did is unknown (as in footfall_fidelity)
        self._down = [bool(c) for c in contacts]
        self._sample = 0
        self._gap = [0] * 4  # samples since the foot's last contact
        self._pending: list[tuple[int, float] | None] = [None] * 4
        """(sample, cycle) where a contact run that may become a touchdown began, gaps of at most
        the debounce window inside it filled, as debounce_contacts fills them."""
        self._last = [-math.inf] * 4
        self._stance = [0.0] * 4  # cycles in (debounced) contact since the leg's last touchdown
        self.held = [0.0, 0.0, 0.0, 0.0]
        """Each leg's latest touchdown score (what it earns per step until it lands again)."""

    def set_table(self, table: Sequence[float], min_duty: float = 0.0) -> None:
        """Score against a new table (and least duty) from now on (a gait switch)."""
        lags = [float(v) for v in table]
        if len(lags) != 4 or not all(math.isfinite(v) for v in lags):
            raise ValueError(f"table must be 4 finite footfall lags in LEGS order, got {list(table)!r}")
        if not (math.isfinite(min_duty) and 0.0 <= min_duty < 1.0):
            raise ValueError(f"min_duty must be in [0, 1), got {min_duty!r}")
        self._target = [v - lags[0] for v in lags]  # lags behind LF, as the fidelity metric takes them
        self._min_duty = float(min_duty)

    def update(self, contacts: Sequence[bool], phase_rad: float) -> float:
        """Take one control step's foot contacts and oscillator phase; return the step's score."""
        step = (phase_rad - self._phase + math.pi) % _TWO_PI - math.pi
        self._phase = phase_rad
        advance = step / _TWO_PI
        self.cycle += advance
        cycle = self.cycle
        self._sample += 1
        n, confirm = self._sample, self._confirm
        for leg in range(4):
            if self._down[leg]:
                self._stance[leg] += advance
            if contacts[leg]:
                self._gap[leg] = 0
                if not self._down[leg]:
                    if self._pending[leg] is None:
                        self._pending[leg] = (n, cycle)
                    start, at = self._pending[leg]
                    if n - start + 1 >= confirm:  # longer than the debounce window: a touchdown
                        self._down[leg], self._pending[leg] = True, None
                        self._touchdown(leg, at)
            else:
                self._gap[leg] += 1
                if self._gap[leg] >= confirm:  # a real gap: lifted off, or a brief touch dropped
                    self._down[leg], self._pending[leg] = False, None
            # (counted from the reset for a leg that has not landed since)
            if cycle - max(self._last[leg], 0.0) > MISSING_AFTER_CYCLES:
                self.held[leg] = -1.0
        held = self.held
        return 0.25 * (held[0] + held[1] + held[2] + held[3])

    def _touchdown(self, leg: int, at: float) -> None:
        previous = self._last[leg]
        known = previous > -math.inf
        parts = [math.cos(math.pi * min(1.0, max(-1.0, at - previous - 1.0))) if known else 0.0]
        if leg != 0:
            lf = self._last[0]
            parts.append(math.cos(_TWO_PI * (at - lf - self._target[leg])) if lf > -math.inf else 0.0)
        if self._min_duty > 0.0:
            interval = at - previous if known else 0.0
            if interval > 0.0:
                short = max(0.0, self._min_duty - self._stance[leg] / interval)
                parts.append(max(-1.0, 1.0 - 2.0 * short / DUTY_TOLERANCE))
            else:
                parts.append(0.0)  # the first stride's duty is unknown
        self._last[leg] = at
        self._stance[leg] = 0.0
        self.held[leg] = sum(parts) / len(parts)


def footfall_score_trace(
    contacts: np.ndarray,
    oscillator_phase_rad: np.ndarray,
    table: Sequence[float],
    control_dt_s: float,
    debounce_s: float,
    min_duty: float = 0.0,
) -> np.ndarray:
    """The per-step scores :class:`FootfallScore` pays over a recorded (N, 4) contact sequence."""
    c = np.asarray(contacts, dtype=bool)
    phase = np.asarray(oscillator_phase_rad, dtype=float)
    if c.ndim != 2 or c.shape[1] != 4 or phase.shape != (c.shape[0],):
        raise ValueError(f"contacts must be (N, 4) and phases (N,), got {c.shape} and {phase.shape}")
    score = FootfallScore(control_dt_s, debounce_s)
    score.reset(table, float(phase[0]), c[0], min_duty)
    return np.array([score.update(c[k], float(phase[k])) for k in range(1, c.shape[0])])
