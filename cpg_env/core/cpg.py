"""The seed's Central Pattern Generator: one oscillator pair and three phase-shift chains.

Neurons use the seed's numbering, y0..y13::

    y0, y1     oscillator pair, drives LF                  LF = y0
    y2..y5     chain LF -> LH, input y0, lag theta12       LH = y5
    y6..y9     chain LH -> RH, input y5, lag theta23       RH = y9
    y10..y13   chain RH -> RF, input y9, lag theta34       RF = y13

The equations (seed, "The Mathematical Model") are written once, in
:func:`cpg_env.core.cpg_equations.rhs`, beside the network's parameters and start states (and
how a zero lag is kept continuous); :mod:`cpg_env.core.cpg_exact` solves them exactly, as a
linear system. This module runs them: :class:`CPG`, the stepping object for a control loop,
:func:`simulate` for whole runs (exact, or the seed's RK45, or Radau as a reference), and the
measurements of a run's frequency, lags and settling. Every name of those two modules is
importable from here too. Pure numpy/scipy; nothing here knows about MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Literal

import numpy as np
import scipy.integrate

from cpg_env.core.checks import is_real_number, real_array, real_number
from cpg_env.core.cpg_equations import (
    CHAIN_FIRST,
    CHAIN_INPUT,
    COLD_START_KICK,
    LEG_NEURONS,
    MAX_FREQUENCY_HZ,
    MAX_G_PER_S,
    MAX_STEP_CYCLES,
    METHODS,
    N_NEURONS,
    NEURONS_PER_CHAIN,
    SEED_ZERO_LAG_CYCLES,
    SINE_ALIGNED_PHASE_RAD,
    START_NAMES,
    ZERO_LAG_MODES,
    ZERO_LAG_SETTLE_CYCLES,
    CPGParams,
    Method,
    Start,
    ZeroLagMode,
    _check_step_cycles,
    check_frequency,
    check_g,
    check_positive_finite,
    cold_state,
    rhs,
    settled_state,
    start_state,
)
from cpg_env.core.cpg_exact import _LEG_STATE, _S, _output_operators, _simulate_exact, _split, _step_operator
from cpg_env.core.gaits import Gait, GaitSpec, resolve_gait

__all__ = [
    "CHAIN_FIRST",
    "CHAIN_INPUT",
    "COLD_START_KICK",
    "CPG",
    "LEG_NEURONS",
    "MAX_FREQUENCY_HZ",
    "MAX_G_PER_S",
    "MAX_STEP_CYCLES",
    "METHODS",
    "NEURONS_PER_CHAIN",
    "N_NEURONS",
    "SEED_ZERO_LAG_CYCLES",
    "SINE_ALIGNED_PHASE_RAD",
    "START_NAMES",
    "ZERO_LAG_MODES",
    "ZERO_LAG_SETTLE_CYCLES",
    "CPGParams",
    "Method",
    "Start",
    "ZeroLagMode",
    "check_frequency",
    "check_g",
    "check_positive_finite",
    "cold_state",
    "estimate_frequency_hz",
    "measure_lags",
    "rhs",
    "settled_state",
    "simulate",
    "start_state",
    "switch_settling_cycles",
]
"""This module's own names, and the equations' names it has always offered."""


# --- bulk simulation -----------------------------------------------------------------------


def simulate(
    gait: GaitSpec | Gait,
    duration: float,
    dt: float,
    *,
    frequency_hz: float = 1.0,
    g: float = 5.0,
    r0: float = 1.0,
    start: Start = "cold",
    zero_lag: ZeroLagMode = "exact",
    method: Method = "exact",
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> tuple[np.ndarray, np.ndarray]:
    """Run the network for ``duration`` seconds, sampled every ``dt``.

    Returns ``(t, y)``: ``t`` (N,) runs from 0 to ``duration`` inclusive (the last interval is
    shorter when ``dt`` does not divide ``duration``); ``y`` (N, 14) in the seed's numbering.
    ``method="exact"`` is the exact discretisation; ``"rk45"`` is the seed's adaptive
    Runge-Kutta-Fehlberg (scipy RK45 at ``rtol``/``atol``); ``"radau"`` an implicit reference.
    """
    params = CPGParams.for_gait(gait, frequency_hz=frequency_hz, g=g, r0=r0, zero_lag=zero_lag)
    duration = check_positive_finite("duration", duration)
    dt = check_positive_finite("dt", dt)
    _check_step_cycles("dt", dt, params.frequency_hz)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    rtol, atol = _tolerances(rtol, atol)
    y0 = start_state(params, start)
    n_full = math.floor(duration / dt + 1e-9)
    t = dt * np.arange(n_full + 1)
    if duration - t[-1] > 1e-9 * duration:
        t = np.append(t, duration)
    t[-1] = duration
    if method == "exact":
        return t, _simulate_exact(params, y0, t, dt, n_full)
    if method in ("rk45", "radau"):
        solution = scipy.integrate.solve_ivp(
            rhs, (0.0, duration), y0, method="RK45" if method == "rk45" else "Radau",
            t_eval=t, args=(params,), rtol=rtol, atol=atol,
        )  # fmt: skip
        if not solution.success:
            raise RuntimeError(f"{method} failed: {solution.message}")
        return t, solution.y.T
    raise AssertionError(method)  # checked above


def _tolerances(rtol: object, atol: object) -> tuple[float, float]:
    """The adaptive solvers' tolerances, checked: a NaN one made scipy's RK45 step forever."""
    return check_positive_finite("rtol", rtol), check_positive_finite("atol", atol)


# --- stepping object for the env -----------------------------------------------------------


class CPG:
    """The network as a stepping object, for a control loop.

    ``advance(duration, n_substeps)`` moves the network on by one control step of ``duration``
    seconds and returns the four leg outputs (LF, LH, RH, RF) at the end of each of its
    ``n_substeps`` equal substeps, shape ``(n_substeps, 4)``, in one call (``advance_states``
    returns all 14 neurons instead). Gait and parameters may change between calls: the state
    carries over, so every output stays continuous and the network moves to its new lags on its
    own dynamics.

    The exact method keeps the 16-dimensional linear state (module docstring) between calls, so
    a control step costs two small matrix products.
    """

    def __init__(
        self,
        gait: GaitSpec | Gait = "trot",
        *,
        frequency_hz: float = 1.0,
        g: float = 5.0,
        r0: float = 1.0,
        zero_lag: ZeroLagMode = "exact",
        method: Literal["exact", "rk45"] = "exact",
        rtol: float = 1e-8,
        atol: float = 1e-10,
    ) -> None:
        if method not in ("exact", "rk45"):
            raise ValueError(f"method must be one of ('exact', 'rk45'), got {method!r}")
        self.gait = resolve_gait(gait)
        self.params = CPGParams(self.gait.chain_lags, frequency_hz, g, r0, zero_lag)
        self.method = method
        self.rtol, self.atol = _tolerances(rtol, atol)
        self.reset()

    def reset(self, start: Start = "settled", *, phase_rad: float = SINE_ALIGNED_PHASE_RAD) -> np.ndarray:
        """Put the network in a start state at t = 0 and return a copy of it (14,)."""
        self.t = 0.0
        self._x = _split(start_state(self.params, start, phase_rad), self.params.r0)
        return self.state

    @property
    def state(self) -> np.ndarray:
        """The 14 neurons now, y0..y13 (a copy)."""
        return _S @ self._x

    def set_gait(self, gait: GaitSpec | Gait) -> None:
        """Switch to a new gait's chain lags; the neurons carry on from where they are."""
        self.gait = resolve_gait(gait)
        self.params = replace(self.params, chain_lags=self.gait.chain_lags)

    def set_params(self, **changes: float | str) -> None:
        """Change ``frequency_hz``, ``g``, ``r0`` or ``zero_lag`` between steps."""
        valid = ("frequency_hz", "g", "r0", "zero_lag")
        unknown = sorted(set(changes) - set(valid))
        if unknown:
            raise ValueError(f"unknown CPG parameters {unknown}; valid are {list(valid)}")
        y = self.state
        self.params = replace(self.params, **changes)  # type: ignore[arg-type]
        self._x = _split(y, self.params.r0)  # the limit-cycle part has radius r0

    _step_operators: tuple | None = None
    """(params, duration, n_substeps, [L; Phi^n]) of the last exact step: a control loop asks for
    the same step every time, and an identity check is cheaper than checking the arguments and
    hashing the params for the operator cache."""

    def advance(self, duration: float, n_substeps: int = 1) -> np.ndarray:
        """Advance by ``duration`` s; return the (n_substeps, 4) leg outputs at each substep's end."""
        last = self._step_operators
        if (
            last is not None and last[0] is self.params and last[1] is duration
            and last[2] is n_substeps and self.method == "exact"
        ):  # fmt: skip
            operator = last[3]  # the very same (immutable) arguments passed the checks
        else:
            dt = self._check_step(duration, n_substeps)
            if self.method == "rk45":
                return self.legs(self._advance_rk45(dt, n_substeps))
            operator = _step_operator(self.params, dt, n_substeps)
            self._step_operators = (self.params, duration, n_substeps, operator)
        # ndarray.dot: the BLAS call of ``@`` (the same dgemv, the same bits) at half the dispatch cost
        legs_and_state = operator.dot(self._x)
        n_legs = 4 * n_substeps
        self._x = legs_and_state[n_legs:]
        self.t += duration
        return legs_and_state[:n_legs].reshape(n_substeps, 4)

    def step_operator(self, duration: float, n_substeps: int = 1) -> np.ndarray:
        """[L; Phi^n] of one exact step: ``operator @ linear_state`` is the (n_substeps * 4) legs,
        then the state after the step, as :meth:`advance` computes them (for batched stepping)."""
        return _step_operator(self.params, self._check_step(duration, n_substeps), n_substeps)

    @property
    def linear_state(self) -> np.ndarray:
        """The exact solver's 16-state x = (a0, a1, b0, b1, y2..y13) now (a copy; module docstring)."""
        return self._x.copy()

    def advance_states(self, duration: float, n_substeps: int = 1) -> np.ndarray:
        """Like :meth:`advance`, but return all 14 neurons at each substep, (n_substeps, 14)."""
        dt = self._check_step(duration, n_substeps)
        if self.method == "rk45":
            return self._advance_rk45(dt, n_substeps)
        outputs, phi_n = _output_operators(self.params, dt, n_substeps)
        states = outputs @ self._x
        self._x = phi_n @ self._x
        self.t += duration
        return states

    def _advance_rk45(self, dt: float, n_substeps: int) -> np.ndarray:
        t_eval = self.t + dt * np.arange(1, n_substeps + 1)
        solution = scipy.integrate.solve_ivp(
            rhs, (self.t, t_eval[-1]), self.state, method="RK45", t_eval=t_eval,
            args=(self.params,), rtol=self.rtol, atol=self.atol,
        )  # fmt: skip
        states = solution.y.T
        self._x = _split(states[-1], self.params.r0)
        self.t = float(t_eval[-1])
        return states

    def _check_step(self, duration: float, n_substeps: int) -> float:
        if not (is_real_number(duration) and duration > 0.0 and math.isfinite(duration)):
            raise ValueError(f"duration must be a positive finite number of seconds, got {duration!r}")
        if not (
            isinstance(n_substeps, int | np.integer) and not isinstance(n_substeps, bool) and n_substeps >= 1
        ):
            raise ValueError(f"n_substeps must be a positive integer, got {n_substeps!r}")
        dt = float(duration) / int(n_substeps)
        _check_step_cycles("duration / n_substeps", dt, self.params.frequency_hz)
        return dt

    @staticmethod
    def legs(states: np.ndarray) -> np.ndarray:
        """Leg outputs (LF, LH, RH, RF) of one state (14,) or many (..., 14)."""
        return states[..., LEG_NEURONS]

    @property
    def leg_outputs(self) -> np.ndarray:
        """The four leg outputs now (LF, LH, RH, RF)."""
        # legs(state) without the whole S @ x: LF = y0 = a0 + b0, the other legs are chain
        # neurons, copied (each row of S is one or two ones, so this is its product exactly)
        legs = self._x[_LEG_STATE]
        legs[0] += self._x[2]
        return legs

    @property
    def oscillator_phase(self) -> float:
        """Angle of (y0, y1) in radians, in (-pi, pi]."""
        return math.atan2(self._x[1], self._x[0])

    def shift_phase(self, delta_rad: float) -> None:
        """Move the whole network ``delta_rad`` along its limit cycle (a phase reset).

        The state is split into its settled part at the oscillator's phase (every neuron on its
        steady state, :func:`settled_state`) and the deviation from it; the settled part moves to
        the shifted phase and the deviation is kept, so every leg keeps its lag behind LF.
        """
        delta = real_number("delta_rad", delta_rad, "a finite angle in rad")
        if not math.isfinite(delta):
            raise ValueError(f"delta_rad must be a finite angle in rad, got {delta_rad!r}")
        if self.method != "exact":
            raise ValueError("shift_phase needs method='exact' (the RK45 path keeps no split state)")
        phase = self.oscillator_phase
        here = _split(settled_state(self.params, phase), self.params.r0)
        there = _split(settled_state(self.params, phase + delta), self.params.r0)
        self._x = there + (self._x - here)

    def carry_to_gait(self, gait: GaitSpec | Gait) -> None:
        """Switch to ``gait``'s chain lags, moving the network onto their limit cycle at the phase it is at.

        As :meth:`shift_phase` moves the network along its limit cycle, this moves it across the
        family of limit cycles: the settled part of the state goes from the old lags' to the new
        lags' at the oscillator's phase, and the deviation from it is kept. :meth:`set_gait` leaves
        the neurons where they are for the chains to settle on their own, which near a full-cycle
        lag (gain 1 / cos(phi / 4) per neuron, 10.6 at pace's 0.94-cycle RF chain) takes far longer
        than a gait lasts; a small step of the lags carried this way leaves every leg on its cycle.
        """
        if self.method != "exact":
            raise ValueError("carry_to_gait needs method='exact' (the RK45 path keeps no split state)")
        phase = self.oscillator_phase
        here = _split(settled_state(self.params, phase), self.params.r0)
        self.set_gait(gait)
        there = _split(settled_state(self.params, phase), self.params.r0)
        self._x = there + (self._x - here)


# --- measurement ---------------------------------------------------------------------------


def estimate_frequency_hz(t: np.ndarray, signal: np.ndarray) -> float:
    """Mean frequency from the upward zero crossings of a (roughly) zero-mean signal."""
    s = np.asarray(signal, dtype=float) - np.mean(signal)
    up = np.flatnonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))
    if len(up) < 2:
        raise ValueError("need at least two upward zero crossings to estimate a frequency")
    crossings = t[up] - s[up] * (t[up + 1] - t[up]) / (s[up + 1] - s[up])
    return (len(crossings) - 1) / (crossings[-1] - crossings[0])


def measure_lags(
    t: np.ndarray, legs: np.ndarray, frequency_hz: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Each leg's lag behind LF (cycles, [0, 1)) and amplitude, from leg outputs (N, 4).

    Fits y_i = c_i + A_i cos(2 pi f t + psi_i) by least squares, which is exact for sinusoids
    on any window; pass a settled stretch. ``frequency_hz`` defaults to LF's zero crossings.
    """
    t, legs = real_array("t", t), real_array("legs", legs)
    if t.ndim != 1 or t.shape[0] < 3:
        raise ValueError(
            f"t must be one row of at least 3 sample times (the fit has 3 unknowns), got shape {t.shape}"
        )
    if legs.ndim != 2 or legs.shape[0] != t.shape[0]:
        raise ValueError(f"legs must be (N, n_legs) with N = len(t) = {t.shape[0]}, got {legs.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(legs))):
        raise ValueError("t and legs must be finite (a NaN or inf sample would make every lag NaN)")
    if not np.all(np.diff(t) > 0.0):
        raise ValueError("t must be strictly increasing (backwards time would flip the sign of every lag)")
    f = (
        estimate_frequency_hz(t, legs[:, 0])
        if frequency_hz is None
        else check_positive_finite("frequency_hz", frequency_hz)
    )
    wt = 2.0 * math.pi * f * t
    basis = np.column_stack([np.ones_like(t), np.cos(wt), np.sin(wt)])
    (_, cos_coef, sin_coef), *_ = np.linalg.lstsq(basis, legs, rcond=None)
    # A cos(wt + psi) = A cos psi cos wt - A sin psi sin wt
    amplitude = np.hypot(cos_coef, sin_coef)
    psi = np.arctan2(-sin_coef, cos_coef)
    lags = ((psi[0] - psi) / (2.0 * math.pi)) % 1.0
    lags[np.isclose(lags, 1.0, rtol=0.0, atol=1e-12)] = 0.0
    return lags, amplitude


def switch_settling_cycles(
    first: GaitSpec | Gait,
    second: GaitSpec | Gait,
    *,
    frequency_hz: float = 1.0,
    tolerance: float = 1e-3,
    horizon_cycles: float = 40.0,
    substeps_per_cycle: int = 200,
    switch_phases: int = 8,
) -> float:
    """Cycles after a mid-run switch from ``first`` to ``second`` until every leg output stays
    within ``tolerance * r0`` of the new gait's settled output, worst over ``switch_phases``
    oscillator phases at the switch. (A gait switch leaves the oscillator alone, so "settled" is
    r0 cos(theta(t) - lag_i) on its own phase theta.)"""
    worst = 0.0
    n = round(horizon_cycles * substeps_per_cycle)
    for phase in np.linspace(-math.pi, math.pi, switch_phases, endpoint=False):
        net = CPG(first, frequency_hz=frequency_hz)
        net.reset("settled", phase_rad=float(phase))
        net.set_gait(second)
        states = net.advance_states(horizon_cycles / frequency_hz, n)
        theta = np.arctan2(states[:, 1], states[:, 0])
        lags = 2.0 * math.pi * np.asarray(net.gait.phases)
        ideal = net.params.r0 * np.cos(theta[:, None] - lags[None, :])
        error = np.abs(states[:, list(LEG_NEURONS)] - ideal).max(axis=1)
        outside = np.flatnonzero(error > tolerance * net.params.r0)
        if len(outside) and outside[-1] == n - 1:
            return math.inf
        if len(outside):
            worst = max(worst, (outside[-1] + 1) / substeps_per_cycle)
    return worst
