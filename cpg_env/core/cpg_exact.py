"""The exact solver of the seed's equations: the network as a linear system stepped by its matrix
exponential.

The oscillator is exactly solvable in polar form (dr/dt = g(r0 - r), dtheta/dt = omega), so
split (y0, y1) into its limit-cycle part a = r0 (cos theta, sin theta) and its transient part
b = (r - r0)(cos theta, sin theta): a' = omega J a and b' = (-g + omega J) b are both linear.
The chains are linear and driven by y0 = a0 + b0. The 16-dimensional state (a, b, y2..y13)
is therefore a linear time-invariant system x' = M x, and x(t + h) = expm(M h) x(t) exactly,
for any step h and however stiff the chains are. :class:`cpg_env.core.cpg.CPG` and
:func:`cpg_env.core.cpg.simulate` use that.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.linalg

from cpg_env.core.cpg_equations import (
    CHAIN_FIRST,
    CHAIN_INPUT,
    LEG_NEURONS,
    N_NEURONS,
    NEURONS_PER_CHAIN,
    CPGParams,
)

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
