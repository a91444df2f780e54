"""The gait benchmark: every agent on every gait over seeds, its results table and its acceptance.

:func:`run_benchmark` evaluates each agent on each gait at the gait's tuned frequency;
``BENCHMARK_COLUMNS`` is its table (one line per gait and agent, handed to
:func:`cpg_env.batch.tables.markdown_table`), and :func:`gait_acceptance` says which gaits each agent
reproduces: entrained on 80 % of the seeds, and fast enough without a fall.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cpg_env.batch.executor import Executor, SerialExecutor
from cpg_env.batch.tables import MISSING, Column, Rows, count, group_rows, mean_std, per_leg, values
from cpg_env.core.gaits import Gait, resolve_gait
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.metrics import DEFAULT_CONTACT_DEBOUNCE_S, LEGS, EpisodeTrace
from cpg_env.lab.rollout import DEFAULT_WARMUP_S, Agent, Recorder, RolloutExtras, agent_name


@dataclass(frozen=True)
class BenchmarkResult:
    """All episodes' rows, and the first seed's episode of each (agent, gait) for plots."""

    rows: list[dict[str, Any]]
    """One row per episode, as :attr:`EvaluationResult.rows`."""
    episodes: dict[tuple[str, str], tuple[EpisodeTrace, RolloutExtras]]
    """(agent name, gait) -> the first seed's (trace, extras)."""
    agents: tuple[str, ...]
    """Agent names in the order they were run."""
    gaits: tuple[str, ...]
    """Gaits in the order they were run."""


@dataclass(frozen=True)
class BenchmarkEpisode:
    """One episode of the benchmark: an agent on one gait and seed (a task of :func:`benchmark_episode`)."""

    agent: Agent
    env_kwargs: Mapping[str, Any]
    seed: int
    warmup_s: float
    contact_debounce_s: float
    keep_episode: bool
    """Send the (trace, extras) back too (the first seed of each (agent, gait), for plots)."""


def benchmark_episode(
    task: BenchmarkEpisode, recorder: Recorder | None = None
) -> tuple[dict[str, Any], tuple[EpisodeTrace, RolloutExtras] | None]:
    """The episode's :func:`cpg_env.lab.evaluation.evaluate` row, and its (trace, extras) if kept."""
    result = evaluate(
        task.agent,
        task.env_kwargs,
        1,
        [task.seed],
        warmup_s=task.warmup_s,
        contact_debounce_s=task.contact_debounce_s,
        recorder=recorder,
        keep_episodes=task.keep_episode,
    )
    return result.rows[0], (result.episodes[0] if task.keep_episode else None)


def run_benchmark(
    agents: Sequence[Agent],
    gaits: Sequence[str],
    seeds: Sequence[int],
    episode_s: float,
    *,
    warmup_s: float = DEFAULT_WARMUP_S,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
    env_kwargs: Mapping[str, Any] | None = None,
    recorder: Recorder | None = None,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
    executor: Executor | None = None,
) -> BenchmarkResult:
    """Evaluate each agent on each gait (at its tuned frequency) for ``episode_s`` per seed.

    Every (gait, agent, seed) episode is a task of ``executor`` (:mod:`cpg_env.batch.executor`; None:
    this process), each seeded by its own seed, so the rows are the same whatever runs them and
    come in (gait, agent, seed) order. The recorder sees the first seed of each (agent, gait),
    which keeps a Rerun file browsable; those episodes run in this process (a recorder does not
    travel). ``on_episode`` sees each row as it comes back.
    """
    names = [agent_name(a) for a in agents]
    if len(set(names)) != len(names):
        raise ValueError(f"agent names must be unique, got {names}")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("run_benchmark needs at least one seed")
    tasks = [
        BenchmarkEpisode(
            agent,
            dict(env_kwargs or {}) | {"gait": gait, "time_limit_s": float(episode_s)},
            seed,
            warmup_s,
            contact_debounce_s,
            keep_episode=seed == seeds[0],
        )
        for gait in gaits
        for agent in agents
        for seed in seeds
    ]
    executor = executor or SerialExecutor()
    results: list[Any] = [None] * len(tasks)
    recorded = {i for i, t in enumerate(tasks) if recorder is not None and t.keep_episode}
    for i in sorted(recorded):
        results[i] = benchmark_episode(tasks[i], recorder)
        if on_episode is not None:
            on_episode(results[i][0])
    away = [i for i in range(len(tasks)) if i not in recorded]
    for i, result in zip(away, executor.imap(benchmark_episode, [tasks[i] for i in away]), strict=True):
        results[i] = result
        if on_episode is not None:
            on_episode(result[0])
    rows = [row for row, _ in results]
    episodes = {
        (name, gait): results[(g * len(agents) + a) * len(seeds)][1]
        for g, gait in enumerate(gaits)
        for a, name in enumerate(names)
    }
    return BenchmarkResult(rows=rows, episodes=episodes, agents=tuple(names), gaits=tuple(gaits))


def _entrained_count(rows: Rows) -> str:
    if all("cycles" in row for row in rows) and np.all(np.isnan(values(rows, "cycles"))):
        return MISSING  # no CPG cycle to count footfalls on (direct hip targets): not scored, not 0
    return count("entrained")(rows)


BENCHMARK_COLUMNS: tuple[Column, ...] = (
    Column("speed (m/s)", mean_std("mean_speed_m_s", 3)),
    Column("turns", mean_std("heading_change_turns", 2)),
    Column("fell", count("fell")),
    Column("entrained", _entrained_count),
    Column("touchdowns/cycle LF/LH/RH/RF", per_leg("touchdowns_per_cycle", LEGS)),
    Column("locking", per_leg("locking", LEGS)),
    Column("lag err LH/RH/RF (cyc)", per_leg("lag_error", LEGS[1:])),
    Column("duty", per_leg("duty", LEGS)),
    Column("stride (Hz)", mean_std("stride_frequency_hz", 2)),
    Column("CoT", mean_std("cost_of_transport", 2)),
    Column(
        "roll/pitch RMS (rad)",
        lambda rows: f"{mean_std('roll_rms_rad', 3)(rows)} / {mean_std('pitch_rms_rad', 3)(rows)}",
    ),
    Column("Froude", mean_std("froude_number", 3)),
)
"""The benchmark table: each cell is mean ± std over seeds, per-leg cells are means over seeds,
and ``entrained`` counts the seeds whose every foot lands once per CPG cycle at the table's lag
(:func:`cpg_env.lab.metrics.footfall_fidelity`). The stride column is the contacts' own stride
frequency: beside the CPG's frequency, twice it means feet that step twice a cycle. ``turns`` is
how far the torso turned over the episode (+ to the left): a gait that circles runs without
covering x-distance, and its speed alone would read as marching in place."""


ACCEPT_MIN_ENTRAINED_FRACTION = 0.8
"""A gait counts as reproduced when it is entrained on at least this share of its seeds (4 of 5)."""
ACCEPT_SPEED_M_S = 0.3
"""The speed bar of the benchmark's acceptance: this fast over the whole episode, without a fall."""


def gait_kept(row: Mapping[str, Any], gait: str | Gait) -> bool:
    """Whether a scored episode (an :func:`cpg_env.lab.evaluation.evaluate` row) kept its gait: entrained, upright, and
    every duty at least the gait's ``min_duty`` (the walks': no flight phase)."""
    need = resolve_gait(gait).min_duty
    duties = [float(row[f"duty_{leg}"]) for leg in LEGS]
    return bool(row["entrained"]) and not row["fell"] and all(d >= need for d in duties)


def enough_seeds(count: int, seeds: int) -> bool:
    """Whether ``count`` of ``seeds`` episodes is the 80 % a reproduced gait needs (4 of 5)."""
    return count >= math.ceil(ACCEPT_MIN_ENTRAINED_FRACTION * seeds - 1e-9)


@dataclass(frozen=True)
class GaitAcceptance:
    """One (agent, gait)'s acceptance figures over its seeds."""

    agent: str
    gait: str
    seeds: int
    entrained: int
    """Seeds on which the gait is entrained (and, for a gait with a ``min_duty``, every duty meets it)."""
    fast: int
    """Entrained seeds that ran the whole episode at >= ACCEPT_SPEED_M_S without falling."""
    min_duty: float
    """The smallest per-leg duty (mean over seeds)."""

    @property
    def reproduced(self) -> bool:
        """Entrained on at least 80 % of the seeds."""
        return enough_seeds(self.entrained, self.seeds)

    @property
    def reproduced_fast(self) -> bool:
        """Reproduced, and fast on as many seeds as it needs to be reproduced."""
        return self.reproduced and enough_seeds(self.fast, self.seeds)


def gait_acceptance(rows: Sequence[Mapping[str, Any]]) -> list[GaitAcceptance]:
    """Per (agent, gait), in first-seen order, the acceptance figures of the benchmark rows."""
    out = []
    for (agent, gait), group in group_rows(rows, ("agent", "gait")).items():
        duties = np.array([[float(r[f"duty_{leg}"]) for leg in LEGS] for r in group])
        ok = [gait_kept(r, gait) for r in group]
        fast = sum(
            o and float(r["mean_speed_m_s"]) >= ACCEPT_SPEED_M_S for o, r in zip(ok, group, strict=True)
        )
        with np.errstate(invalid="ignore"):
            min_duty = float(np.nanmin(np.nanmean(duties, axis=0))) if np.isfinite(duties).any() else math.nan
        out.append(GaitAcceptance(agent, gait, len(group), sum(ok), fast, min_duty))
    return out


def acceptance_markdown(acceptance: Sequence[GaitAcceptance]) -> str:
    """Per agent: how many gaits are reproduced (entrained on >= 80 % of seeds) and how many of
    those are fast, with the gaits named."""
    lines = []
    for agent in dict.fromkeys(a.agent for a in acceptance):
        mine = [a for a in acceptance if a.agent == agent]
        reproduced = [a.gait for a in mine if a.reproduced]
        fast = [a.gait for a in mine if a.reproduced_fast]
        lines.append(
            f"- **{agent}**: {len(reproduced)} of {len(mine)} gaits entrained on >= 80 % of their seeds"
            f" ({', '.join(reproduced) or 'none'}); {len(fast)} of them at >= {ACCEPT_SPEED_M_S:g} m/s without a fall"
            f" ({', '.join(fast) or 'none'})."
        )
    return "\n".join(lines)


__all__ = [
    "ACCEPT_MIN_ENTRAINED_FRACTION",
    "ACCEPT_SPEED_M_S",
    "BENCHMARK_COLUMNS",
    "BenchmarkEpisode",
    "BenchmarkResult",
    "GaitAcceptance",
    "acceptance_markdown",
    "benchmark_episode",
    "enough_seeds",
    "gait_acceptance",
    "gait_kept",
    "run_benchmark",
]
