"""The tuner's objective: the open-loop gait's speed, subject to entrainment.

A candidate rolls out the zero residual on a few fixed seeds through the benchmark's own episode
loop and scoring (:func:`cpg_env.lab.rollout.rollout`, :func:`cpg_env.lab.evaluation.score_episode`).
Footfall fidelity is a constraint, not a weight: an episode is *feasible* when it does not fall,
is entrained (:func:`cpg_env.lab.metrics.footfall_fidelity`: one clean, phase-locked touchdown per leg
per CPG cycle at the table's lag) and, in a gait with a ``min_duty`` (the walks), every foot is
down at least that fraction of the cycle::

    score = v                                   if feasible
    score = INFEASIBLE_SCORE - violation        otherwise

``v`` is the distance covered divided by the time survived and ``violation`` the summed amounts
by which the episode misses each bound (:func:`footfall_violation`), so among infeasible
candidates the nearer one ranks higher, and every feasible candidate outranks every infeasible
one. :class:`Objective` is the mean score over gaits and seeds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.gaits import check_gaits, resolve_gait
from cpg_env.core.mapping import HipMapping
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.evaluation import score_episode
from cpg_env.lab.metrics import (
    DEFAULT_CONTACT_DEBOUNCE_S,
    ENTRAINED_MAX_LAG_ERROR_CYCLES,
    ENTRAINED_MIN_CLEAN_FRACTION,
    ENTRAINED_MIN_LOCKING,
    ENTRAINED_TOUCHDOWNS_PER_CYCLE,
    LEGS,
)
from cpg_env.lab.rollout import default_warmup_s, rollout
from cpg_env.tuning.search_space import SearchSpace

INFEASIBLE_SCORE = -10.0
"""An infeasible episode's score before its violation is taken off: below any speed a feasible
episode can have, so feasibility always ranks first."""
UNLANDED_LAG_VIOLATION_CYCLES = 0.5
"""What a leg with no footfall lag (it never lands) adds to the violation: the worst lag error."""
UNSCORED_VIOLATION = 5.0 * len(LEGS)
"""The violation of an episode too short to score at all: worse than any scored one can be."""
OBJECTIVE_KIND = "speed subject to entrainment"
"""Names the objective in mapping.yaml, so ``--keep-better`` never compares it with another kind."""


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


def footfall_violation(row: Mapping[str, Any], min_duty: float = 0.0) -> float:
    """The summed amounts by which a scored episode (a :func:`score_episode` row) misses each
    bound of feasibility: per leg its touchdowns per cycle, locking, clean cycles, lag error and
    duty, the table's split pairs' order (:func:`cpg_env.lab.metrics.split_order_violation`), plus 1
    for a fall. 0 exactly when the episode is entrained, upright and ``min_duty`` is
    met (:func:`cpg_env.lab.benchmark.gait_kept`), so the constraint is the acceptance rule itself."""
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
    order = float(row["order_violation_cycles"])
    # nan: a leg of a split pair never landed, which its lag error has already counted
    return total + (order if math.isfinite(order) else 0.0)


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
        """The zero residual's episode, scored as :func:`cpg_env.lab.evaluation.evaluate` scores it."""
        env = CPGQuadEnv(
            gait=gait,
            frequency_hz=frequency_hz,
            mapping=mapping,
            time_limit_s=self.episode_s,
            **self.env_kwargs,
        )
        try:
            trace, extras = rollout(env, ZeroResidual(name="cpg_tuned"), seed)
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
        violation = footfall_violation(row, resolve_gait(gait).min_duty)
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


__all__ = [
    "INFEASIBLE_SCORE",
    "OBJECTIVE_KIND",
    "UNLANDED_LAG_VIOLATION_CYCLES",
    "UNSCORED_VIOLATION",
    "EpisodeScore",
    "Objective",
    "footfall_violation",
]
