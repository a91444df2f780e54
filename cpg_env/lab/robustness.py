"""The robustness benchmark: each agent up a ladder of each perturbation, judged by its footfalls.

A ladder is one perturbation at rising strength: torso kicks (legged_gym's ``push_robots``),
slopes, rough ground, foot friction, body mass and control latency, each a setting of the env
(:mod:`cpg_env.core.perturbations`, :mod:`cpg_env.core.terrain`). Every rung runs each agent on
each gait over fresh seeds, and each episode gives a row: whether it fell, its speed, whether its
feet kept the gait's table (:func:`cpg_env.lab.footfalls.footfall_fidelity`), and, on the kick
ladder, how many CPG cycles the feet took to be entrained again after each kick
(:func:`cpg_env.lab.recovery.kick_recoveries`). :func:`robustness_summary` groups the rows by
rung, gait and agent, with the fall rate's 95 % Wilson interval.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cpg_env.batch.executor import Executor, SerialExecutor
from cpg_env.batch.tables import MISSING, Column, Rows, column, from_row, group_rows, markdown_table, values
from cpg_env.core.contacts import DEFAULT_CONTACT_DEBOUNCE_S
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.recovery import FIRST_KICK_S, KICK_EVERY_S, RECOVERED_WITHIN_CYCLES, kick_recoveries
from cpg_env.lab.rollout import DEFAULT_WARMUP_S, Agent, agent_name


@dataclass(frozen=True)
class Ladder:
    """One perturbation at rising strength: its rungs, the quick run's few, and the env settings
    of a rung (``settings(value)``; the nominal rung is the plain env)."""

    name: str
    unit: str
    rungs: tuple[float, ...]
    quick: tuple[float, ...]
    settings: Callable[[float], dict[str, Any]]
    nominal: float

    def env_kwargs(self, value: float) -> dict[str, Any]:
        """The env settings of the rung ``value`` (none at the nominal one: the plain env)."""
        return {} if value == self.nominal else self.settings(value)


def _kicks(size_m_s: float) -> dict[str, Any]:
    return {"pushes": {"interval_s": KICK_EVERY_S, "size_m_s": size_m_s, "first_s": FIRST_KICK_S}}


LADDERS: dict[str, Ladder] = {
    ladder.name: ladder
    for ladder in (
        Ladder("kick", "m/s", (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0), (0.5, 1.0), _kicks, 0.0),
        Ladder(
            "slope", "deg", (-10.0, -5.0, 0.0, 5.0, 10.0), (-5.0, 5.0),
            lambda v: {"terrain": {"kind": "slope", "slope_deg": v}}, 0.0,
        ),
        Ladder(
            "roughness", "m", (0.0, 0.01, 0.02, 0.03, 0.04), (0.02,),
            lambda v: {"terrain": {"kind": "rough", "roughness_m": v}}, 0.0,
        ),
        Ladder(
            "friction", "x", (0.3, 0.4, 0.6, 1.0, 1.5), (0.4,),
            lambda v: {"body": {"friction_scale": v}}, 1.0,
        ),
        Ladder(
            "mass", "x", (0.7, 0.85, 1.0, 1.15, 1.3), (0.7, 1.3),
            lambda v: {"body": {"mass_scale": v}}, 1.0,
        ),
        Ladder(
            "latency", "s", (0.0, 0.01, 0.02, 0.03, 0.04), (0.02,),
            lambda v: {"body": {"latency_s": v}}, 0.0,
        ),
    )
}  # fmt: skip
"""The ladders by name; the issue's ranges (kicks up to where everything falls, slopes +-10 deg,
roughness 0-4 cm, friction 0.3-1.5, mass +-30 %, latency 0-40 ms)."""


def ladder(name: str) -> Ladder:
    """The ladder ``name``, or a ValueError naming the valid ones."""
    if name not in LADDERS:
        raise ValueError(f"unknown ladder {name!r}; valid ladders are {list(LADDERS)}")
    return LADDERS[name]


@dataclass(frozen=True)
class RobustnessEpisode:
    """One episode of the benchmark (a task of :func:`robustness_episode`)."""

    agent: Agent
    ladder: str
    value: float
    gait: str
    seed: int
    episode_s: float
    warmup_s: float = DEFAULT_WARMUP_S
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S


def robustness_episode(task: RobustnessEpisode) -> dict[str, Any]:
    """The episode's row: its label, the evaluation's figures, and on the kick ladder the recovery."""
    rung = ladder(task.ladder)
    env_kwargs = rung.env_kwargs(task.value) | {"gait": task.gait, "time_limit_s": float(task.episode_s)}
    result = evaluate(
        task.agent,
        env_kwargs,
        1,
        [task.seed],
        warmup_s=task.warmup_s,
        contact_debounce_s=task.contact_debounce_s,
        keep_episodes=True,
    )
    row = dict(result.rows[0])
    trace, extras = result.episodes[0]
    label = {"ladder": task.ladder, "value": float(task.value), "agent": agent_name(task.agent)}
    kicks = {"kicks_scored": 0, "kicks_recovered": 0, "recovery_cycles_median": math.nan}
    # a direct policy runs no CPG: no cycles to count its recovery in (its falls still count)
    if task.ladder == "kick" and task.value > 0.0 and np.all(np.isfinite(trace.oscillator_phase_rad)):
        times = np.arange(FIRST_KICK_S, task.episode_s, KICK_EVERY_S).tolist()
        # the kicks the episode reached with a whole interval after them; one after which it fell,
        # or whose feet never found the table again before the next, is not recovered (nan)
        cycles = kick_recoveries(trace, extras, times, KICK_EVERY_S, task.episode_s, task.contact_debounce_s)
        recovered = [c for c in cycles if math.isfinite(c) and c <= RECOVERED_WITHIN_CYCLES]
        finite = [c for c in cycles if math.isfinite(c)]
        kicks = {
            "kicks_scored": len(cycles),
            "kicks_recovered": len(recovered),
            "recovery_cycles_median": float(np.median(finite)) if finite else math.nan,
        }
    return label | row | kicks


def run_robustness(
    agents: Sequence[Agent],
    gaits: Sequence[str],
    ladders: Mapping[str, Sequence[float]],
    seeds: Sequence[int],
    episode_s: float,
    *,
    own_gait_agents: Mapping[str, Sequence[Agent]] | None = None,
    warmup_s: float = DEFAULT_WARMUP_S,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
    executor: Executor | None = None,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Every agent on every gait, every rung of every ladder, every seed: one row per episode, in
    (ladder, rung, gait, agent, seed) order, the same whatever runs them. ``own_gait_agents`` (gait
    -> agents) run on their own gait only, as a policy trained on it."""
    for name in ladders:
        ladder(name)
    if not seeds:
        raise ValueError("run_robustness needs at least one seed")
    if not (math.isfinite(episode_s) and episode_s > 0):
        raise ValueError(f"episode_s must be a finite time > 0 in s, got {episode_s!r}")
    tasks = [
        RobustnessEpisode(agent, name, float(value), gait, int(seed), episode_s, warmup_s, contact_debounce_s)
        for name, rungs in ladders.items()
        for value in rungs
        for gait in gaits
        for agent in [*agents, *(own_gait_agents or {}).get(gait, ())]
        for seed in seeds
    ]
    rows = []
    for row in (executor or SerialExecutor()).imap(robustness_episode, tasks):
        rows.append(row)
        if on_episode is not None:
            on_episode(row)
    return rows


def kicked_episodes(
    agents: Sequence[Agent], gait: str, size_m_s: float, seed: int, episode_s: float
) -> dict[str, tuple]:
    """Agent name -> one kicked episode's (trace, extras) on ``gait`` (the kick ladder's rung
    ``size_m_s``, seed ``seed``), for the footfall diagram of how each agent's feet take the kicks."""
    rung = ladder("kick").env_kwargs(size_m_s) | {"gait": gait, "time_limit_s": float(episode_s)}
    return {
        agent_name(agent): evaluate(agent, rung, 1, [seed], keep_episodes=True).episodes[0]
        for agent in agents
    }


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a rate k/n (95 % at z = 1.96); (nan, nan) for n = 0."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def robustness_summary(rows: Rows) -> list[dict[str, Any]]:
    """One row per (ladder, rung, gait, agent): episodes, falls with the fall rate's Wilson
    interval, mean speed, the share entrained, and the kicks recovered within
    :data:`RECOVERED_WITHIN_CYCLES` cycles."""
    out = []
    for (name, value, gait, agent), group in group_rows(rows, ("ladder", "value", "gait", "agent")).items():
        n, falls = len(group), int(np.sum(values(group, "fell")))
        low, high = wilson_interval(falls, n)
        scored, recovered = (
            int(np.sum(values(group, "kicks_scored"))),
            int(np.sum(values(group, "kicks_recovered"))),
        )
        medians = values(group, "recovery_cycles_median")
        out.append(
            {
                "ladder": name,
                "value": value,
                "gait": gait,
                "agent": agent,
                "episodes": n,
                "falls": falls,
                "fall_rate": falls / n,
                "fall_rate_low": low,
                "fall_rate_high": high,
                "speed_m_s": float(np.nanmean(values(group, "mean_speed_m_s"))),
                "entrained_share": float(np.nanmean(values(group, "entrained"))),
                "kicks_scored": scored,
                "kicks_recovered": recovered,
                "recovered_share": recovered / scored if scored else math.nan,
                "recovery_cycles_median": float(np.nanmedian(medians))
                if np.any(np.isfinite(medians))
                else math.nan,
            }
        )
    return out


def _fall_cell(row: Mapping[str, Any]) -> str:
    return (
        f"{row['falls']}/{row['episodes']} ({row['fall_rate']:.0%}, "
        f"{row['fall_rate_low']:.0%}–{row['fall_rate_high']:.0%})"
    )


def _recovery_cell(row: Mapping[str, Any]) -> str:
    if not row["kicks_scored"]:
        return MISSING
    median = row["recovery_cycles_median"]
    cycles = f", median {median:.0f} cycles" if math.isfinite(median) else ""
    return f"{row['kicks_recovered']}/{row['kicks_scored']} ({row['recovered_share']:.0%}{cycles})"


SUMMARY_COLUMNS: tuple[Column, ...] = (
    column("ladder", "ladder"),
    Column("rung", from_row(lambda r: f"{r['value']:g} {ladder(r['ladder']).unit}")),
    column("gait", "gait"),
    column("agent", "agent"),
    Column("falls (95 % interval)", from_row(_fall_cell)),
    column("speed (m/s)", "speed_m_s", 3),
    Column("entrained", from_row(lambda r: f"{r['entrained_share']:.0%}")),
    Column(f"kicks recovered in {RECOVERED_WITHIN_CYCLES:g} cycles", from_row(_recovery_cell)),
)


def robustness_markdown(summary: Rows) -> str:
    """The summary as a markdown table, one line per rung, gait and agent."""
    return markdown_table(summary, SUMMARY_COLUMNS)


def breaking_kick(summary: Rows, gait: str, agent: str, fall_rate: float = 0.5) -> float:
    """The smallest kick at which ``agent`` falls on at least ``fall_rate`` of ``gait``'s episodes
    (nan if none does): where the issue compares agents."""
    kicks = sorted(
        r["value"] for r in summary
        if r["ladder"] == "kick" and r["gait"] == gait and r["agent"] == agent and r["fall_rate"] >= fall_rate
    )  # fmt: skip
    return kicks[0] if kicks else math.nan


__all__ = [
    "FIRST_KICK_S",
    "KICK_EVERY_S",
    "LADDERS",
    "RECOVERED_WITHIN_CYCLES",
    "SUMMARY_COLUMNS",
    "Ladder",
    "RobustnessEpisode",
    "breaking_kick",
    "kicked_episodes",
    "ladder",
    "robustness_episode",
    "robustness_markdown",
    "robustness_summary",
    "run_robustness",
    "wilson_interval",
]
