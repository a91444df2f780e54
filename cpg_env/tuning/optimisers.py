"""Derivative-free maximisers over the unit cube [0, 1]^d, deterministic given their ``rng``.

Each takes an ``evaluate_batch`` (:data:`BatchEvaluator`) that it calls once per generation, so a
process pool can score a generation in parallel, and returns every (points, scores) it evaluated,
the start point first: a CMA-ES written here (:func:`cma_es`), a Latin-hypercube sweep followed by
CMA-ES (:func:`explore_then_refine`) and SciPy's differential evolution
(:func:`differential_evolution`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

BatchEvaluator = Callable[[np.ndarray], np.ndarray]
"""Scores of a (n, d) batch of unit-cube points, (n,)."""


def _reflect_into_unit(x: np.ndarray) -> np.ndarray:
    """Mirror coordinates into [0, 1] (keeps CMA-ES samples near a bound instead of piling on it)."""
    x = np.mod(x, 2.0)
    return np.where(x > 1.0, 2.0 - x, x)


def cma_popsize(n: int) -> int:
    """CMA-ES population for n dimensions: Hansen's 4 + 3 ln n, at least 8 for a noisy objective."""
    return max(8, 4 + int(3 * math.log(n)))


def cma_es(
    evaluate_batch: BatchEvaluator,
    x0: np.ndarray,
    budget: int,
    rng: np.random.Generator,
    sigma0: float = 0.25,
    popsize: int | None = None,
    score_x0: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Maximise with CMA-ES (Hansen's rank-mu + rank-one update); return all (points, scores)."""
    n = x0.size
    lam = popsize or cma_popsize(n)
    mu = lam // 2
    weights = math.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
    weights /= weights.sum()
    mueff = 1.0 / float(weights @ weights)
    cc = (4 + mueff / n) / (n + 4 + 2 * mueff / n)
    cs = (mueff + 2) / (n + mueff + 5)
    c1 = 2 / ((n + 1.3) ** 2 + mueff)
    cmu = min(1 - c1, 2 * (mueff - 2 + 1 / mueff) / ((n + 2) ** 2 + mueff))
    damps = 1 + 2 * max(0.0, math.sqrt((mueff - 1) / (n + 1)) - 1) + cs
    chi_n = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n**2))

    mean, sigma = np.asarray(x0, dtype=float).copy(), float(sigma0)
    cov, pc, ps = np.eye(n), np.zeros(n), np.zeros(n)
    points: list[np.ndarray] = []
    scores: list[np.ndarray] = []
    spent, generation = 0, 0
    if score_x0:
        # The start point is scored first, so the result is never worse than it on the search seeds.
        points, scores, spent = [mean[None, :]], [evaluate_batch(mean[None, :])], 1
    while spent + lam <= budget:
        eigenvalues, basis = np.linalg.eigh(cov)
        root = basis * np.sqrt(np.maximum(eigenvalues, 1e-20))
        inv_root = basis @ np.diag(1 / np.sqrt(np.maximum(eigenvalues, 1e-20))) @ basis.T
        x = _reflect_into_unit(mean + sigma * rng.standard_normal((lam, n)) @ root.T)
        y = (x - mean) / sigma  # the steps actually taken, after reflection
        f = evaluate_batch(x)
        points.append(x)
        scores.append(f)
        spent += lam
        generation += 1

        best = np.argsort(-f, kind="stable")[:mu]
        step = weights @ y[best]
        mean = mean + sigma * step
        ps = (1 - cs) * ps + math.sqrt(cs * (2 - cs) * mueff) * (inv_root @ step)
        hsig = np.linalg.norm(ps) / math.sqrt(1 - (1 - cs) ** (2 * generation)) / chi_n < 1.4 + 2 / (n + 1)
        pc = (1 - cc) * pc + hsig * math.sqrt(cc * (2 - cc) * mueff) * step
        rank_mu = (y[best].T * weights) @ y[best]
        cov = (
            (1 - c1 - cmu) * cov + c1 * (np.outer(pc, pc) + (1 - hsig) * cc * (2 - cc) * cov) + cmu * rank_mu
        )
        cov = (cov + cov.T) / 2
        # a unit-cube search never needs steps wider than the cube
        sigma = min(sigma * math.exp((cs / damps) * (np.linalg.norm(ps) / chi_n - 1)), 1.0)
    if not points:
        return np.empty((0, n)), np.empty(0)
    return np.concatenate(points), np.concatenate(scores)


def explore_then_refine(
    evaluate_batch: BatchEvaluator,
    x0: np.ndarray,
    budget: int,
    rng: np.random.Generator,
    explore_fraction: float = 0.4,
    sigma0: float = 0.15,
) -> tuple[np.ndarray, np.ndarray]:
    """A Latin-hypercube sweep of the cube (plus ``x0``), then CMA-ES from its best point.

    The gaits' landscapes are multimodal (most of the cube falls, and the fast regions are far
    from GhostDog's mapping), so a local search from ``x0`` alone tends to stay near it.
    """
    from scipy.stats import qmc

    n_explore = max(1, min(budget, round(explore_fraction * budget)))
    # CMA-ES spends whole generations: give the remainder to the sweep so the budget is used up
    lam = cma_popsize(x0.size)
    n_explore = budget - (budget - n_explore) // lam * lam
    sample = qmc.LatinHypercube(d=x0.size, seed=rng).random(n_explore - 1)
    explored = np.vstack([x0[None, :], sample])
    f = evaluate_batch(explored)
    best = explored[int(np.argmax(f))]
    refined, g = cma_es(evaluate_batch, best, budget - n_explore, rng, sigma0=sigma0, score_x0=False)
    return np.vstack([explored, refined]), np.concatenate([f, g])


def differential_evolution(
    evaluate_batch: BatchEvaluator,
    x0: np.ndarray,
    budget: int,
    rng: np.random.Generator,
    popsize: int = 5,
) -> tuple[np.ndarray, np.ndarray]:
    """Maximise with SciPy's differential evolution (deferred updating, no polish); all (points, scores)."""
    from scipy.optimize import differential_evolution as scipy_de

    n = x0.size
    per_generation = popsize * n
    if budget < 2 * per_generation:
        raise ValueError(
            f"budget={budget} is too small for differential evolution: it needs >= {2 * per_generation}"
        )
    points: list[np.ndarray] = []
    scores: list[np.ndarray] = []

    def batch_map(func: Callable, candidates: Any) -> list[float]:
        # SciPy hands the population here; scoring it in one batch lets a pool run it in parallel.
        x = np.array(list(candidates), dtype=float).reshape(-1, n)
        f = evaluate_batch(x)
        points.append(x)
        scores.append(f)
        return list(-f)

    scipy_de(
        _never_called,
        [(0.0, 1.0)] * n,
        x0=x0,
        maxiter=budget // per_generation - 1,
        popsize=popsize,
        seed=int(rng.integers(2**31)),
        workers=batch_map,
        updating="deferred",
        polish=False,
        tol=0.0,
    )
    return np.concatenate(points), np.concatenate(scores)


def _never_called(x: np.ndarray) -> float:
    raise AssertionError("differential_evolution scores through its workers map")


__all__ = ["BatchEvaluator", "cma_es", "cma_popsize", "differential_evolution", "explore_then_refine"]
