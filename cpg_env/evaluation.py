"""Run agents in CPGQuad-v0 and score them: rollouts, evaluations, the gait benchmark, transitions.

Every agent is anything with SB3's ``predict(obs, state, episode_start, deterministic)``: the
baselines in :mod:`agents.baselines` and trained PPO policies alike. An agent may carry
``env_kwargs`` (the generator and action mode it only makes sense with), merged into the env's.

One control step gives one sample. Each episode's trace starts with the reset state at t = 0, so
distances are measured from where the robot stood and the hip targets include the first step.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from cpg_env import ENV_ID
from cpg_env.env import ScheduleEntry, parse_schedule
from cpg_env.gait_keeping import footfall_score_trace
from cpg_env.gaits import gait_min_duty
from cpg_env.metrics import (
    DEFAULT_CONTACT_DEBOUNCE_S,
    LEGS,
    EpisodeTrace,
    cycles_until_entrained,
    debounce_contacts,
    debounce_samples,
    episode_metrics,
    summarize,
)
from cpg_env.robot import LEG_LENGTH_M

DEFAULT_WARMUP_S = 2.0
"""Start-up time left out of the gait statistics (duty, stride, phases)."""


def default_warmup_s(episode_s: float) -> float:
    """The start-up time left out of an episode's gait statistics: ``DEFAULT_WARMUP_S``, or a
    quarter of a shorter episode (so that three quarters are always scored)."""
    return min(DEFAULT_WARMUP_S, episode_s / 4)


AGENT_FIXED_KEYS: tuple[str, ...] = ("generator", "action_mode")
"""Env settings an agent's ``env_kwargs`` pins: the caller may repeat them but not change them."""
LABEL_KEYS: tuple[str, ...] = ("agent", "gait", "generator", "seed", "termination_reason")
"""The non-numeric (or identifying) columns of a result row."""


class Agent(Protocol):
    """What evaluation needs from an agent: SB3's predict."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The action for an observation, and the (recurrent) state to pass back next time."""


class Recorder(Protocol):
    """A hook that sees every control step of a rollout (e.g. a Rerun logger or a frame grabber)."""

    def begin_episode(
        self, env: gym.Env, observation: np.ndarray, info: Mapping[str, Any], label: str
    ) -> None:
        """Called after reset, with the unwrapped env."""

    def record_step(
        self,
        env: gym.Env,
        observation: np.ndarray,
        action: np.ndarray,
        reward: float,
        info: Mapping[str, Any],
    ) -> None:
        """Called after every env.step, including the last."""

    def end_episode(self, env: gym.Env) -> None:
        """Called once the episode has ended."""


@dataclass(frozen=True)
class RolloutExtras:
    """What a rollout records besides the :class:`EpisodeTrace` that metrics consume."""

    hip_targets_rad: np.ndarray
    """(N, 4) hip servo targets (LEGS order) at each sample, the last substep's of each step."""
    x_velocity_m_s: np.ndarray
    """(N,) forward speed over the control step ending at each sample (0 at reset)."""
    gait_per_sample: tuple[str, ...]
    """The generator's gait name at each sample (changes when a schedule switches gait)."""
    episode_reward: float
    """Sum of the rewards over the episode."""
    gait: str
    """The gait the episode started in."""
    gait_table: dict[str, float]
    """That gait's target phase table, leg -> phase after LF in cycles."""
    frequency_hz: float
    """The frequency the episode started at."""
    generator: str
    """The env's rhythm generator ("cpg" or "sine")."""
    termination_reason: str | None
    """Why the env terminated the episode, or None if it ran to its time limit."""
    control_dt_s: float
    """Time between samples."""


# ---------------------------------------------------------------------------------------------
# One episode
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NamedAgent:
    """Any SB3-shaped policy (e.g. a trained PPO) with a name and the env settings it needs."""

    policy: Agent
    name: str
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    """Settings the policy was trained with; generator and action_mode are pinned, others default."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The wrapped policy's action."""
        return self.policy.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )


def agent_name(agent: Agent) -> str:
    """An agent's ``name`` attribute, else its class name."""
    return str(getattr(agent, "name", type(agent).__name__))


def merged_env_kwargs(agent: Agent, env_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The agent's ``env_kwargs`` overlaid with the caller's, refusing to change a pinned setting."""
    pinned = dict(getattr(agent, "env_kwargs", None) or {})
    caller = dict(env_kwargs or {})
    for key in AGENT_FIXED_KEYS:
        if key in pinned and key in caller and caller[key] != pinned[key]:
            raise ValueError(
                f"{agent_name(agent)} needs {key}={pinned[key]!r} but env_kwargs asks for {caller[key]!r}"
            )
    return pinned | caller


def make_env(agent: Agent, env_kwargs: Mapping[str, Any] | None = None) -> gym.Env:
    """``gym.make("CPGQuad-v0")`` with the agent's and the caller's settings."""
    # The passive checker is for env development (tests/test_env.py runs it); here it would only
    # repeat its warnings once per episode batch.
    return gym.make(ENV_ID, disable_env_checker=True, **merged_env_kwargs(agent, env_kwargs))


def rollout(
    env: gym.Env,
    agent: Agent,
    seed: int,
    options: Mapping[str, Any] | None = None,
    recorder: Recorder | None = None,
    label: str | None = None,
) -> tuple[EpisodeTrace, RolloutExtras]:
    """Run one episode to its end (the env truncates itself) and record every control step.

    ``label`` names the episode for the recorder; by default ``"<agent>/<gait>/seed<seed>"``.
    """
    base = env.unwrapped
    robot = base.robot
    obs, info = env.reset(seed=int(seed), options=dict(options) if options else None)
    if recorder is not None:
        recorder.begin_episode(base, obs, info, label or f"{agent_name(agent)}/{info['gait']}/seed{seed}")

    start_gait, start_table = str(info["gait"]), dict(info["gait_table"])
    start_frequency_hz = float(info["frequency_hz"])
    # The reset sample: no work done yet and nothing moved over a previous step.
    t_s, x_m, y_m, power_w, speed = [0.0], [info["x_position"]], [info["y_position"]], [0.0], [0.0]
    contacts, hips, gaits = [info["foot_contacts"]], [info["hip_targets"]], [start_gait]
    phases = [info["oscillator_phase"]]
    rpy = [robot.roll_pitch_yaw()[:2]]
    episode_reward, fell, reason = 0.0, False, None

    state, episode_start = None, np.ones(1, dtype=bool)
    while True:
        action, state = agent.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        episode_reward += float(reward)
        if recorder is not None:
            recorder.record_step(base, obs, np.asarray(action), float(reward), info)
        reason = info.get("termination_reason")
        if reason == "non_finite":
            # The env reset its physics to stand; this step's pose is not the robot's.
            fell = True
            break
        t_s.append(float(info["t_s"]))
        x_m.append(float(info["x_position"]))
        y_m.append(float(info["y_position"]))
        power_w.append(float(info["mechanical_power_w"]))
        speed.append(float(info["x_velocity"]))
        contacts.append(info["foot_contacts"])
        phases.append(info["oscillator_phase"])
        hips.append(info["hip_targets"])
        gaits.append(str(info["gait"]))
        rpy.append(robot.roll_pitch_yaw()[:2])
        fell = fell or bool(info.get("fallen", False))
        if terminated or truncated:
            fell = fell or bool(terminated)
            break
    if recorder is not None:
        recorder.end_episode(base)

    rp = np.asarray(rpy, dtype=float)
    trace = EpisodeTrace(
        t_s=np.asarray(t_s),
        x_m=np.asarray(x_m),
        y_m=np.asarray(y_m),
        power_w=np.asarray(power_w),
        contacts=np.asarray(contacts, dtype=bool),
        roll_rad=rp[:, 0],
        pitch_rad=rp[:, 1],
        oscillator_phase_rad=np.asarray(phases, dtype=float),
        fell=fell,
    )
    extras = RolloutExtras(
        hip_targets_rad=np.asarray(hips, dtype=float),
        x_velocity_m_s=np.asarray(speed),
        gait_per_sample=tuple(gaits),
        episode_reward=episode_reward,
        gait=start_gait,
        gait_table=start_table,
        frequency_hz=start_frequency_hz,
        generator=str(base.generator_kind),
        termination_reason=reason,
        control_dt_s=float(base.control_dt),
    )
    return trace, extras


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
    table = [extras.gait_table[leg] for leg in LEGS]
    scores = footfall_score_trace(
        trace.contacts,
        trace.oscillator_phase_rad,
        table,
        extras.control_dt_s,
        contact_debounce_s,
        gait_min_duty(extras.gait),
    )
    steady = trace.t_s[1:] >= trace.t_s[0] + warmup_s
    if not np.any(steady) or np.ptp(np.unwrap(trace.oscillator_phase_rad)) == 0:
        return math.nan  # no cycle to score on (direct hip targets run no CPG)
    return float(scores[steady].mean())


# ---------------------------------------------------------------------------------------------
# Many episodes
# ---------------------------------------------------------------------------------------------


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
                "generator": extras.generator,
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


# ---------------------------------------------------------------------------------------------
# The gait benchmark: every gait x every agent x seeds
# ---------------------------------------------------------------------------------------------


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
) -> BenchmarkResult:
    """Evaluate each agent on each gait (at its tuned frequency) for ``episode_s`` per seed.

    The recorder sees the first seed of each (agent, gait), which keeps a Rerun file browsable.
    """
    names = [agent_name(a) for a in agents]
    if len(set(names)) != len(names):
        raise ValueError(f"agent names must be unique, got {names}")
    seeds = [int(s) for s in seeds]
    rows: list[dict[str, Any]] = []
    episodes: dict[tuple[str, str], tuple[EpisodeTrace, RolloutExtras]] = {}
    for gait in gaits:
        for agent, name in zip(agents, names, strict=True):
            kwargs = dict(env_kwargs or {}) | {"gait": gait, "time_limit_s": float(episode_s)}
            result = evaluate(
                agent,
                kwargs,
                len(seeds),
                seeds,
                warmup_s=warmup_s,
                contact_debounce_s=contact_debounce_s,
                recorder=recorder,
                recorded_seeds=seeds[:1],
                keep_episodes=True,
                on_episode=on_episode,
            )
            rows.extend(result.rows)
            episodes[(name, gait)] = result.episodes[0]
    return BenchmarkResult(rows=rows, episodes=episodes, agents=tuple(names), gaits=tuple(gaits))


@dataclass(frozen=True)
class Column:
    """One column of a markdown results table: a header and how to format one group of rows."""

    header: str
    format: Callable[[Sequence[Mapping[str, Any]]], str]


def _values(rows: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    return np.array([float(row.get(key, math.nan)) for row in rows])


def mean_std(key: str, decimals: int = 2) -> Callable[[Sequence[Mapping[str, Any]]], str]:
    """Formats the group's mean ± std of ``key``; nan entries are skipped, inf is shown as inf."""

    def fmt(rows: Sequence[Mapping[str, Any]]) -> str:
        values = _values(rows, key)
        values = values[~np.isnan(values)]
        if values.size == 0:
            return "–"
        if not np.all(np.isfinite(values)):
            # CoT is inf when the robot went nowhere or backwards: say how often, not a fake mean.
            n_inf = int(np.sum(~np.isfinite(values)))
            finite = values[np.isfinite(values)]
            shown = f"{finite.mean():.{decimals}f}, " if finite.size else ""
            return f"{shown}inf ×{n_inf}"
        if values.size == 1:
            return f"{values[0]:.{decimals}f}"
        return f"{values.mean():.{decimals}f} ± {values.std():.{decimals}f}"

    return fmt


def _fell_count(rows: Sequence[Mapping[str, Any]]) -> str:
    return f"{round(_values(rows, 'fell').sum())}/{len(rows)}"


def _per_leg(
    prefix: str, decimals: int = 2, legs: Sequence[str] = LEGS
) -> Callable[[Sequence[Mapping[str, Any]]], str]:
    """Formats the group's mean of ``<prefix>_<leg>`` per leg, joined by slashes."""

    def fmt(rows: Sequence[Mapping[str, Any]]) -> str:
        cells = []
        for leg in legs:
            values = _values(rows, f"{prefix}_{leg}")
            values = values[np.isfinite(values)]
            cells.append(f"{values.mean():.{decimals}f}" if values.size else "–")
        return "/".join(cells)

    return fmt


def _entrained_count(rows: Sequence[Mapping[str, Any]]) -> str:
    if all("cycles" in row for row in rows) and np.all(np.isnan(_values(rows, "cycles"))):
        return "–"  # no CPG cycle to count footfalls on (direct hip targets): not scored, not 0
    return f"{round(_values(rows, 'entrained').sum())}/{len(rows)}"


BENCHMARK_COLUMNS: tuple[Column, ...] = (
    Column("speed (m/s)", mean_std("mean_speed_m_s", 3)),
    Column("fell", _fell_count),
    Column("entrained", _entrained_count),
    Column("touchdowns/cycle LF/LH/RH/RF", _per_leg("touchdowns_per_cycle")),
    Column("locking", _per_leg("locking")),
    Column("lag err LH/RH/RF (cyc)", _per_leg("lag_error", legs=LEGS[1:])),
    Column("duty", _per_leg("duty")),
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
(:func:`cpg_env.metrics.footfall_fidelity`). The stride column is the contacts' own stride
frequency: beside the CPG's frequency, twice it means feet that step twice a cycle."""


ACCEPT_MIN_ENTRAINED_FRACTION = 0.8
"""A gait counts as reproduced when it is entrained on at least this share of its seeds (4 of 5)."""
ACCEPT_SPEED_M_S = 0.3
"""The speed bar of the benchmark's acceptance: this fast over the whole episode, without a fall."""


def gait_kept(row: Mapping[str, Any], gait: str) -> bool:
    """Whether a scored episode (an :func:`evaluate` row) kept its gait: entrained, upright, and
    every duty at least the gait's ``min_duty`` (the walks': no flight phase)."""
    need = gait_min_duty(gait)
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


def group_rows(
    rows: Sequence[Mapping[str, Any]], keys: Sequence[str]
) -> dict[tuple[Any, ...], list[Mapping[str, Any]]]:
    """Rows grouped by the values of ``keys``, groups in first-seen order."""
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[k] for k in keys), []).append(row)
    return groups


def markdown_table(
    rows: Sequence[Mapping[str, Any]],
    group_keys: Sequence[str] = ("gait", "agent"),
    columns: Sequence[Column] = BENCHMARK_COLUMNS,
) -> str:
    """A GitHub markdown table with one line per group of rows (e.g. per gait and agent)."""
    header = [*group_keys, *(c.header for c in columns)]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for key, group in group_rows(rows, group_keys).items():
        cells = [str(k) for k in key] + [c.format(group) for c in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(
    rows: Sequence[Mapping[str, Any]], path: str | Path, columns: Sequence[str] | None = None
) -> Path:
    """Write rows as CSV: ``columns`` (a row with any other key is an error), else every key in
    first-seen order. A column missing from a row is left empty."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fields: dict[str, None] = dict.fromkeys(columns or ())
    if columns is None:
        for row in rows:
            fields.update(dict.fromkeys(row))
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fields))
        writer.writeheader()
        writer.writerows(rows)
    return path


# ---------------------------------------------------------------------------------------------
# Gait transitions: how each generator goes through a switch
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TransitionPlan:
    """An episode that starts in one gait and switches at set times.

    The default is the issue's walk -> trot -> gallop at rising frequency, placed around the
    shared mapping's tuned 1.85 Hz (the env gives a gait-switching episode the shared set).
    """

    start_gait: str = "walk_lateral"
    start_frequency_hz: float = 1.4
    switches: tuple[ScheduleEntry, ...] = parse_schedule(
        [
            {"time_s": 5.0, "gait": "trot", "frequency_hz": 1.85},
            {"time_s": 10.0, "gait": "transverse_gallop", "frequency_hz": 2.2},
        ]
    )
    """The env's own schedule entries (:func:`cpg_env.env.parse_schedule` builds them from dicts);
    each must name a gait."""
    duration_s: float = 15.0

    def reset_options(self) -> dict[str, Any]:
        """The env's ``reset(options=...)`` for this plan."""
        schedule = [
            {"time_s": s.time_s, "gait": s.gait.name, "frequency_hz": s.frequency_hz} for s in self.switches
        ]
        return {"gait": self.start_gait, "frequency_hz": self.start_frequency_hz, "schedule": schedule}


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
    (:func:`cpg_env.metrics.cycles_until_entrained`, nan if not before the next switch).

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
    prev_gait, prev_hz = plan.start_gait, plan.start_frequency_hz
    debounce = debounce_samples(extras.control_dt_s, contact_debounce_s)
    for i, (switch, mask) in enumerate(zip(plan.switches, windows, strict=True)):
        to_hz = switch.frequency_hz if switch.frequency_hz is not None else prev_hz
        reached = bool(trace.t_s[-1] >= switch.time_s - 1e-9)
        jump = float(steps[mask].max()) if np.any(mask) else math.nan
        later = plan.switches[i + 1].time_s if i + 1 < len(plan.switches) else plan.duration_s
        rows.append(
            {
                "switch": i + 1,
                "time_s": switch.time_s,
                "next_time_s": later,
                "from": f"{prev_gait} {prev_hz:g} Hz",
                "to": f"{switch.gait.name} {to_hz:g} Hz",
                "max_hip_step_at_switch_rad": jump,
                "max_hip_step_ordinary_rad": ordinary,
                "jump_ratio": jump / ordinary if ordinary > 0 else math.nan,
                "reached": reached,
                "fell": bool(trace.fell),
                "fell_at_s": fell_at_s,
                "speed_before_m_s": _mean_speed(trace, switch.time_s - speed_window_s, switch.time_s),
                "speed_after_m_s": _mean_speed(trace, switch.time_s, switch.time_s + speed_window_s),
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
        prev_gait, prev_hz = switch.gait.name, to_hz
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


def transitions_over_seeds(
    agents: Sequence[Agent], plan: TransitionPlan | None = None, seeds: Sequence[int] = (0,), **kwargs: Any
) -> tuple[list[dict[str, Any]], TransitionResult]:
    """:func:`transition_comparison` on each seed: all rows, and the first seed's result (for plots).

    One episode per agent says little: a switch can tip a gait over on one seed and not the next.
    """
    if not seeds:
        raise ValueError("transitions_over_seeds needs at least one seed")
    results = [transition_comparison(agents, plan, seed, **kwargs) for seed in seeds]
    return [row for result in results for row in result.rows], results[0]


def transitions_summary(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (agent, switch), over seeds: mean largest steps, falls, and speed before and after."""
    summary = []
    for (agent, switch), group in group_rows(rows, ("agent", "switch")).items():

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
                "cycles_to_entrain": group_mean_std("cycles_to_entrain"),
            }
        )
    return summary


def transitions_summary_markdown(summary: Sequence[Mapping[str, Any]]) -> str:
    """:func:`transitions_summary` as a markdown table (cells mean ± std over seeds)."""

    def cell(pair: tuple[float, float]) -> str:
        mean, std = pair
        return "–" if math.isnan(mean) else f"{mean:.3f} ± {std:.3f}"

    lines = [
        "| agent | switch | from → to | max hip step at switch (rad) | max ordinary step (rad) | "
        "falls after the switch | speed 1 s before (m/s) | speed 1 s after (m/s) | entrained before the next "
        "switch | cycles until entrained |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['agent']} | {s['switch']} | {s['from']} → {s['to']} at {s['time_s']:g} s | "
            f"{cell(s['max_hip_step_at_switch_rad'])} | {cell(s['max_hip_step_ordinary_rad'])} | "
            f"{s['fell_after']}/{s['reached']} | {cell(s['speed_before_m_s'])} | {cell(s['speed_after_m_s'])} | "
            f"{s['entrained_after']}/{s['reached']} | {cell(s['cycles_to_entrain'])} |"
        )
    return "\n".join(lines)


def _fmt(value: Any, decimals: int = 3) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "–" if math.isnan(value) else f"{value:.{decimals}f}"
    return str(value)


TRANSITION_COLUMNS: tuple[tuple[str, str], ...] = (
    ("agent", "agent"),
    ("switch", "switch"),
    ("t (s)", "time_s"),
    ("from", "from"),
    ("to", "to"),
    ("max hip step at switch (rad)", "max_hip_step_at_switch_rad"),
    ("max ordinary step (rad)", "max_hip_step_ordinary_rad"),
    ("ratio", "jump_ratio"),
    ("fell", "fell"),
    ("fell at (s)", "fell_at_s"),
    ("speed 1 s before (m/s)", "speed_before_m_s"),
    ("speed 1 s after (m/s)", "speed_after_m_s"),
    ("cycles until entrained", "cycles_to_entrain"),
)


def transitions_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The transition comparison as a markdown table, one line per agent and switch."""
    lines = [
        "| " + " | ".join(h for h, _ in TRANSITION_COLUMNS) + " |",
        "|" + "|".join("---" for _ in TRANSITION_COLUMNS) + "|",
    ]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(row[k]) for _, k in TRANSITION_COLUMNS) + " |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Videos
# ---------------------------------------------------------------------------------------------


class FrameRecorder:
    """A :class:`Recorder` that renders every ``every``-th control step into a video writer."""

    def __init__(self, writer: Any, every: int = 2) -> None:
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        self.writer, self.every, self.n_frames = writer, int(every), 0
        self._step = 0

    def begin_episode(
        self, env: gym.Env, observation: np.ndarray, info: Mapping[str, Any], label: str
    ) -> None:
        """Render the reset pose."""
        self._step = 0
        self._grab(env)

    def record_step(
        self,
        env: gym.Env,
        observation: np.ndarray,
        action: np.ndarray,
        reward: float,
        info: Mapping[str, Any],
    ) -> None:
        """Render this step if it is on the frame grid."""
        self._step += 1
        if self._step % self.every == 0:
            self._grab(env)

    def end_episode(self, env: gym.Env) -> None:
        """Nothing to flush: frames go to the writer as they come."""

    def _grab(self, env: gym.Env) -> None:
        self.writer.append_data(env.render())
        self.n_frames += 1


def record_video(
    agent: Agent,
    env_kwargs: Mapping[str, Any],
    path: str | Path,
    seed: int = 0,
    *,
    every: int = 2,
    width: int = 480,
    height: int = 360,
) -> Path:
    """Render one episode from the env's tracking camera into an mp4 (real-time playback)."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    kwargs = dict(env_kwargs) | {"render_mode": "rgb_array", "width": width, "height": height}
    env = make_env(agent, kwargs)
    fps = 1.0 / (env.unwrapped.control_dt * every)
    try:
        with imageio.get_writer(path, fps=fps, macro_block_size=1) as writer:
            rollout(env, agent, seed, recorder=FrameRecorder(writer, every))
    finally:
        env.close()
    return path
