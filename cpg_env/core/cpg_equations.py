"""The seed's CPG network in one place: its neuron numbering, parameters, equations and start states.

Neurons use the seed's numbering, y0..y13::

    y0, y1     oscillator pair, drives LF                  LF = y0
    y2..y5     chain LF -> LH, input y0, lag theta12       LH = y5
    y6..y9     chain LH -> RH, input y5, lag theta23       RH = y9
    y10..y13   chain RH -> RF, input y9, lag theta34       RF = y13

The equations (seed, "The Mathematical Model") are written once, in :func:`rhs`; everything else
solves them (:mod:`cpg_env.core.cpg_exact`, :mod:`cpg_env.core.cpg`). Pure numpy; nothing here
knows about MuJoCo.

Zero lag
--------
A chain lag of exactly 0 makes tau = tan(0)/omega = 0: the neuron's limit is a pass-through,
y_n = I (k -> 1). Written as an ODE that keeps every output continuous when a gait switches to
a zero lag mid-run, a pass-through neuron follows its input's derivative and closes any gap
exponentially: dy_n/dt = dI/dt + (I - y_n)/tau_settle, with tau_settle = 0.25 cycle. Once the
gap is closed (or when it starts closed, as every start state here does) y_n = I exactly.
``zero_lag="seed"`` instead reproduces the seed, which replaces a lag of 0 by 0.001 cycle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from cpg_env.core.checks import is_real_number, real_array, real_number
from cpg_env.core.gaits import Gait, GaitSpec, resolve_gait

N_NEURONS = 14
LEG_NEURONS: tuple[int, int, int, int] = (0, 5, 9, 13)
"""Neuron index of each leg's output, in LEGS order (LF, LH, RH, RF)."""
CHAIN_FIRST: tuple[int, int, int] = (2, 6, 10)
"""First neuron of each chain (LF->LH, LH->RH, RH->RF)."""
CHAIN_INPUT: tuple[int, int, int] = (0, 5, 9)
"""The neuron that feeds each chain."""
NEURONS_PER_CHAIN = 4

SEED_ZERO_LAG_CYCLES = 0.001
"""The seed's stand-in for a zero lag ("instead of 0.0, use 0.001"), read as cycles."""
ZERO_LAG_SETTLE_CYCLES = 0.25
"""Time constant, in cycles, with which a pass-through neuron closes a gap to its input.

A quarter cycle keeps a leg's change over a 20 ms control step at a switch to a zero lag about
as large as the gait's own swing (0.1 cycle doubled it), and still closes the gap to 1e-3 in
under two cycles."""
COLD_START_KICK = 0.1
"""The seed's cold start: every neuron at 0 except y0."""
SINE_ALIGNED_PHASE_RAD = -math.pi / 2
"""Oscillator phase at t = 0 that makes LF = r0 sin(2 pi f t), like the procedural sine gait."""

ZeroLagMode = Literal["exact", "seed"]
Method = Literal["exact", "rk45", "radau"]
Start = Literal["cold", "settled"] | Sequence[float] | np.ndarray
ZERO_LAG_MODES: tuple[str, ...] = ("exact", "seed")
METHODS: tuple[str, ...] = ("exact", "rk45", "radau")
START_NAMES: tuple[str, ...] = ("cold", "settled")


MAX_FREQUENCY_HZ = 10.0
"""The highest stride frequency the CPG (and so the env) takes. The env advances the CPG at its
2 ms physics step, so far above this its oscillator is under-sampled (at 1e21-1e40 Hz it stuck at
its rest point, at 1e50 Hz it gave NaN observations, and ``simulate`` at 1e300 Hz returned NaN);
the hips' servos cannot follow a tenth of it anyway."""
MAX_G_PER_S = 1e6
"""The highest convergence rate g (1/s) the CPG takes. At 1e6 a transient is gone in microseconds,
thousands of times within the env's 2 ms physics step, so a larger g changes nothing a step can
see; past about 1e41 the exact solver's matrix exponential overflowed and gave NaN."""
MAX_STEP_CYCLES = 1e6
"""The most oscillator cycles one step (``dt``, or an ``advance``) may span. The exact solver's
rounding error grows with the angle a step turns through: 3e-10 at a million cycles, 2e-6 at
1e10, and at 1e20 cycles the state came out at the rest point."""


def check_positive_finite(name: str, value: object) -> float:
    """``value`` as a float, or a ValueError naming ``name`` unless it is a positive, finite real
    number (not a bool or a string: :func:`cpg_env.core.checks.real_number`)."""
    number = real_number(name, value, "a positive finite number")
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number


def check_frequency(value: object, name: str = "frequency_hz") -> float:
    """A stride frequency in (0, MAX_FREQUENCY_HZ] Hz, or a ValueError naming the bad value."""
    try:
        frequency = check_positive_finite(name, value)
    except ValueError as error:
        raise ValueError(f"{error}; valid frequencies are (0, {MAX_FREQUENCY_HZ:g}] Hz") from None
    if frequency > MAX_FREQUENCY_HZ:
        raise ValueError(f"{name} must be at most {MAX_FREQUENCY_HZ:g} Hz, got {value!r}")
    return frequency


def check_g(value: object) -> float:
    """A convergence rate g in (0, MAX_G_PER_S] 1/s, or a ValueError naming the bad value."""
    g = check_positive_finite("g", value)
    if g > MAX_G_PER_S:
        raise ValueError(f"g must be at most {MAX_G_PER_S:g} 1/s, got {value!r}")
    return g


def _check_step_cycles(name: str, seconds: float, frequency_hz: float) -> None:
    if seconds * frequency_hz > MAX_STEP_CYCLES:
        raise ValueError(
            f"{name}={seconds!r} s spans {seconds * frequency_hz:.3g} cycles at {frequency_hz:g} Hz; a "
            f"step may span at most MAX_STEP_CYCLES = {MAX_STEP_CYCLES:g} (rounding loses the phase past it)"
        )


@dataclass(frozen=True)
class CPGParams:
    """Everything the network's equations depend on. Frozen, so it can key caches."""

    chain_lags: tuple[float, float, float]
    """theta12, theta23, theta34 in cycles, each in [0, 1)."""
    frequency_hz: float = 1.0
    """In (0, MAX_FREQUENCY_HZ]."""
    g: float = 5.0
    """Rate at which the oscillator approaches its limit cycle (1/s), at most MAX_G_PER_S."""
    r0: float = 1.0
    """Radius of the limit cycle: every leg output's steady amplitude."""
    zero_lag: ZeroLagMode = "exact"

    def __post_init__(self) -> None:
        object.__setattr__(self, "frequency_hz", check_frequency(self.frequency_hz))
        object.__setattr__(self, "g", check_g(self.g))
        object.__setattr__(self, "r0", check_positive_finite("r0", self.r0))
        if self.zero_lag not in ZERO_LAG_MODES:
            raise ValueError(f"zero_lag must be one of {ZERO_LAG_MODES}, got {self.zero_lag!r}")
        lags = tuple(self.chain_lags) if isinstance(self.chain_lags, tuple | list | np.ndarray) else ()
        if len(lags) != 3 or not all(is_real_number(lag) and 0.0 <= lag < 1.0 for lag in lags):
            raise ValueError(f"chain_lags must be three lags in [0, 1) cycles, got {self.chain_lags!r}")
        object.__setattr__(self, "chain_lags", tuple(float(lag) for lag in lags))

    @classmethod
    def for_gait(cls, gait: GaitSpec | Gait, **kwargs: float | str) -> CPGParams:
        """Parameters whose chain lags realise ``gait`` (a name or a leg -> phase table)."""
        return cls(chain_lags=resolve_gait(gait).chain_lags, **kwargs)  # type: ignore[arg-type]

    @property
    def omega(self) -> float:
        """Oscillator frequency in rad/s (omega = 2 pi f)."""
        return 2.0 * math.pi * self.frequency_hz

    def effective_lags(self) -> tuple[float, float, float]:
        """Chain lags after the seed's 0.001-cycle substitution, when ``zero_lag="seed"``."""
        if self.zero_lag == "seed":
            return tuple(lag if lag > 0.0 else SEED_ZERO_LAG_CYCLES for lag in self.chain_lags)  # type: ignore[return-value]
        return self.chain_lags

    def chain_constants(self) -> tuple[tuple[float, float], ...]:
        """(tau, k) of each chain's neurons; tau = 0 marks the zero-lag pass-through."""
        constants = []
        for lag in self.effective_lags():
            phase = 2.0 * math.pi * lag
            tau = math.tan(phase / NEURONS_PER_CHAIN) / self.omega
            k = math.sqrt(1.0 + tau * tau * self.omega * self.omega)
            constants.append((tau, k))
        return tuple(constants)

    @property
    def tau_settle(self) -> float:
        """Gap-closing time constant of a pass-through neuron (s)."""
        return ZERO_LAG_SETTLE_CYCLES / self.frequency_hz


def rhs(t: float, y: np.ndarray, params: CPGParams) -> np.ndarray:
    """dy/dt of the 14 neurons: the seed's equations, in the seed's numbering."""
    del t  # autonomous
    omega, g, r0 = params.omega, params.g, params.r0
    dydt = np.empty(N_NEURONS)
    # Oscillator pair: dy0/dt = g(r0/r - 1) y0 - omega y1,  dy1/dt = omega y0 + g(r0/r - 1) y1.
    r = math.hypot(y[0], y[1])
    dydt[0] = g * (r0 / r - 1.0) * y[0] - omega * y[1]
    dydt[1] = omega * y[0] + g * (r0 / r - 1.0) * y[1]
    # Phase-shift chains: dy_n/dt = (-y_n + k I)/tau, tau = tan(phi/4)/omega, k = sqrt(1 + tau^2 omega^2).
    for first, source, (tau, k) in zip(CHAIN_FIRST, CHAIN_INPUT, params.chain_constants(), strict=True):
        for n in range(first, first + NEURONS_PER_CHAIN):
            i = source if n == first else n - 1
            if tau > 0.0:
                dydt[n] = (-y[n] + k * y[i]) / tau
            else:  # zero lag: the tau -> 0 limit, y_n = I, kept continuous (module docstring)
                dydt[n] = dydt[i] + (y[i] - y[n]) / params.tau_settle
    return dydt


# --- start states --------------------------------------------------------------------------


def settled_state(params: CPGParams, phase_rad: float = SINE_ALIGNED_PHASE_RAD) -> np.ndarray:
    """Every neuron on its steady state when the oscillator is at ``phase_rad``.

    Neuron j of a chain with lag phi lags its input by phi/4 at unit gain (k/sqrt(1 + tau^2
    omega^2) = 1), so on the limit cycle y_n = r0 cos(phase - accumulated lag).
    """
    y = np.empty(N_NEURONS)
    y[0] = params.r0 * math.cos(phase_rad)
    y[1] = params.r0 * math.sin(phase_rad)
    lag_rad = 0.0
    for first, lag in zip(CHAIN_FIRST, params.effective_lags(), strict=True):
        for n in range(first, first + NEURONS_PER_CHAIN):
            lag_rad += 2.0 * math.pi * lag / NEURONS_PER_CHAIN
            y[n] = params.r0 * math.cos(phase_rad - lag_rad)
    return y


def cold_state(params: CPGParams) -> np.ndarray:
    """The seed's start: every neuron at rest, the oscillator kicked (y0 = 0.1).

    Pass-through (zero-lag) neurons are their input, the tau -> 0 limit, from the start.
    """
    y = np.zeros(N_NEURONS)
    y[0] = COLD_START_KICK
    for first, source, (tau, _) in zip(CHAIN_FIRST, CHAIN_INPUT, params.chain_constants(), strict=True):
        if tau == 0.0:
            y[first : first + NEURONS_PER_CHAIN] = y[source]
    return y


def start_state(params: CPGParams, start: Start, phase_rad: float = SINE_ALIGNED_PHASE_RAD) -> np.ndarray:
    """Resolve ``start`` ("cold", "settled" or 14 values) to a neuron state."""
    if isinstance(start, str):
        if start == "cold":
            return cold_state(params)
        if start == "settled":
            phase = real_number("phase_rad", phase_rad, "a finite angle in rad")
            if not math.isfinite(phase):
                raise ValueError(f"phase_rad must be a finite angle in rad, got {phase_rad!r}")
            return settled_state(params, phase)
        raise ValueError(
            f"start must be one of {START_NAMES} or an array of {N_NEURONS} values, got {start!r}"
        )
    y = real_array("an explicit start", start)
    if y.shape != (N_NEURONS,) or not np.all(np.isfinite(y)):
        raise ValueError(
            f"an explicit start must be {N_NEURONS} finite values (y0..y13), got shape {y.shape}: {start!r}"
        )
    return y
