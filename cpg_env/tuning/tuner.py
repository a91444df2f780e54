"""Tune the seed's "scaling/H, offset/H", the hind legs' footfall delay and optionally the
frequency, per gait or once for all, and validate each tuned set on fresh seeds.

:func:`tune` maximises a :class:`cpg_env.tuning.objective.Objective` (the open-loop gait's speed,
subject to entrainment) over a :class:`cpg_env.tuning.search_space.SearchSpace` with one of the
optimisers of :mod:`cpg_env.tuning.optimisers` (:data:`METHODS`), scoring each generation through a
:mod:`cpg_env.batch.executor` (serial, a process pool or Ray); :func:`validate` runs the tuned mapping on seeds the search never used through the
benchmark's own :func:`cpg_env.lab.evaluation.evaluate`. :func:`run_tuning` does both for every set a
:class:`TuningConfig` asks for (scripts/tune_mapping.py); :mod:`cpg_env.tuning.report` and
:mod:`cpg_env.tuning.tuned_mappings` write what it found.
"""

from __future__ import annotations

import math
import time
import typing
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import numpy as np

from cpg_env.batch.executor import Executor, executor_or, make_executor
from cpg_env.core.extras import require
from cpg_env.core.gaits import check_gaits, gait_names
from cpg_env.core.generators import GENERATORS
from cpg_env.core.mapping import SHARED_KEY, HipMapping
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.benchmark import ACCEPT_SPEED_M_S, enough_seeds, gait_kept
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.metrics import LEGS
from cpg_env.lab.rollout import default_warmup_s
from cpg_env.tuning.objective import EpisodeScore, Objective
from cpg_env.tuning.optimisers import cma_es, differential_evolution, explore_then_refine
from cpg_env.tuning.search_space import SearchSpace

# tyro builds the tuner's command line (the tuning extra)
tyro = require("tyro", extra="tuning", needed_by="cpg_env.tuning")

Method = Literal["hybrid", "cmaes", "de"]
METHODS: tuple[str, ...] = typing.get_args(Method)
"""The optimisers :func:`tune` runs: explore_then_refine, cma_es, differential_evolution."""
FIRST_VALIDATION_SEED = 1000
DEFAULT_VALIDATION_SEEDS: tuple[int, ...] = tuple(range(FIRST_VALIDATION_SEED, FIRST_VALIDATION_SEED + 5))
"""Seeds the searches never use (they use 0, 1, 2, ...)."""


def _validation_seeds(validation_seeds: int = len(DEFAULT_VALIDATION_SEEDS)) -> tuple[int, ...]:
    """On the command line: how many fresh seeds (1000, 1001, ...) to validate on."""
    if validation_seeds < 1:
        raise ValueError(f"validation_seeds must be >= 1, got {validation_seeds!r}")
    return tuple(range(FIRST_VALIDATION_SEED, FIRST_VALIDATION_SEED + validation_seeds))


# ---------------------------------------------------------------------------------------------
# One search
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


def _check_sigma0(sigma0: float | None) -> None:
    if sigma0 is not None and not (math.isfinite(sigma0) and 0.0 < sigma0 <= 1.0):
        raise ValueError(f"sigma0 must lie in (0, 1] (a fraction of the cube), got {sigma0!r}")


def tune(
    objective: Objective,
    budget: int,
    seed: int = 0,
    method: Literal["hybrid", "cmaes", "de"] = "hybrid",
    start: HipMapping | None = None,
    start_frequency_hz: float | None = None,
    workers: int = 1,
    sigma0: float | None = None,
    on_batch: Callable[[int, float], None] | None = None,
    restarts: int = 1,
    executor: Executor | None = None,
) -> TuningResult:
    """Maximise ``objective`` with ``budget`` candidate evaluations, starting from ``start``.

    ``method``: "hybrid" (a Latin-hypercube sweep, then CMA-ES from its best), "cmaes" (from
    ``start``, first step ``sigma0`` of the cube, default 0.25) or "de" (SciPy's differential
    evolution); hybrid's CMA-ES starts with ``sigma0`` too (default 0.15).
    ``restarts`` independent searches share the budget and the best of them wins: the gaits'
    landscapes are multimodal enough that one search's result depends on its seed.
    ``start`` defaults to GhostDog's mapping (clipped into the bounds) with the space's
    fixed trims (``fixed_left_right_rad``, ``fixed_per_leg``), ``start_frequency_hz`` to the space's
    ``fixed_frequency_hz`` (clipped into the bounds) when the frequency is tuned.
    Each generation's candidates run through ``executor`` (:mod:`cpg_env.batch.executor`, left open),
    else a pool of ``workers`` processes; deterministic given ``seed`` whatever runs them.
    ``on_batch(evaluations_so_far, best_objective)`` is called after every generation.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    _check_sigma0(sigma0)
    if not (isinstance(restarts, int) and restarts >= 1):
        raise ValueError(f"restarts must be an int >= 1, got {restarts!r}")
    if not (isinstance(budget, int) and budget >= restarts):
        raise ValueError(
            f"budget must be an int >= restarts={restarts} (candidate evaluations), got {budget!r}"
        )
    space = objective.space
    if start_frequency_hz is None and space.tune_frequency:
        start_frequency_hz = float(np.clip(space.fixed_frequency_hz, *space.frequency_hz))
    if start is None:
        start = space.held_fixed(space.clip(HipMapping()))
    x0 = space.encode(start, start_frequency_hz)
    step = {} if sigma0 is None else {"sigma0": float(sigma0)}  # else each optimiser's own default
    best: dict[str, Any] = {"score": -math.inf, "episodes": [], "spent": 0}

    with executor_or(executor, workers) as runner:

        def evaluate_batch(x: np.ndarray) -> np.ndarray:
            episodes = runner.map(objective.episodes, list(x))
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
                points, scores = explore_then_refine(evaluate_batch, x0, share, rng, **step)
            elif method == "cmaes":
                points, scores = cma_es(evaluate_batch, x0, share, rng, **step)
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


@dataclass(frozen=True)
class Validation:
    """A mapping's figures over fresh seeds, scored as the gait benchmark scores them."""

    gait: str
    mapping: HipMapping
    frequency_hz: float
    seeds: tuple[int, ...]
    episode_s: float
    rows: tuple[Mapping[str, Any], ...] = field(repr=False)
    """Each seed's :func:`cpg_env.lab.evaluation.evaluate` row."""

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
            # rows from before the heading was recorded have none: None per seed
            "heading_change_turns": [
                _round_or_none(float(r.get("heading_change_turns", math.nan)), 2) for r in self.rows
            ],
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
    """Run the open-loop gait on ``seeds`` through :func:`cpg_env.lab.evaluation.evaluate`."""
    (gait,) = check_gaits([gait])
    kwargs = dict(env_kwargs or {}) | {
        "gait": gait,
        "frequency_hz": frequency_hz,
        "mapping": mapping,
        "time_limit_s": float(episode_s),
    }
    result = evaluate(
        ZeroResidual(name="cpg_tuned"), kwargs, len(seeds), list(seeds), warmup_s=default_warmup_s(episode_s)
    )
    return Validation(
        gait=gait,
        mapping=mapping,
        frequency_hz=float(frequency_hz),
        seeds=tuple(int(s) for s in seeds),
        episode_s=float(episode_s),
        rows=tuple(result.rows),
    )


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
    """The bounds searched."""
    budget: int = 250
    """Candidate evaluations per gait."""
    shared_budget: int = 120
    """Candidate evaluations for the shared set (each runs every gait)."""
    # (a tyro name is the command-line flag scripts/tune_mapping.py generates for the field)
    search_seeds: Annotated[int, tyro.conf.arg(name="seeds")] = 3
    """Seeds 0..n-1 score each candidate."""
    shared_search_seeds: Annotated[int, tyro.conf.arg(name="shared-seeds")] = 2
    """Seeds per gait for the shared set."""
    episode_s: float = 20.0
    """Length of each search episode (simulated s)."""
    method: Method = "hybrid"
    """The optimiser: explore_then_refine, cma_es or differential_evolution."""
    restarts: int = 1
    """Independent searches per set, sharing its budget (the best wins)."""
    sigma0: float | None = None
    """CMA-ES's first step as a fraction of the cube: with --method cmaes from --start (default
    0.25), with hybrid from the sweep's best (default 0.15). Small to refine a known set."""
    seed: int = 0
    """Seeds the optimiser: gait k of gaits.yaml searches with seed + k, the shared set with seed + 9."""
    workers: int = 2
    """Processes scoring candidates (with --ray local: the fresh Ray cluster's CPUs)."""
    ray: str | None = None
    """Score candidates on Ray: "auto" or the address (host:6379, ray://host:10001) of a running
    cluster, or "local" for a fresh cluster on this machine (needs pip install "cpgquad[ray]")."""
    validation_seeds: Annotated[tuple[int, ...], tyro.conf.arg(constructor=_validation_seeds)] = (
        DEFAULT_VALIDATION_SEEDS
    )
    """Fresh seeds each tuned set is validated on (never a search seed)."""
    validation_episode_s: float = 20.0
    """Length of each validation episode (simulated s)."""
    start: tuple[float, float, float, float, float] | None = None
    """Where each search starts: FRONT_OFFSET FRONT_SCALE HIND_OFFSET HIND_SCALE HIND_DELAY, with
    the space's trims (--left-right-rad, --per-leg-trims). None: GhostDog's mapping, clipped into
    the bounds."""
    generator: Literal["cpg", "sine", "cpg_reset"] = "cpg"
    """The rhythm generator the mappings are tuned for ("cpg", or "cpg_reset" with feedback)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "gaits", check_gaits(self.gaits))
        if self.generator not in GENERATORS:
            raise ValueError(f"generator must be one of {GENERATORS}, got {self.generator!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        for name in ("budget", "shared_budget", "search_seeds", "shared_search_seeds", "restarts", "workers"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        _check_sigma0(self.sigma0)
        if not self.validation_seeds:
            raise ValueError("validation_seeds must name at least one seed")
        _ = self.start_mapping  # a start HipMapping refuses (non-finite, a delay past half a cycle), now
        if set(self.validation_seeds) & set(range(max(self.search_seeds, self.shared_search_seeds))):
            raise ValueError(
                f"validation_seeds {self.validation_seeds} overlap the search seeds 0..{self.search_seeds - 1}"
            )

    @property
    def start_mapping(self) -> HipMapping | None:
        """``start`` as a mapping, its trims the space's (None: :func:`tune`'s default)."""
        if self.start is None:
            return None
        return self.space.held_fixed(HipMapping(*self.start))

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
    with make_executor(config.workers, config.ray) as executor:
        for name, gaits, budget, n_seeds, offset in jobs:
            sets.append(_tune_and_validate(config, executor, name, gaits, budget, n_seeds, offset, progress))
    return sets


def _tune_and_validate(
    config: TuningConfig,
    executor: Executor,
    name: str,
    gaits: tuple[str, ...],
    budget: int,
    n_seeds: int,
    offset: int,
    progress: Callable[[str, int, float], None] | None,
) -> TunedSet:
    """One set of :func:`run_tuning`: searched, then validated on every gait it serves."""
    start = time.perf_counter()
    hook = None if progress is None else (lambda n, best, name=name: progress(name, n, best))
    result = tune(
        config.objective(gaits, n_seeds),
        budget,
        seed=config.seed + offset,
        method=config.method,  # type: ignore[arg-type]
        start=config.start_mapping,
        on_batch=hook,
        restarts=config.restarts,
        executor=executor,
        sigma0=config.sigma0,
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
    return TunedSet(name, result, validations, time.perf_counter() - start)


__all__ = [
    "DEFAULT_VALIDATION_SEEDS",
    "METHODS",
    "TunedSet",
    "TuningConfig",
    "TuningResult",
    "Validation",
    "run_tuning",
    "tune",
    "validate",
]
