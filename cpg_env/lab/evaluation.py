"""Score episodes and evaluate agents: one episode's metrics, and an agent over many seeds.

An episode comes from :func:`cpg_env.lab.rollout.rollout`; :func:`score_episode` turns its trace into
one result row (footfall fidelity on debounced contacts, speed, CoT, duty, Froude, rewards), and
:func:`evaluate` runs an agent on a list of seeds and gives the rows and their mean and std.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from cpg_env.core.gait_keeping import footfall_score_trace
from cpg_env.core.robot import LEG_LENGTH_M
from cpg_env.lab.metrics import (
    DEFAULT_CONTACT_DEBOUNCE_S,
    LEGS,
    EpisodeTrace,
    debounce_contacts,
    debounce_samples,
    episode_metrics,
    summarize,
)
from cpg_env.lab.rollout import (
    DEFAULT_WARMUP_S,
    Agent,
    Recorder,
    RolloutExtras,
    agent_name,
    make_env,
    rollout,
)

LABEL_KEYS: tuple[str, ...] = ("agent", "gait", "generator", "seed", "termination_reason")
"""The non-numeric (or identifying) columns of a result row."""


def score_episode(
    trace: EpisodeTrace,
    extras: RolloutExtras,
    mass_kg: float,
    warmup_s: float = DEFAULT_WARMUP_S,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
) -> dict[str, float]:
    """The episode's metrics (debounced contacts) against its starting gait's table, plus rewards."""
    k = debounce_samples(extras.control_dt_s, contact_debounce_s)
    scored = replace(trace, contacts=debounce_contacts(trace.contacts, k)) if k else trace
    metrics = episode_metrics(
        scored, target_phases=extras.gait_table, mass_kg=mass_kg, leg_length_m=LEG_LENGTH_M, warmup_s=warmup_s
    )
    return metrics | {
        "footfall_score": _mean_footfall_score(trace, extras, warmup_s, contact_debounce_s),
        "episode_reward": extras.episode_reward,
        "frequency_hz": extras.frequency_hz,
        "contact_debounce_s": contact_debounce_s,
    }


def _mean_footfall_score(
    trace: EpisodeTrace, extras: RolloutExtras, warmup_s: float, contact_debounce_s: float
) -> float:
    """The gait-keeping reward's footfall score (in [-1, 1], before its weight) averaged over the
    scored window: what ``reward_gait / weight`` would have paid, per step, on the raw contacts."""
    phase = trace.oscillator_phase_rad
    steady = trace.t_s[1:] >= trace.t_s[0] + warmup_s
    if not np.any(steady) or not np.all(np.isfinite(phase)) or np.ptp(np.unwrap(phase)) == 0:
        return math.nan  # no cycle to score on (direct hip targets run no CPG: the phase is nan)
    table = [extras.gait_table[leg] for leg in LEGS]
    scores = footfall_score_trace(
        trace.contacts, phase, table, extras.control_dt_s, contact_debounce_s, extras.gait_min_duty
    )
    return float(scores[steady].mean())


@dataclass(frozen=True)
class EvaluationResult:
    """Per-episode rows and their (mean, std) summary."""

    rows: list[dict[str, Any]]
    """One dict per episode: the metrics, episode_reward, and agent, gait, generator, seed."""
    summary: dict[str, tuple[float, float]]
    """Per numeric key, (mean, std) over episodes (nan-aware, see metrics.summarize)."""
    episodes: list[tuple[EpisodeTrace, RolloutExtras]] = field(default_factory=list, repr=False)
    """The raw traces, for plots (only if asked for: ``keep_episodes``)."""


def numeric_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, tuple[float, float]]:
    """:func:`metrics.summarize` over the numeric, non-label columns of ``rows``."""
    numeric = [
        {
            k: v
            for k, v in row.items()
            if k not in LABEL_KEYS and isinstance(v, int | float) and not isinstance(v, bool)
        }
        for row in rows
    ]
    return summarize(numeric)


def evaluate(
    agent: Agent,
    env_kwargs: Mapping[str, Any] | None = None,
    n_episodes: int = 5,
    seeds: Sequence[int] | None = None,
    *,
    warmup_s: float = DEFAULT_WARMUP_S,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
    options: Mapping[str, Any] | None = None,
    recorder: Recorder | None = None,
    recorded_seeds: Iterable[int] | None = None,
    keep_episodes: bool = False,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
) -> EvaluationResult:
    """Run ``n_episodes`` (seeds ``0..n-1`` unless given) in a fresh env and score each one.

    ``recorder`` sees the episodes whose seed is in ``recorded_seeds`` (all, if None);
    ``on_episode`` is called with each row as it is done (for progress bars).
    """
    seeds = list(range(n_episodes)) if seeds is None else [int(s) for s in seeds]
    if len(seeds) != n_episodes or n_episodes < 1:
        raise ValueError(f"need n_episodes >= 1 seeds, got n_episodes={n_episodes} and seeds={seeds}")
    record = None if recorded_seeds is None else set(recorded_seeds)
    name = agent_name(agent)
    env = make_env(agent, env_kwargs)
    rows: list[dict[str, Any]] = []
    episodes: list[tuple[EpisodeTrace, RolloutExtras]] = []
    try:
        mass_kg = env.unwrapped.robot.total_mass_kg
        for seed in seeds:
            hook = recorder if record is None or seed in record else None
            trace, extras = rollout(env, agent, seed, options, hook)
            row: dict[str, Any] = {
                "agent": name,
                "gait": extras.gait,
                "generator": extras.generator or "none",  # direct mode runs no generator
                "seed": seed,
            }
            row |= score_episode(trace, extras, mass_kg, warmup_s, contact_debounce_s)
            row["steps"] = len(trace.t_s) - 1
            row["termination_reason"] = extras.termination_reason or ""
            rows.append(row)
            if keep_episodes:
                episodes.append((trace, extras))
            if on_episode is not None:
                on_episode(row)
    finally:
        env.close()
    return EvaluationResult(rows=rows, summary=numeric_summary(rows), episodes=episodes)


__all__ = [
    "LABEL_KEYS",
    "EvaluationResult",
    "evaluate",
    "numeric_summary",
    "score_episode",
]
