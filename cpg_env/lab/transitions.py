"""Gait transitions: how each generator goes through a scheduled gait switch.

A :class:`TransitionPlan` is one episode that starts in one gait and switches at set times; each
agent runs it through :func:`cpg_env.lab.rollout.rollout`, and :func:`switch_report` measures every
switch: the hip-target jump at it against the ordinary steps, falls, speed before and after, and
the CPG cycles until the feet are entrained on the new gait. The tables are
:func:`cpg_env.batch.tables.markdown_table` column tuples.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cpg_env.batch.executor import Executor, SerialExecutor
from cpg_env.batch.tables import MISSING, CellFormat, Column, column, from_row, group_rows, markdown_table
from cpg_env.core.env import ScheduleEntry, check_frequency, parse_schedule
from cpg_env.core.gaits import resolve_gait
from cpg_env.core.mapping import load_mapping_table
from cpg_env.lab.metrics import (
    DEFAULT_CONTACT_DEBOUNCE_S,
    EpisodeTrace,
    cycles_until_entrained,
    debounce_samples,
)
from cpg_env.lab.rollout import Agent, Recorder, RolloutExtras, agent_name, make_env, rollout

SEGMENT_S = 7.0
"""Seconds per gait of the shipped plans: 13 to 21 cycles at the tuned frequencies, room for a ramp
and for the 3-cycle windows that count the cycles until the feet are entrained."""


@dataclass(frozen=True)
class TransitionPlan:
    """An episode that starts in one gait and switches at set times.

    The default is the issue's walk -> trot -> gallop, by gait names alone: each gait runs at its
    own tuned mapping and frequency (cpg_env/configs/mapping.yaml), which the env switches with the
    gait. An entry's ``frequency_hz`` (and ``start_frequency_hz``) overrides the tuned one.
    """

    start_gait: str = "walk_lateral"
    start_frequency_hz: float | None = None
    """None: the start gait's tuned frequency."""
    switches: tuple[ScheduleEntry, ...] = parse_schedule(
        [{"time_s": SEGMENT_S, "gait": "trot"}, {"time_s": 2 * SEGMENT_S, "gait": "transverse_gallop"}]
    )
    """The env's own schedule entries (:func:`cpg_env.core.env.parse_schedule` builds them from dicts);
    each must name a gait."""
    duration_s: float = 3 * SEGMENT_S

    def __post_init__(self) -> None:
        resolve_gait(self.start_gait)
        if self.start_frequency_hz is not None:
            check_frequency(self.start_frequency_hz)
        unnamed = [s for s in self.switches if not isinstance(s, ScheduleEntry) or s.gait is None]
        if unnamed:
            raise ValueError(
                f"a TransitionPlan's switches must be ScheduleEntry values that name a gait, got {unnamed!r}"
            )
        last = self.switches[-1].time_s if self.switches else 0.0
        if not (math.isfinite(self.duration_s) and self.duration_s > last):
            raise ValueError(
                f"TransitionPlan.duration_s must be finite and after the last switch ({last:g} s), "
                f"got {self.duration_s!r}"
            )

    def reset_options(self) -> dict[str, Any]:
        """The env's ``reset(options=...)`` for this plan (a frequency only where one is given)."""
        schedule = [
            {"time_s": s.time_s, "gait": s.gait.name}
            | ({} if s.frequency_hz is None else {"frequency_hz": s.frequency_hz})
            for s in self.switches
        ]
        options: dict[str, Any] = {"gait": self.start_gait, "schedule": schedule}
        if self.start_frequency_hz is not None:
            options["frequency_hz"] = self.start_frequency_hz
        return options

    def frequencies_hz(self) -> list[float]:
        """The frequency of each segment (the start, then after each switch): the one given, else
        the gait's tuned one (:meth:`TunedMappings.settings_for`, as the env picks it when its own
        ``frequency_hz`` setting is None)."""
        tuned = load_mapping_table()
        gaits = [resolve_gait(self.start_gait), *(s.gait for s in self.switches)]
        given = [self.start_frequency_hz, *(s.frequency_hz for s in self.switches)]
        return [tuned.settings_for(gait, None, hz)[1] for gait, hz in zip(gaits, given, strict=True)]

    def label(self) -> str:
        """``walk_lateral 1.17 Hz → trot 1.82 Hz at 7 s → ...``."""
        hz = self.frequencies_hz()
        parts = [f"{self.start_gait} {hz[0]:.3g} Hz"]
        parts += [
            f"{s.gait.name} {f:.3g} Hz at {s.time_s:g} s" for s, f in zip(self.switches, hz[1:], strict=True)
        ]
        return " → ".join(parts)


WALK_TROT_GALLOP = TransitionPlan()
"""walk_lateral → trot at 7 s → transverse_gallop at 14 s, 21 s, gait names alone."""
TROT_PACE_BOUND = TransitionPlan(
    start_gait="trot",
    switches=parse_schedule(
        [{"time_s": SEGMENT_S, "gait": "pace"}, {"time_s": 2 * SEGMENT_S, "gait": "bound"}]
    ),
)
"""trot → pace at 7 s → bound at 14 s, 21 s, gait names alone."""
SHIPPED_PLANS: dict[str, TransitionPlan] = {
    "walk_trot_gallop": WALK_TROT_GALLOP,
    "trot_pace_bound": TROT_PACE_BOUND,
}
"""The issue's two schedules, by name."""


@dataclass(frozen=True)
class TransitionResult:
    """Per agent and switch, how smoothly and safely the switch went; and the raw episodes."""

    rows: list[dict[str, Any]]
    """One row per (agent, switch); see :func:`transition_comparison`."""
    episodes: dict[str, tuple[EpisodeTrace, RolloutExtras]]
    """Agent name -> its episode."""
    plan: TransitionPlan


def hip_target_steps(hip_targets_rad: np.ndarray) -> np.ndarray:
    """(N-1,) largest |change| of any hip target between consecutive samples."""
    return np.abs(np.diff(np.asarray(hip_targets_rad, dtype=float), axis=0)).max(axis=1)


def _mean_speed(trace: EpisodeTrace, t0_s: float, t1_s: float) -> float:
    """Mean forward speed over [t0, t1] from positions, nan if the episode does not cover it."""
    t = trace.t_s
    if t0_s < t[0] - 1e-9 or t1_s > t[-1] + 1e-9:
        return math.nan
    x0, x1 = np.interp([t0_s, t1_s], t, trace.x_m)
    return float((x1 - x0) / (t1_s - t0_s))


def switch_report(
    trace: EpisodeTrace,
    extras: RolloutExtras,
    plan: TransitionPlan,
    switch_window_s: float = 0.2,
    speed_window_s: float = 1.0,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
) -> list[dict[str, Any]]:
    """One row per switch: the largest hip-target step just after it vs elsewhere, falls, speeds,
    and the CPG cycles after it until the feet are entrained on the new gait
    (:func:`cpg_env.lab.metrics.cycles_until_entrained`, nan if not before the next switch).

    A control step belongs to a switch's window if it ends in (time_s, time_s + switch_window_s];
    "ordinary" steps are all the others. The steps are in rad per control step.
    """
    steps = hip_target_steps(extras.hip_targets_rad)
    step_end_s = trace.t_s[1:]
    in_any = np.zeros(steps.shape, dtype=bool)
    windows = []
    for switch in plan.switches:
        mask = (step_end_s > switch.time_s + 1e-9) & (step_end_s <= switch.time_s + switch_window_s + 1e-9)
        windows.append(mask)
        in_any |= mask
    ordinary = float(steps[~in_any].max()) if np.any(~in_any) else math.nan
    fell_at_s = float(trace.t_s[-1]) if trace.fell else math.nan

    rows = []
    hz = plan.frequencies_hz()
    prev_gait, prev_hz, earlier = plan.start_gait, hz[0], 0.0
    debounce = debounce_samples(extras.control_dt_s, contact_debounce_s)
    for i, (switch, mask) in enumerate(zip(plan.switches, windows, strict=True)):
        to_hz = hz[i + 1]
        reached = bool(trace.t_s[-1] >= switch.time_s - 1e-9)
        jump = float(steps[mask].max()) if np.any(mask) else math.nan
        later = plan.switches[i + 1].time_s if i + 1 < len(plan.switches) else plan.duration_s
        rows.append(
            {
                "switch": i + 1,
                "time_s": switch.time_s,
                "next_time_s": later,
                "from": f"{prev_gait} {prev_hz:.3g} Hz",
                "to": f"{switch.gait.name} {to_hz:.3g} Hz",
                "max_hip_step_at_switch_rad": jump,
                "max_hip_step_ordinary_rad": ordinary,
                "jump_ratio": jump / ordinary if ordinary > 0 else math.nan,
                "reached": reached,
                "fell": bool(trace.fell),
                "fell_at_s": fell_at_s,
                "speed_before_m_s": _mean_speed(trace, switch.time_s - speed_window_s, switch.time_s),
                "speed_after_m_s": _mean_speed(trace, switch.time_s, switch.time_s + speed_window_s),
                "segment_speed_before_m_s": _mean_speed(trace, earlier, switch.time_s),
                "segment_speed_after_m_s": _mean_speed(trace, switch.time_s, later),
                "cycles_to_entrain": cycles_until_entrained(
                    trace.t_s,
                    trace.contacts,
                    trace.oscillator_phase_rad,
                    switch.gait.phases,
                    switch.time_s,
                    min(later, float(trace.t_s[-1])),
                    debounce_samples=debounce,
                ),
            }
        )
        prev_gait, prev_hz, earlier = switch.gait.name, to_hz, switch.time_s
    return rows


def transition_comparison(
    agents: Sequence[Agent],
    plan: TransitionPlan | None = None,
    seed: int = 0,
    *,
    switch_window_s: float = 0.2,
    speed_window_s: float = 1.0,
    env_kwargs: Mapping[str, Any] | None = None,
    recorder: Recorder | None = None,
) -> TransitionResult:
    """Run the same gait schedule with each agent (e.g. the sine and CPG baselines) and compare.

    A sine table jumps to the new phases at once, so its hip targets step at a switch; the CPG's
    phase chains carry on and move to the new lags on their own dynamics.
    """
    plan = plan or TransitionPlan()
    rows: list[dict[str, Any]] = []
    episodes: dict[str, tuple[EpisodeTrace, RolloutExtras]] = {}
    for agent in agents:
        name = agent_name(agent)
        kwargs = dict(env_kwargs or {}) | {"gait": plan.start_gait, "time_limit_s": plan.duration_s}
        env = make_env(agent, kwargs)
        try:
            trace, extras = rollout(
                env, agent, seed, plan.reset_options(), recorder, label=f"transitions/{name}/seed{seed}"
            )
        finally:
            env.close()
        episodes[name] = (trace, extras)
        for row in switch_report(trace, extras, plan, switch_window_s, speed_window_s):
            rows.append({"agent": name, "generator": extras.generator, "seed": seed} | row)
    return TransitionResult(rows=rows, episodes=episodes, plan=plan)


def _seed_transitions(
    task: tuple[Sequence[Agent], TransitionPlan | None, int, bool, dict[str, Any]],
) -> TransitionResult:
    """One seed of :func:`transitions_over_seeds` (a task: agents, plan, seed, keep episodes, kwargs)."""
    agents, plan, seed, keep, kwargs = task
    result = transition_comparison(agents, plan, seed, **kwargs)
    return result if keep else replace(result, episodes={})


def transitions_over_seeds(
    agents: Sequence[Agent],
    plan: TransitionPlan | None = None,
    seeds: Sequence[int] = (0,),
    *,
    executor: Executor | None = None,
    **kwargs: Any,
) -> tuple[list[dict[str, Any]], TransitionResult]:
    """:func:`transition_comparison` on each seed: all rows, and the first seed's result (for plots).

    One episode per agent says little: a switch can tip a gait over on one seed and not the next.
    Each seed is a task of ``executor`` (:mod:`cpg_env.batch.executor`; None: this process), so the rows
    are the same whatever runs them; with a ``recorder`` (it does not travel) all run here.
    """
    if not seeds:
        raise ValueError("transitions_over_seeds needs at least one seed")
    if executor is None or kwargs.get("recorder") is not None:
        executor = SerialExecutor()
    tasks = [(agents, plan, int(seed), i == 0, kwargs) for i, seed in enumerate(seeds)]
    results = executor.map(_seed_transitions, tasks)
    return [row for result in results for row in result.rows], results[0]


ENTRAINED_WITHIN_CYCLES = 3
"""The issue's bound on a switch: the feet entrained on the new gait within this many CPG cycles."""


def transitions_summary(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (agent, switch), over seeds: mean largest steps, falls, speeds, and the cycles until the
    feet are entrained (a switch is its from, to and number, so that two plans' rows stay apart)."""
    summary = []
    for (agent, _, _, switch), group in group_rows(rows, ("agent", "from", "to", "switch")).items():

        def group_mean_std(key: str, group: list[Mapping[str, Any]] = group) -> tuple[float, float]:
            values = np.array([float(r[key]) for r in group])
            values = values[np.isfinite(values)]
            return (float(values.mean()), float(values.std())) if values.size else (math.nan, math.nan)

        # a fall counts against the switch it follows: after this switch, before the next one
        fell_here = [
            bool(r["fell"]) and r["fell_at_s"] > r["time_s"] and r["fell_at_s"] <= r["next_time_s"]
            for r in group
        ]
        summary.append(
            {
                "agent": agent,
                "switch": switch,
                "from": group[0]["from"],
                "to": group[0]["to"],
                "time_s": group[0]["time_s"],
                "episodes": len(group),
                "reached": sum(bool(r["reached"]) for r in group),
                "fell_after": sum(fell_here),
                "max_hip_step_at_switch_rad": group_mean_std("max_hip_step_at_switch_rad"),
                "max_hip_step_ordinary_rad": group_mean_std("max_hip_step_ordinary_rad"),
                "speed_before_m_s": group_mean_std("speed_before_m_s"),
                "speed_after_m_s": group_mean_std("speed_after_m_s"),
                "entrained_after": sum(math.isfinite(float(r["cycles_to_entrain"])) for r in group),
                "entrained_within": sum(
                    float(r["cycles_to_entrain"]) <= ENTRAINED_WITHIN_CYCLES for r in group
                ),
                "cycles_to_entrain": group_mean_std("cycles_to_entrain"),
                "segment_speed_before_m_s": group_mean_std("segment_speed_before_m_s"),
                "segment_speed_after_m_s": group_mean_std("segment_speed_after_m_s"),
            }
        )
    return summary


def _mean_std_pair(key: str) -> CellFormat:
    """Formats a summary's (mean, std) pair as ``mean ± std``."""

    def fmt(row: Mapping[str, Any]) -> str:
        mean, std = row[key]
        return MISSING if math.isnan(mean) else f"{mean:.3f} ± {std:.3f}"

    return from_row(fmt)


TRANSITION_SUMMARY_COLUMNS: tuple[Column, ...] = (
    column("agent", "agent"),
    column("switch", "switch"),
    Column("from → to", from_row(lambda s: f"{s['from']} → {s['to']} at {s['time_s']:g} s")),
    Column("max hip step at switch (rad)", _mean_std_pair("max_hip_step_at_switch_rad")),
    Column("max ordinary step (rad)", _mean_std_pair("max_hip_step_ordinary_rad")),
    Column("falls after the switch", from_row(lambda s: f"{s['fell_after']}/{s['reached']}")),
    Column("speed 1 s before (m/s)", _mean_std_pair("speed_before_m_s")),
    Column("speed 1 s after (m/s)", _mean_std_pair("speed_after_m_s")),
    Column("entrained before the next switch", from_row(lambda s: f"{s['entrained_after']}/{s['reached']}")),
    Column(
        f"entrained within {ENTRAINED_WITHIN_CYCLES} cycles",
        from_row(lambda s: f"{s['entrained_within']}/{s['reached']}"),
    ),
    Column("cycles until entrained", _mean_std_pair("cycles_to_entrain")),
    Column("speed, segment before (m/s)", _mean_std_pair("segment_speed_before_m_s")),
    Column("speed, segment after (m/s)", _mean_std_pair("segment_speed_after_m_s")),
)
"""The :func:`transitions_summary` table: one line per agent and switch, cells mean ± std over seeds."""


def transitions_summary_markdown(summary: Sequence[Mapping[str, Any]]) -> str:
    """:func:`transitions_summary` as a markdown table (cells mean ± std over seeds)."""
    return markdown_table(summary, TRANSITION_SUMMARY_COLUMNS)


TRANSITION_COLUMNS: tuple[Column, ...] = (
    column("agent", "agent"),
    column("switch", "switch"),
    column("t (s)", "time_s"),
    column("from", "from"),
    column("to", "to"),
    column("max hip step at switch (rad)", "max_hip_step_at_switch_rad"),
    column("max ordinary step (rad)", "max_hip_step_ordinary_rad"),
    column("ratio", "jump_ratio"),
    column("fell", "fell"),
    column("fell at (s)", "fell_at_s"),
    column("speed 1 s before (m/s)", "speed_before_m_s"),
    column("speed 1 s after (m/s)", "speed_after_m_s"),
    column("cycles until entrained", "cycles_to_entrain"),
    column("speed, segment before (m/s)", "segment_speed_before_m_s"),
    column("speed, segment after (m/s)", "segment_speed_after_m_s"),
)
"""The :func:`transition_comparison` table: one line per row (agent, seed and switch)."""


def transitions_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The transition comparison as a markdown table, one line per agent and switch."""
    return markdown_table(rows, TRANSITION_COLUMNS)


__all__ = [
    "ENTRAINED_WITHIN_CYCLES",
    "SEGMENT_S",
    "SHIPPED_PLANS",
    "TRANSITION_COLUMNS",
    "TRANSITION_SUMMARY_COLUMNS",
    "TROT_PACE_BOUND",
    "WALK_TROT_GALLOP",
    "TransitionPlan",
    "TransitionResult",
    "hip_target_steps",
    "switch_report",
    "transition_comparison",
    "transitions_markdown",
    "transitions_over_seeds",
    "transitions_summary",
    "transitions_summary_markdown",
]
