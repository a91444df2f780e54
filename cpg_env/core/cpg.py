"""The seed's Central Pattern Generator: one oscillator pair and three phase-shift chains.

Neurons use the seed's numbering, y0..y13::

    y0, y1     oscillator pair, drives LF                  LF = y0
    y2..y5     chain LF -> LH, input y0, lag theta12       LH = y5
    y6..y9     chain LH -> RH, input y5, lag theta23       RH = y9
    y10..y13   chain RH -> RF, input y9, lag theta34       RF = y13

The equations (seed, "The Mathematical Model") are written once, in :func:`rhs`. Everything
else here solves them. Pure numpy/scipy; nothing here knows about MuJoCo.

Exact integration
-----------------
The oscillator is exactly solvable in polar form (dr/dt = g(r0 - r), dtheta/dt = omega), so
split (y0, y1) into its limit-cycle part a = r0 (cos theta, sin theta) and its transient part
b = (r - r0)(cos theta, sin theta): a' = omega J a and b' = (-g + omega J) b are both linear.
The chains are linear and driven by y0 = a0 + b0. The 16-dimensional state (a, b, y2..y13)
is therefore a linear time-invariant system x' = M x, and x(t + h) = expm(M h) x(t) exactly,
for any step h and however stiff the chains are. :class:`CPG` and :func:`simulate` use that.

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

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import scipy.integrate
import scipy.linalg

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


# --- exact discretisation ------------------------------------------------------------------
# Internal 16-state x = (a0, a1, b0, b1, y2..y13); see the module docstring.
_N_LINEAR = N_NEURONS + 2
_J = np.array([[0.0, -1.0], [1.0, 0.0]])


def _to_neurons_matrix() -> np.ndarray:
    """S with y = S x: y0 = a0 + b0, y1 = a1 + b1, chains copied."""
    s = np.zeros((N_NEURONS, _N_LINEAR))
    s[0, 0] = s[0, 2] = 1.0
    s[1, 1] = s[1, 3] = 1.0
    s[2:, 4:] = np.eye(N_NEURONS - 2)
    return s


_S = _to_neurons_matrix()
_LEG_STATE = np.array([0, *(n + 2 for n in LEG_NEURONS[1:])])
"""Where each leg's output lives in x: LF's limit-cycle part a0 (its transient b0 is x[2])."""


def _generator(params: CPGParams) -> np.ndarray:
    """M with x' = M x: the same equations as :func:`rhs`, on the split oscillator state."""
    m = np.zeros((_N_LINEAR, _N_LINEAR))
    m[0:2, 0:2] = params.omega * _J
    m[2:4, 2:4] = params.omega * _J - params.g * np.eye(2)
    for first, source, (tau, k) in zip(CHAIN_FIRST, CHAIN_INPUT, params.chain_constants(), strict=True):
        for n in range(first, first + NEURONS_PER_CHAIN):
            i = source if n == first else n - 1
            row, input_row = n + 2, _S[i]  # neuron n lives at x[n + 2]
            if tau > 0.0:
                m[row] = k / tau * input_row
                m[row, row] -= 1.0 / tau
            else:
                m[row] = input_row @ m + input_row / params.tau_settle
                m[row, row] -= 1.0 / params.tau_settle
    return m


@functools.lru_cache(maxsize=64)
def _output_operators(params: CPGParams, dt: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(Y, Phi^n): Y[j] = S Phi^(j+1) maps x to the 14 neurons j+1 steps of ``dt`` later."""
    phi = scipy.linalg.expm(_generator(params) * dt)
    powers = np.empty((n_steps, _N_LINEAR, _N_LINEAR))
    powers[0] = phi
    for j in range(1, n_steps):
        powers[j] = phi @ powers[j - 1]
    return _S @ powers, powers[-1]


@functools.lru_cache(maxsize=64)
def _step_operator(params: CPGParams, dt: float, n_steps: int) -> np.ndarray:
    """[L; Phi^n], (n_steps * 4 + 16, 16): the first rows give the legs at each step, the last 16
    the state after the n steps, so one matrix-vector product per control step does both (half
    the cost of two; each row is its own dot product either way)."""
    outputs, phi_n = _output_operators(params, dt, n_steps)
    legs = outputs[:, LEG_NEURONS, :].reshape(n_steps * 4, _N_LINEAR)
    return np.ascontiguousarray(np.vstack([legs, phi_n]))


def _split(y: np.ndarray, r0: float) -> np.ndarray:
    """Neuron state (14,) -> linear state (16,): (y0, y1) into limit-cycle and transient parts."""
    r = math.hypot(y[0], y[1])
    if r == 0.0:
        raise ValueError("oscillator state (y0, y1) = (0, 0) is the unstable rest point; kick it")
    x = np.empty(_N_LINEAR)
    x[0:2] = r0 / r * y[0:2]
    x[2:4] = y[0:2] - x[0:2]
    x[4:] = y[2:]
    return x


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


def _simulate_exact(
    params: CPGParams, y0: np.ndarray, t: np.ndarray, dt: float, n_uniform: int
) -> np.ndarray:
    """Exact samples at ``t``: ``n_uniform`` steps of ``dt``, then perhaps one shorter step.

    Blocks of B ~ sqrt(N) steps: each block is one matrix-vector product from the block's start
    state, so the work is ~2 sqrt(N) small products. (Matrix-vector, not one large
    matrix-matrix product: multithreaded BLAS makes the latter slower on a small, busy machine.)
    """
    y = np.empty((len(t), N_NEURONS))
    y[0] = y0
    x = _split(y0, params.r0)
    if n_uniform > 0:
        block = max(1, math.isqrt(n_uniform))
        outputs, phi_block = _output_operators(params, dt, block)
        flat = outputs.reshape(block * N_NEURONS, _N_LINEAR)
        for done in range(0, n_uniform, block):
            n = min(block, n_uniform - done)
            y[done + 1 : done + 1 + n] = (flat @ x).reshape(block, N_NEURONS)[:n]
            x = phi_block @ x
        x = _split(y[n_uniform], params.r0)
    if n_uniform + 1 < len(t):
        outputs, _ = _output_operators(params, float(t[-1] - t[-2]), 1)
        y[-1] = outputs[0] @ x
    return y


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
        legs_and_state = operator @ self._x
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
