"""Kicked episodes: an agent kicked sideways every few seconds, scored for falls and for how many
cycles its feet take to be entrained on the gait table again after each kick.

The kicks are the env's own (:class:`cpg_env.core.perturbations.PushSettings`): a schedule of
world-y velocity changes, left and right by turns, as the issue's measurement of the open loop
("kicking the torso's world velocity sideways every 3 s from t = 4 s").
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cpg_env.batch.tables import Column, count, markdown_table, mean_std, values
from cpg_env.core.gaits import LEGS
from cpg_env.lab.footfalls import cycles_until_entrained
from cpg_env.lab.metrics import DEFAULT_CONTACT_DEBOUNCE_S, debounce_samples
from cpg_env.lab.rollout import Agent, agent_name, make_env, rollout

RECOVERED_WITHIN_CYCLES = 2
"""A kick counts as recovered from when the feet are entrained again within this many cycles."""
RECOVERY_WINDOW_CYCLES = 2
"""Cycles of the window that must be entrained (:func:`cycles_until_entrained`): two, so that
between kicks 3 s apart a 1 Hz gait has room for the window to slide."""


def sideways_kicks(size_m_s: float, first_s: float, every_s: float, episode_s: float) -> dict[str, Any]:
    """The pushes setting of kicks of ``size_m_s`` along world y, left then right, from ``first_s``
    every ``every_s`` seconds before ``episode_s``."""
    times = np.arange(first_s, episode_s - 1e-9, every_s)
    side = [1.0 if k % 2 == 0 else -1.0 for k in range(len(times))]
    return {
        "kicks": [
            {"time_s": float(t), "dv_xy_m_s": [0.0, s * size_m_s]} for t, s in zip(times, side, strict=True)
        ]
    }


def push_episode(
    agent: Agent,
    gait: str,
    size_m_s: float,
    seed: int,
    *,
    first_s: float = 4.0,
    every_s: float = 3.0,
    episode_s: float = 20.0,
    env_kwargs: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """One kicked episode's row: whether and when it fell, and the cycles until the feet are
    entrained again after each kick followed by ``every_s`` of episode (nan: not before the next
    kick, or it fell first).

    A ``size_m_s`` of 0 gives no kicks, and its cycles are counted from the kicks' times all the
    same: the control, how often the feet count as entrained within so many cycles unkicked."""
    schedule = sideways_kicks(size_m_s, first_s, every_s, episode_s)
    pushes = schedule if size_m_s > 0 else None
    kwargs = dict(env_kwargs or {}) | {"gait": gait, "time_limit_s": episode_s, "pushes": pushes}
    env = make_env(agent, kwargs)
    trace, extras = rollout(env, agent, seed)
    env.close()
    k = debounce_samples(extras.control_dt_s, DEFAULT_CONTACT_DEBOUNCE_S)
    table = [extras.gait_table[leg] for leg in LEGS]
    end_s = float(trace.t_s[-1])
    kick_times = [kick["time_s"] for kick in schedule["kicks"]]
    recoveries = []
    for i, start in enumerate(kick_times):
        if start >= end_s:
            break
        until = kick_times[i + 1] if i + 1 < len(kick_times) else episode_s
        if until - start < every_s - 1e-9:
            break  # a last kick too near the episode's end leaves no room to re-entrain
        if trace.fell and until > end_s:
            recoveries.append(math.nan)  # it fell before the next kick
            continue
        recoveries.append(
            cycles_until_entrained(
                trace.t_s, trace.contacts, trace.oscillator_phase_rad, table, start, min(until, end_s),
                window_cycles=RECOVERY_WINDOW_CYCLES, debounce_samples=k,
            )
        )  # fmt: skip
    recovered = [c <= RECOVERED_WITHIN_CYCLES for c in recoveries if not math.isnan(c)]
    return {
        "agent": agent_name(agent),
        "gait": gait,
        "kick_m_s": size_m_s,
        "seed": seed,
        "fell": bool(trace.fell),
        "fall_time_s": end_s if trace.fell else math.nan,
        "termination_reason": extras.termination_reason,
        "kicks_given": len(recoveries),
        "kicks_recovered": int(sum(recovered)),
        "recovery_cycles": recoveries,
        "mean_speed_m_s": float((trace.x_m[-1] - trace.x_m[0]) / max(end_s, 1e-9)),
    }


def push_rows(
    agent: Agent,
    gaits: Sequence[str],
    sizes_m_s: Sequence[float],
    seeds: Sequence[int],
    **episode: Any,
) -> list[dict[str, Any]]:
    """:func:`push_episode` for every gait, kick size and seed, in that order."""
    return [
        push_episode(agent, gait, size, seed, **episode)
        for gait in gaits
        for size in sizes_m_s
        for seed in seeds
    ]


def _recovered(rows: Sequence[Mapping[str, Any]]) -> str:
    given = int(np.sum(values(rows, "kicks_given")))
    return f"{int(np.sum(values(rows, 'kicks_recovered')))}/{given}" if given else "–"


def _median_cycles(rows: Sequence[Mapping[str, Any]]) -> str:
    cycles = np.array([c for row in rows for c in row["recovery_cycles"]], dtype=float)
    if cycles.size == 0:
        return "–"
    never = int(np.sum(np.isnan(cycles)))
    shown = f"{np.median(cycles[~np.isnan(cycles)]):.0f}" if never < cycles.size else "–"
    return f"{shown} (never: {never})" if never else shown


PUSH_COLUMNS: tuple[Column, ...] = (
    Column("fell", count("fell")),
    Column("fall time (s)", mean_std("fall_time_s", 1)),
    Column(f"kicks re-entrained within {RECOVERED_WITHIN_CYCLES} cycles", _recovered),
    Column("median cycles to re-entrain", _median_cycles),
    Column("mean speed to the end or the fall (m/s)", mean_std("mean_speed_m_s", 3)),
)
"""One line per (agent, gait, kick size), over the seeds; kicks are counted from every kick the
robot stood through to the next one (at kick size 0, the times kicks would have come)."""


def push_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows as a markdown table, one line per agent, gait and kick size."""
    return markdown_table(rows, PUSH_COLUMNS, group_keys=("agent", "gait", "kick_m_s"))


__all__ = [
    "PUSH_COLUMNS",
    "RECOVERED_WITHIN_CYCLES",
    "push_episode",
    "push_markdown",
    "push_rows",
    "sideways_kicks",
]
