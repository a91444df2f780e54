"""Tune the seed's "scaling/H, offset/H", the hind legs' footfall delay and optionally the
frequency, per gait or once for all.

The objective rolls out the open-loop CPG gait (zero residual) on a few fixed seeds through the
benchmark's own rollout and scoring (:func:`cpg_env.evaluation.rollout`,
:func:`cpg_env.evaluation.score_episode`). Footfall fidelity is a constraint, not a weight: an
episode is *feasible* when it does not fall, is entrained (:func:`cpg_env.metrics.footfall_fidelity`:
one clean, phase-locked touchdown per leg per CPG cycle at the table's lag) and, in a gait with a
``min_duty`` (the walks), every foot is down at least that fraction of the cycle::

    score = v                                   if feasible
    score = INFEASIBLE_SCORE - violation        otherwise

``v`` is the distance covered divided by the time survived and ``violation`` the summed amounts
by which the episode misses each bound (:func:`footfall_violation`), so among infeasible
candidates the nearer one ranks higher, and every feasible candidate outranks every infeasible
one. The optimiser maximises the mean score over gaits and seeds. Searches run in normalised
[0, 1]^d coordinates, with a CMA-ES written here, after a Latin-hypercube sweep (the default), or
with SciPy's differential evolution; all are deterministic given ``seed``.
"""

from __future__ import annotations

import csv
import math
import multiprocessing
import os
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from cpg_env.baselines import ZeroResidual
from cpg_env.env import CPGQuadEnv
from cpg_env.evaluation import (
    ACCEPT_SPEED_M_S,
    DEFAULT_CONTACT_DEBOUNCE_S,
    default_warmup_s,
    enough_seeds,
    evaluate,
    gait_kept,
    rollout,
    score_episode,
    write_csv,
)
from cpg_env.gaits import gait_min_duty, gait_names
from cpg_env.generators import GENERATORS
from cpg_env.mapping import HipMapping
from cpg_env.metrics import (
    ENTRAINED_MAX_LAG_ERROR_CYCLES,
    ENTRAINED_MIN_CLEAN_FRACTION,
    ENTRAINED_MIN_LOCKING,
    ENTRAINED_TOUCHDOWNS_PER_CYCLE,
    LEGS,
)
from cpg_env.robot import HIP_RANGE_RAD

MAPPING_PARAMS: tuple[str, ...] = (
    "front_offset_rad",
    "front_scale_rad",
    "hind_offset_rad",
    "hind_scale_rad",
    "hind_delay_cycles",
)
FREQUENCY_PARAM = "frequency_hz"
METHODS: tuple[str, ...] = ("hybrid", "cmaes", "de")
INFEASIBLE_SCORE = -10.0
"""An infeasible episode's score before its violation is taken off: below any speed a feasible
episode can have, so feasibility always ranks first."""
UNLANDED_LAG_VIOLATION_CYCLES = 0.5
"""What a leg with no footfall lag (it never lands) adds to the violation: the worst lag error."""
UNSCORED_VIOLATION = 5.0 * len(LEGS)
"""The violation of an episode too short to score at all: worse than any scored one can be."""
DEFAULT_VALIDATION_SEEDS: tuple[int, ...] = (1000, 1001, 1002, 1003, 1004)
"""Seeds the searches never use (they use 0, 1, 2, ...)."""
DECIMALS = 4
"""Decimals of every tuned value."""


# ---------------------------------------------------------------------------------------------
# Search space
# ---------------------------------------------------------------------------------------------


def _interval(name: str, bounds: Sequence[float], lowest: float, highest: float) -> tuple[float, float]:
    try:
        low, high = (float(b) for b in bounds)
    except (TypeError, ValueError):
        raise ValueError(f"{name} bounds must be two numbers (low, high), got {bounds!r}") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"{name} bounds must be finite with low < high, got {bounds!r}")
    if low < lowest or high > highest:
        raise ValueError(f"{name} bounds {bounds!r} must lie within [{lowest}, {highest}]")
    return low, high


@dataclass(frozen=True)
class SearchSpace:
    """Bounds of the tuned parameters, and the frequency used when it is not tuned."""

    offset_rad: tuple[float, float] = (-0.8, 0.8)
    """Front and hind hip offsets."""
    scale_rad: tuple[float, float] = (0.0, 1.0)
    """Front and hind hip scales (rad per unit of CPG output; hip amplitude = scale * r0)."""
    delay_cycles: tuple[float, float] = (-0.45, 0.45)
    """The hind legs' hip-to-footfall delay the chain lags compensate (cycles)."""
    frequency_hz: tuple[float, float] = (0.5, 3.0)
    """CPG frequency, when ``tune_frequency``."""
    tune_frequency: bool = False
    """Search the frequency too; otherwise it stays at ``fixed_frequency_hz``."""
    fixed_frequency_hz: float = 1.0
    """The frequency when it is not tuned."""

    def __post_init__(self) -> None:
        hip_low, hip_high = HIP_RANGE_RAD
        object.__setattr__(self, "offset_rad", _interval("offset_rad", self.offset_rad, hip_low, hip_high))
        object.__setattr__(self, "scale_rad", _interval("scale_rad", self.scale_rad, 0.0, hip_high))
        object.__setattr__(self, "delay_cycles", _interval("delay_cycles", self.delay_cycles, -0.499, 0.499))
        object.__setattr__(self, "frequency_hz", _interval("frequency_hz", self.frequency_hz, 1e-3, 20.0))
        f = float(self.fixed_frequency_hz)
        if not (math.isfinite(f) and f > 0):
            raise ValueError(
                f"fixed_frequency_hz must be a finite number > 0, got {self.fixed_frequency_hz!r}"
            )

    @property
    def names(self) -> tuple[str, ...]:
        """The searched parameters, in vector order."""
        return MAPPING_PARAMS + ((FREQUENCY_PARAM,) if self.tune_frequency else ())

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds, vector order."""
        return np.array([self._bounds(n)[0] for n in self.names])

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds, vector order."""
        return np.array([self._bounds(n)[1] for n in self.names])

    def _bounds(self, name: str) -> tuple[float, float]:
        if name == FREQUENCY_PARAM:
            return self.frequency_hz
        if name == "hind_delay_cycles":
            return self.delay_cycles
        return self.offset_rad if name.endswith("offset_rad") else self.scale_rad

    def encode(self, mapping: HipMapping, frequency_hz: float | None = None) -> np.ndarray:
        """A mapping (and frequency) as a point of [0, 1]^d, checking it lies within the bounds."""
        values = asdict(mapping) | {
            FREQUENCY_PARAM: self.fixed_frequency_hz if frequency_hz is None else frequency_hz
        }
        raw = np.array([float(values[n]) for n in self.names])
        outside = [
            f"{n}={float(v)!r}"
            for n, v, lo, hi in zip(self.names, raw, self.lower, self.upper, strict=True)
            if not lo <= v <= hi
        ]
        if outside:
            raise ValueError(f"start point {', '.join(outside)} lies outside the search bounds")
        return (raw - self.lower) / (self.upper - self.lower)

    def clip(self, mapping: HipMapping) -> HipMapping:
        """The nearest mapping within the bounds."""
        values = {n: float(np.clip(v, *self._bounds(n))) for n, v in asdict(mapping).items()}
        return HipMapping(**values)

    def decode(self, unit: np.ndarray) -> tuple[HipMapping, float]:
        """A point of [0, 1]^d as (mapping, frequency_hz); out-of-range coordinates are clipped."""
        raw = self.lower + np.clip(unit, 0.0, 1.0) * (self.upper - self.lower)
        # Rounded to what mapping.yaml will hold, so every figure is of the values written there
        # (the gaits are chaotic enough that the fifth decimal can decide a fall).
        values = dict(zip(self.names, (round(float(v), DECIMALS) for v in raw), strict=True))
        frequency = values.pop(FREQUENCY_PARAM, self.fixed_frequency_hz)
        return HipMapping(**values), float(frequency)


# ---------------------------------------------------------------------------------------------
# Objective
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EpisodeScore:
    """One open-loop episode's figures and its score."""

    gait: str
    seed: int
    speed_m_s: float
    """Forward distance / time survived."""
    fell: bool
    duration_s: float
    entrained: bool
    """The episode's footfall-fidelity verdict."""
    min_duty: float
    """The smallest duty factor over the legs."""
    violation: float
    """How far the episode misses feasibility (0 when feasible, see :func:`footfall_violation`)."""
    score: float

    @property
    def feasible(self) -> bool:
        """Entrained, not fallen, and every foot down long enough for the gait."""
        return self.violation == 0.0


def check_gaits(gaits: Sequence[str]) -> tuple[str, ...]:
    """Gait names, validated against configs/gaits.yaml."""
    if isinstance(gaits, str):
        gaits = [gaits]
    names = tuple(gaits)
    if not names:
        raise ValueError("need at least one gait")
    valid = gait_names()
    for name in names:
        if name not in valid:
            raise ValueError(f"unknown gait {name!r}; valid gaits are {list(valid)}")
    return names


def footfall_violation(row: Mapping[str, Any], min_duty: float = 0.0) -> float:
    """The summed amounts by which a scored episode (a :func:`score_episode` row) misses each
    bound of feasibility: per leg its touchdowns per cycle, locking, clean cycles, lag error and
    duty, plus 1 for a fall. 0 exactly when the episode is entrained, upright and ``min_duty`` is
    met (:func:`cpg_env.evaluation.gait_kept`), so the constraint is the acceptance rule itself."""
    low, high = ENTRAINED_TOUCHDOWNS_PER_CYCLE
    total = float(bool(row["fell"]))
    for leg in LEGS:
        rate, locking = float(row[f"touchdowns_per_cycle_{leg}"]), float(row[f"locking_{leg}"])
        if not math.isfinite(rate):  # too short to score at all
            return total + UNSCORED_VIOLATION
        total += max(0.0, low - rate, rate - high)
        total += max(0.0, ENTRAINED_MIN_LOCKING - locking)
        total += max(0.0, ENTRAINED_MIN_CLEAN_FRACTION - float(row[f"clean_cycles_{leg}"]))
        lag_error = float(row[f"lag_error_{leg}"])
        total += (
            max(0.0, abs(lag_error) - ENTRAINED_MAX_LAG_ERROR_CYCLES)
            if math.isfinite(lag_error)
            else UNLANDED_LAG_VIOLATION_CYCLES
        )
        total += max(0.0, min_duty - float(row[f"duty_{leg}"]))
    return total


@dataclass(frozen=True)
class Objective:
    """Mean episode score of a candidate over gaits and seeds (picklable, so a pool can run it)."""

    space: SearchSpace
    gaits: tuple[str, ...]
    seeds: tuple[int, ...] = (0, 1, 2)
    episode_s: float = 20.0
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    """Extra CPGQuadEnv settings (e.g. r0, g)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "gaits", check_gaits(self.gaits))
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        if not self.seeds:
            raise ValueError("need at least one seed")
        value = float(self.episode_s)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"episode_s must be a finite number > 0, got {self.episode_s!r}")

    @property
    def warmup_s(self) -> float:
        """Start-up left out of the footfall scoring (the benchmark's rule)."""
        return default_warmup_s(self.episode_s)

    def __call__(self, unit: np.ndarray) -> float:
        """The mean score of the candidate at ``unit`` (normalised coordinates)."""
        return float(np.mean([e.score for e in self.episodes(unit)]))

    def episodes(self, unit: np.ndarray) -> list[EpisodeScore]:
        """Every (gait, seed) episode of the candidate at ``unit``."""
        mapping, frequency_hz = self.space.decode(np.asarray(unit, dtype=float))
        return [
            self.run_episode(gait, mapping, frequency_hz, seed) for gait in self.gaits for seed in self.seeds
        ]

    def score_row(self, gait: str, mapping: HipMapping, frequency_hz: float, seed: int) -> dict[str, Any]:
        """The zero residual's episode, scored as :func:`cpg_env.evaluation.evaluate` scores it."""
        env = CPGQuadEnv(
            gait=gait,
            frequency_hz=frequency_hz,
            mapping=mapping,
            time_limit_s=self.episode_s,
            **self.env_kwargs,
        )
        try:
            trace, extras = rollout(env, OpenLoop(), seed)
            return score_episode(
                trace, extras, env.robot.total_mass_kg, self.warmup_s, self.contact_debounce_s
            )
        finally:
            env.close()

    def run_episode(self, gait: str, mapping: HipMapping, frequency_hz: float, seed: int) -> EpisodeScore:
        """Roll out the zero residual for ``episode_s`` and score it."""
        row = self.score_row(gait, mapping, frequency_hz, seed)
        duration_s = float(row["duration_s"])
        speed = float(row["mean_speed_m_s"]) if duration_s > 0 else 0.0
        violation = footfall_violation(row, gait_min_duty(gait))
        score = speed if violation == 0.0 else INFEASIBLE_SCORE - violation
        duties = [float(row[f"duty_{leg}"]) for leg in LEGS]
        return EpisodeScore(
            gait,
            seed,
            speed,
            bool(row["fell"]),
            duration_s,
            bool(row["entrained"]),
            min(duties) if all(map(math.isfinite, duties)) else math.nan,
            violation,
            float(score),
        )


# ---------------------------------------------------------------------------------------------
# Optimisers (maximise f over [0, 1]^d; each calls ``evaluate_batch`` once per generation)
# ---------------------------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------------------------
# Tuning
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TuningResult:
    """The best candidate of a search and how it was found."""

    gaits: tuple[str, ...]
    """One gait for a per-gait tuning, several for a shared set."""
    mapping: HipMapping
    frequency_hz: float
    objective: float
    """Mean episode score on the search seeds."""
    episodes: tuple[EpisodeScore, ...]
    """The best candidate's episodes on the search seeds."""
    start_objective: float
    n_evaluations: int
    """Candidates scored (each is len(gaits) * len(seeds) episodes)."""
    best_so_far: tuple[float, ...]
    """Best objective after each evaluation, for convergence plots."""
    method: str
    seed: int
    objective_settings: Objective = field(repr=False)
    restarts: int = 1

    @property
    def speeds_m_s(self) -> dict[str, list[float]]:
        """Per gait, the best candidate's speed on each search seed."""
        return {g: [e.speed_m_s for e in self.episodes if e.gait == g] for g in self.gaits}

    @property
    def falls(self) -> dict[str, int]:
        """Per gait, falls of the best candidate over the search seeds."""
        return {g: sum(e.fell for e in self.episodes if e.gait == g) for g in self.gaits}


EpisodeBatch = Callable[[np.ndarray], list[list[EpisodeScore]]]


@contextmanager
def _episode_runner(objective: Objective, workers: int) -> Iterator[EpisodeBatch]:
    """Run a batch's episodes in-process (workers=1) or in a process pool; order is kept either way."""
    if workers <= 1:
        yield lambda x: [objective.episodes(row) for row in x]
        return
    # spawn, not fork: a forked MuJoCo/OpenGL process inherits state it cannot use
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        yield lambda x: pool.map(objective.episodes, list(x), chunksize=1)


def tune(
    objective: Objective,
    budget: int,
    seed: int = 0,
    method: Literal["hybrid", "cmaes", "de"] = "hybrid",
    start: HipMapping | None = None,
    start_frequency_hz: float | None = None,
    workers: int = 1,
    sigma0: float = 0.25,
    on_batch: Callable[[int, float], None] | None = None,
    restarts: int = 1,
) -> TuningResult:
    """Maximise ``objective`` with ``budget`` candidate evaluations, starting from ``start``.

    ``method``: "hybrid" (a Latin-hypercube sweep, then CMA-ES from its best), "cmaes" (from
    ``start``, step ``sigma0`` of the cube) or "de" (SciPy's differential evolution).
    ``restarts`` independent searches share the budget and the best of them wins: the gaits'
    landscapes are multimodal enough that one search's result depends on its seed.
    ``start`` defaults to GhostDog's mapping (clipped into the bounds), ``start_frequency_hz``
    to the space's ``fixed_frequency_hz`` (clipped into the bounds) when the frequency is tuned.
    Deterministic given ``seed`` (also with ``workers > 1``). ``on_batch(evaluations_so_far,
    best_objective)`` is called after every generation.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if not (isinstance(restarts, int) and restarts >= 1):
        raise ValueError(f"restarts must be an int >= 1, got {restarts!r}")
    if not (isinstance(budget, int) and budget >= restarts):
        raise ValueError(
            f"budget must be an int >= restarts={restarts} (candidate evaluations), got {budget!r}"
        )
    space = objective.space
    if start_frequency_hz is None and space.tune_frequency:
        start_frequency_hz = float(np.clip(space.fixed_frequency_hz, *space.frequency_hz))
    x0 = space.encode(start or space.clip(HipMapping()), start_frequency_hz)
    best: dict[str, Any] = {"score": -math.inf, "episodes": [], "spent": 0}

    with _episode_runner(objective, workers) as run_batch:

        def evaluate_batch(x: np.ndarray) -> np.ndarray:
            episodes = run_batch(x)
            scores = np.array([np.mean([e.score for e in eps]) for eps in episodes])
            i = int(np.argmax(scores))
            if scores[i] > best["score"]:
                best.update(score=float(scores[i]), episodes=episodes[i])
            best["spent"] += len(x)
            if on_batch is not None:
                on_batch(best["spent"], best["score"])
            return scores

        all_points, all_scores = [], []
        for restart in range(restarts):
            # restart 0 keeps the plain seed, so restarts=1 repeats a single search exactly
            rng = np.random.default_rng(seed if restart == 0 else (seed, restart))
            share = budget // restarts + (restart < budget % restarts)
            if method == "hybrid":
                points, scores = explore_then_refine(evaluate_batch, x0, share, rng)
            elif method == "cmaes":
                points, scores = cma_es(evaluate_batch, x0, share, rng, sigma0=sigma0)
            else:
                points, scores = differential_evolution(evaluate_batch, x0, share, rng)
            all_points.append(points)
            all_scores.append(scores)
    points, scores = np.concatenate(all_points), np.concatenate(all_scores)
    i = int(np.argmax(scores))
    mapping, frequency_hz = space.decode(points[i])
    return TuningResult(
        gaits=objective.gaits,
        mapping=mapping,
        frequency_hz=frequency_hz,
        objective=float(scores[i]),
        episodes=tuple(best["episodes"]),
        # every optimiser scores the start point first
        start_objective=float(scores[0]),
        n_evaluations=int(scores.size),
        best_so_far=tuple(float(v) for v in np.maximum.accumulate(scores)),
        method=method,
        seed=int(seed),
        objective_settings=objective,
        restarts=restarts,
    )


# ---------------------------------------------------------------------------------------------
# Validation on fresh seeds (the benchmark's own scoring)
# ---------------------------------------------------------------------------------------------


def OpenLoop() -> ZeroResidual:
    """The zero residual on the env's own generator, named as the tuner's rows name it."""
    return ZeroResidual(name="cpg_tuned")


@dataclass(frozen=True)
class Validation:
    """A mapping's figures over fresh seeds, scored as the gait benchmark scores them."""

    gait: str
    mapping: HipMapping
    frequency_hz: float
    seeds: tuple[int, ...]
    episode_s: float
    rows: tuple[Mapping[str, Any], ...] = field(repr=False)
    """Each seed's :func:`cpg_env.evaluation.evaluate` row."""

    def _column(self, key: str) -> np.ndarray:
        return np.array([float(r[key]) for r in self.rows])

    @property
    def speeds_m_s(self) -> tuple[float, ...]:
        """Each seed's distance / time survived."""
        return tuple(self._column("mean_speed_m_s"))

    @property
    def speed_mean_m_s(self) -> float:
        """Mean speed over the seeds."""
        return float(np.mean(self.speeds_m_s))

    @property
    def speed_std_m_s(self) -> float:
        """Population std of the speed over the seeds."""
        return float(np.std(self.speeds_m_s))

    @property
    def n_fell(self) -> int:
        """Seeds on which the robot fell."""
        return int(self._column("fell").sum())

    @property
    def n_entrained(self) -> int:
        """Seeds that kept the gait: entrained, upright and every foot down ``min_duty`` of the time."""
        return sum(gait_kept(r, self.gait) for r in self.rows)

    @property
    def n_fast(self) -> int:
        """Seeds that ran the whole episode without falling at >= 0.3 m/s."""
        return sum((not r["fell"]) and float(r["mean_speed_m_s"]) >= ACCEPT_SPEED_M_S for r in self.rows)

    @property
    def accepted(self) -> bool:
        """The gait is real on these seeds: at least 4 of 5 (in proportion) entrained."""
        return enough_seeds(self.n_entrained, len(self.seeds))

    def figures(self) -> dict[str, Any]:
        """The validation as plain data for YAML and tables: speed, falls, the fidelity verdict
        and, per leg (LF LH RH RF, means over seeds), touchdowns per cycle, locking, duty and lag error."""

        def per_leg(prefix: str) -> list[float | None]:
            return [_round_or_none(float(np.nanmean(self._column(f"{prefix}_{leg}")))) for leg in LEGS]

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a leg that never lands: nan, kept as None
            legs = {
                "touchdowns_per_cycle": per_leg("touchdowns_per_cycle"),
                "locking": per_leg("locking"),
                "duty": per_leg("duty"),
                "lag_error_cycles": per_leg("lag_error"),
            }
        n = len(self.seeds)
        return {
            "validation_seeds": list(self.seeds),
            "episode_s": self.episode_s,
            "speed_m_s_mean": round(self.speed_mean_m_s, 3),
            "speed_m_s_std": round(self.speed_std_m_s, 3),
            "speeds_m_s": [round(v, 3) for v in self.speeds_m_s],
            "fell": f"{self.n_fell}/{n}",
            "entrained_seeds": f"{self.n_entrained}/{n}",
            "fast_seeds": f"{self.n_fast}/{n}",
            **legs,
            "cost_of_transport_median": _round_or_none(float(np.median(self._column("cost_of_transport")))),
            "accepted": self.accepted,
        }


def _round_or_none(value: float, decimals: int = 3) -> float | None:
    return round(value, decimals) if math.isfinite(value) else None


def validate(
    gait: str,
    mapping: HipMapping,
    frequency_hz: float,
    seeds: Sequence[int] = DEFAULT_VALIDATION_SEEDS,
    episode_s: float = 20.0,
    env_kwargs: Mapping[str, Any] | None = None,
) -> Validation:
    """Run the open-loop gait on ``seeds`` through :func:`cpg_env.evaluation.evaluate`."""
    (gait,) = check_gaits([gait])
    kwargs = dict(env_kwargs or {}) | {
        "gait": gait,
        "frequency_hz": frequency_hz,
        "mapping": mapping,
        "time_limit_s": float(episode_s),
    }
    result = evaluate(OpenLoop(), kwargs, len(seeds), list(seeds), warmup_s=default_warmup_s(episode_s))
    return Validation(
        gait=gait,
        mapping=mapping,
        frequency_hz=float(frequency_hz),
        seeds=tuple(int(s) for s in seeds),
        episode_s=float(episode_s),
        rows=tuple(result.rows),
    )


# ---------------------------------------------------------------------------------------------
# configs/mapping.yaml
# ---------------------------------------------------------------------------------------------

SHARED_KEY = "shared"

YAML_HEADER = """\
# CPG output -> hip angle mapping: hip_i = offset_i + scale_i * y_i (the seed's "scaling/H,
# offset/H"), set front and hind. Angles in radians; a positive angle swings the foot forward.
# hind.delay_cycles is how much later in its hip cycle a hind foot lands than a front one; the CPG's
# chains are given the gait table's lags less it, so that the footfalls follow the table.
#
# `shared` is the one set used for every gait without its own entry (and for gait schedules);
# `gaits` holds per-gait sets with their tuned frequency_hz. Written by scripts/tune_mapping.py:
# each entry's `figures` are the open-loop gait's validation on seeds the search never saw
# (speed = distance / time survived, mean ± std over seeds; entrained_seeds = seeds on which every
# leg lands once per CPG cycle, phase-locked, at the table's lag (cpg_env.metrics.footfall_fidelity),
# without a fall and, in the walks, with every duty >= 0.5; per-leg lists are LF LH RH RF means over
# seeds; accepted = >= 4 of 5 seeds entrained; fast_seeds = seeds at >= 0.3 m/s for the whole episode).
# Each entry's figures.command names the run that produced it: with --keep-better, a later run
# replaces an entry only if its search scored higher under the same objective (search seeds only).
"""


def entry_for(result: TuningResult, validation: Mapping[str, Any] | None, command: str) -> dict[str, Any]:
    """One mapping.yaml entry: the mapping, its frequency and the figures (validation's) behind it."""
    figures: dict[str, Any] = {
        "search": {
            "method": result.method,
            "seed": result.seed,
            "restarts": result.restarts,
            "evaluations": result.n_evaluations,
            "search_seeds": list(result.objective_settings.seeds),
            "episode_s": result.objective_settings.episode_s,
            "objective_kind": OBJECTIVE_KIND,
            "generator": result.objective_settings.env_kwargs.get("generator", "cpg"),
            "objective": round(result.objective, 4),
            "start_objective": round(result.start_objective, 4),
        },
    }
    if validation is not None:
        figures["validation"] = dict(validation)
    figures["command"] = command
    return result.mapping.to_config() | {"frequency_hz": result.frequency_hz, "figures": figures}


def write_mapping_yaml(
    path: str | Path,
    gait_entries: Mapping[str, Mapping[str, Any]],
    shared_entry: Mapping[str, Any] | None = None,
    keep_better: bool = False,
) -> Path:
    """Merge entries into ``path`` (keeping gaits and the shared set not given), and write it.

    With ``keep_better``, an existing entry stays if its search scored higher under the same
    objective (same search seeds, episode length and penalties): several searches then add up
    to a best-of, chosen on the search seeds only, never on the validation seeds.
    """
    path = Path(path)
    existing = yaml.safe_load(path.read_text()) if path.is_file() else None
    existing = existing or {}
    old_gaits = dict(existing.get("gaits") or {})

    def chosen(old: Mapping[str, Any] | None, new: Mapping[str, Any]) -> dict[str, Any]:
        return dict(old) if keep_better and old is not None and _search_beats(old, new) else dict(new)

    shared = (
        chosen(existing.get(SHARED_KEY), shared_entry)
        if shared_entry is not None
        else existing.get(SHARED_KEY, HipMapping().to_config())
    )
    gaits = old_gaits | {g: chosen(old_gaits.get(g), e) for g, e in gait_entries.items()}
    order = [g for g in gait_names() if g in gaits] + sorted(set(gaits) - set(gait_names()))
    document = {SHARED_KEY: shared, "gaits": {g: gaits[g] for g in order}}
    path.parent.mkdir(parents=True, exist_ok=True)
    body = yaml.safe_dump(_plain(document), sort_keys=False, default_flow_style=None, width=110)
    # Every env reset reads mapping.yaml: replace it in one step so no reader sees half a file.
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(YAML_HEADER + body)
    os.replace(partial, path)
    return path


OBJECTIVE_KIND = "speed subject to entrainment"
"""Names the objective in mapping.yaml, so ``--keep-better`` never compares it with another kind."""
SEARCH_IDENTITY: tuple[str, ...] = ("search_seeds", "episode_s", "objective_kind", "generator")
"""What two searches must share for their objectives to be compared."""
_IDENTITY_DEFAULTS = {"generator": "cpg"}
"""What an entry written before a key was recorded had (every earlier search tuned the plain CPG)."""


def _search_beats(old: Mapping[str, Any], new: Mapping[str, Any]) -> bool:
    """Whether ``old``'s search objective is higher than ``new``'s, under the same objective."""
    old_search = (old.get("figures") or {}).get("search") or {}
    new_search = (new.get("figures") or {}).get("search") or {}
    if "objective" not in old_search or "objective" not in new_search:
        return False
    same = all(
        old_search.get(k, _IDENTITY_DEFAULTS.get(k)) == new_search.get(k, _IDENTITY_DEFAULTS.get(k))
        for k in SEARCH_IDENTITY
    )
    return same and float(old_search["objective"]) > float(new_search["objective"])


def _plain(value: Any) -> Any:
    """Numpy scalars and tuples as plain YAML-safe Python."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


# ---------------------------------------------------------------------------------------------
# A whole tuning run: every gait, then the shared set
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TuningConfig:
    """Everything a tuning run depends on (scripts/tune_mapping.py fills it from the command line)."""

    gaits: tuple[str, ...]
    """Gaits to tune one set each for (and to tune and validate the shared set on)."""
    per_gait: bool = True
    """Tune a set per gait."""
    shared: bool = False
    """Tune one set for all ``gaits`` together."""
    space: SearchSpace = field(default_factory=SearchSpace)
    budget: int = 250
    """Candidate evaluations per gait."""
    shared_budget: int = 120
    """Candidate evaluations for the shared set (each runs every gait)."""
    search_seeds: int = 3
    """Seeds 0..n-1 score each candidate."""
    shared_search_seeds: int = 2
    """Seeds per gait for the shared set."""
    episode_s: float = 20.0
    method: str = "hybrid"
    restarts: int = 1
    """Independent searches per set, sharing its budget (the best wins)."""
    seed: int = 0
    """Seeds the optimiser: gait k of gaits.yaml searches with seed + k, the shared set with seed + 9."""
    workers: int = 2
    validation_seeds: tuple[int, ...] = DEFAULT_VALIDATION_SEEDS
    validation_episode_s: float = 20.0
    start: HipMapping | None = None
    """Where each search starts (None: GhostDog's mapping, clipped into the bounds)."""
    generator: str = "cpg"
    """The rhythm generator the mappings are tuned for ("cpg", or "cpg_reset" with feedback)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "gaits", check_gaits(self.gaits))
        if self.generator not in GENERATORS:
            raise ValueError(f"generator must be one of {GENERATORS}, got {self.generator!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if set(self.validation_seeds) & set(range(max(self.search_seeds, self.shared_search_seeds))):
            raise ValueError(
                f"validation_seeds {self.validation_seeds} overlap the search seeds 0..{self.search_seeds - 1}"
            )

    def objective(self, gaits: Sequence[str], n_seeds: int) -> Objective:
        """The objective over ``gaits`` with seeds 0..n_seeds-1."""
        return Objective(
            self.space, tuple(gaits), tuple(range(n_seeds)), self.episode_s, env_kwargs=self.env_kwargs
        )

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The env settings every search and validation episode runs with."""
        return {"generator": self.generator}


@dataclass(frozen=True)
class TunedSet:
    """A tuned set ("trot", ..., or "shared") with its validation on each gait it serves."""

    name: str
    result: TuningResult
    validations: tuple[Validation, ...]
    wall_s: float


def run_tuning(
    config: TuningConfig, progress: Callable[[str, int, float], None] | None = None
) -> list[TunedSet]:
    """Tune and validate every set the config asks for; ``progress(set, evaluations, best)``."""
    jobs: list[tuple[str, tuple[str, ...], int, int, int]] = []
    if config.per_gait:
        # a gait's optimiser seed follows its place in gaits.yaml, not on the command line, so
        # tuning one gait alone repeats its search from a full run
        order = gait_names()
        jobs += [(g, (g,), config.budget, config.search_seeds, order.index(g)) for g in config.gaits]
    if config.shared:
        jobs.append(
            (SHARED_KEY, config.gaits, config.shared_budget, config.shared_search_seeds, len(gait_names()))
        )
    sets = []
    for name, gaits, budget, n_seeds, offset in jobs:
        start = time.perf_counter()
        hook = None if progress is None else (lambda n, best, name=name: progress(name, n, best))
        result = tune(
            config.objective(gaits, n_seeds),
            budget,
            seed=config.seed + offset,
            method=config.method,  # type: ignore[arg-type]
            start=config.start,
            workers=config.workers,
            on_batch=hook,
            restarts=config.restarts,
        )
        validations = tuple(
            validate(
                g,
                result.mapping,
                result.frequency_hz,
                config.validation_seeds,
                config.validation_episode_s,
                config.env_kwargs,
            )
            for g in gaits
        )
        sets.append(TunedSet(name, result, validations, time.perf_counter() - start))
    return sets


def shared_entry_for(tuned: TunedSet, command: str) -> dict[str, Any]:
    """The ``shared`` entry of mapping.yaml, with each gait's validation figures."""
    keep = ("speed_m_s_mean", "speed_m_s_std", "fell", "entrained_seeds", "fast_seeds", "accepted")
    first = tuned.validations[0]
    validation = {"validation_seeds": list(first.seeds), "episode_s": first.episode_s} | {
        v.gait: {k: v.figures()[k] for k in keep} for v in tuned.validations
    }
    return entry_for(tuned.result, validation, command)


def write_outputs(
    sets: Sequence[TunedSet],
    out_dir: str | Path,
    command: str,
    mapping_yaml: str | Path | None = None,
    keep_better: bool = False,
) -> dict[str, Path]:
    """summary.csv, summary.md, convergence.csv and command.txt in ``out_dir``; mapping.yaml if asked."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = [row for s in sets for row in summary_rows(s.name, s.result, s.validations)]
    paths = {
        "csv": out / "summary.csv",
        "md": out / "summary.md",
        "convergence": out / "convergence.csv",
        "command": out / "command.txt",
    }
    write_csv(rows, paths["csv"], SUMMARY_COLUMNS)
    lines = [
        "# Tuned hip mappings",
        "",
        f"Command: `{command}`",
        "",
        "Validation: the open-loop gait (zero residual) on seeds the search never used; speed is mean ± std",
        "over seeds of distance / time survived; *entrained* counts seeds on which every leg lands once per",
        "CPG cycle, phase-locked, at the table's lag, without a fall (walks: every duty >= 0.5); *td/cycle*",
        "and *worst lag err* are per leg LF LH RH RF over the seeds; *fast* counts seeds at >= 0.3 m/s for",
        "the whole episode; CoT is the median over seeds.",
        "",
        markdown_summary(rows),
        "| set | evaluations | search objective | start objective | wall (s) |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {s.name} | {s.result.n_evaluations} | {s.result.objective:.3f} | {s.result.start_objective:.3f} | "
        f"{s.wall_s:.0f} |"
        for s in sets
    ]
    paths["md"].write_text("\n".join(lines) + "\n")
    with paths["convergence"].open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["set", "evaluation", "best_objective"])
        for s in sets:
            writer.writerows([s.name, i + 1, round(v, 5)] for i, v in enumerate(s.result.best_so_far))
    paths["command"].write_text(command + "\n")
    if mapping_yaml is not None:
        gait_entries = {
            s.name: entry_for(s.result, s.validations[0].figures(), command)
            for s in sets
            if s.name != SHARED_KEY
        }
        shared = next((shared_entry_for(s, command) for s in sets if s.name == SHARED_KEY), None)
        paths["yaml"] = write_mapping_yaml(mapping_yaml, gait_entries, shared, keep_better)
    return paths


# ---------------------------------------------------------------------------------------------
# Summary tables
# ---------------------------------------------------------------------------------------------

SUMMARY_COLUMNS: tuple[str, ...] = (
    "set",
    "gaits",
    *MAPPING_PARAMS,
    "frequency_hz",
    "objective",
    "evaluations",
    "gait",
    "speed_m_s_mean",
    "speed_m_s_std",
    "fell",
    "entrained_seeds",
    "fast_seeds",
    "touchdowns_per_cycle",
    "locking",
    "duty",
    "lag_error_cycles",
    "cost_of_transport_median",
    "accepted",
)


def summary_rows(name: str, result: TuningResult, validations: Sequence[Validation]) -> list[dict[str, Any]]:
    """One row per validated gait of a tuned set, for CSV and markdown (per-leg lists joined by spaces)."""
    rows = []
    for v in validations:
        fig = v.figures()
        cells = {
            k: " ".join("–" if x is None else f"{x:g}" for x in fig[k])
            if isinstance(fig[k], list)
            else fig[k]
            for k in SUMMARY_COLUMNS
            if k in fig
        }
        rows.append(
            {"set": name, "gaits": " ".join(result.gaits)}
            | asdict(result.mapping)
            | {
                "frequency_hz": result.frequency_hz,
                "objective": round(result.objective, 4),
                "evaluations": result.n_evaluations,
                "gait": v.gait,
            }
            | cells
        )
    return rows


def markdown_summary(rows: Sequence[Mapping[str, Any]]) -> str:
    """A markdown table of :func:`summary_rows`."""
    headers = [
        "set",
        "gait",
        "front off/scale",
        "hind off/scale",
        "hind delay",
        "f (Hz)",
        "speed (m/s)",
        "fell",
        "entrained",
        "td/cycle",
        "lag err",
        "duty",
        "fast",
        "CoT",
        "accepted",
    ]
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    for r in rows:
        cot = "–" if r["cost_of_transport_median"] is None else f"{r['cost_of_transport_median']:.2f}"
        cells = [
            r["set"],
            r["gait"],
            f"{r['front_offset_rad']:+.3f} / {r['front_scale_rad']:.3f}",
            f"{r['hind_offset_rad']:+.3f} / {r['hind_scale_rad']:.3f}",
            f"{r['hind_delay_cycles']:+.3f}",
            f"{r['frequency_hz']:.2f}",
            f"{r['speed_m_s_mean']:.3f} ± {r['speed_m_s_std']:.3f}",
            r["fell"],
            r["entrained_seeds"],
            r["touchdowns_per_cycle"],
            r["lag_error_cycles"],
            r["duty"],
            r["fast_seeds"],
            cot,
            "yes" if r["accepted"] else "no",
        ]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


__all__ = [
    "DEFAULT_VALIDATION_SEEDS",
    "METHODS",
    "EpisodeScore",
    "Objective",
    "OpenLoop",
    "SearchSpace",
    "TunedSet",
    "TuningConfig",
    "TuningResult",
    "Validation",
    "check_gaits",
    "cma_es",
    "differential_evolution",
    "entry_for",
    "footfall_violation",
    "markdown_summary",
    "run_tuning",
    "shared_entry_for",
    "summary_rows",
    "tune",
    "validate",
    "write_mapping_yaml",
    "write_outputs",
]
