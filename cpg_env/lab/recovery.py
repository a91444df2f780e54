"""Recovery from kicks: how many CPG cycles the feet take to find their gait again after a push.

A kick changes the torso's world xy velocity between two control steps by ``dv``, as legged_gym's
``push_robots`` does (``qvel[0:2] += dv``), applied from outside the env by a
:class:`cpg_env.lab.rollout.Recorder`, so the one episode loop runs it and the env needs no push
setting. :func:`recovery_episode` runs one kicked episode and, per kick, counts the cycles until the
footfalls are entrained on the gait's table again (:func:`cpg_env.lab.footfalls.cycles_until_entrained`,
the measure gait switches are scored with), up to the next kick.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from cpg_env.batch.tables import MISSING, CellFormat, Column, cell, column, from_row, markdown_table, values
from cpg_env.core.contacts import DEFAULT_CONTACT_DEBOUNCE_S, debounce_samples
from cpg_env.core.feedback import TouchdownFeedbackSettings, TouchdownPhaseFeedback
from cpg_env.core.gaits import LEGS, resolve_gait
from cpg_env.core.generators import FeedbackCPGGenerator
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.footfalls import cycles_until_entrained, footfall_fidelity
from cpg_env.lab.rollout import DEFAULT_WARMUP_S, Agent, make_env, rollout
from cpg_env.lab.trace import EpisodeTrace

KICK_DIRECTIONS: tuple[str, ...] = ("sideways", "random")
"""``sideways``: along world y, alternating +y, -y (so the kicks do not add up to a drift);
``random``: a direction drawn uniformly from the generator passed in."""
FIRST_KICK_S = 4.0
"""The first kick, after the start-up has settled (the issue's protocol)."""
KICK_EVERY_S = 3.0
"""Time between kicks: about 3-9 cycles of the tuned gaits, room for a 3-cycle window to slide."""


@dataclass(frozen=True)
class Kick:
    """A change of the torso's world xy velocity, applied once the env's time reaches ``time_s``."""

    time_s: float
    dv_m_s: tuple[float, float]
    """(dvx, dvy) added to qvel[0:2], in m/s."""


def kick_schedule(
    size_m_s: float,
    duration_s: float,
    direction: str = "sideways",
    rng: np.random.Generator | None = None,
    first_s: float = FIRST_KICK_S,
    every_s: float = KICK_EVERY_S,
) -> tuple[Kick, ...]:
    """Kicks of ``size_m_s`` every ``every_s`` from ``first_s``, the last one ``every_s`` before
    ``duration_s`` (each kick gets the same time to recover in)."""
    size = float(size_m_s)
    if not (math.isfinite(size) and size >= 0.0):
        raise ValueError(f"size_m_s must be a finite speed >= 0 in m/s, got {size_m_s!r}")
    if direction not in KICK_DIRECTIONS:
        raise ValueError(f"direction must be one of {KICK_DIRECTIONS}, got {direction!r}")
    if direction == "random" and rng is None:
        raise ValueError("direction='random' needs rng (a numpy Generator); no global random state is used")
    if not (math.isfinite(every_s) and every_s > 0.0):
        raise ValueError(f"every_s must be a finite time > 0 in s, got {every_s!r}")
    if not (math.isfinite(first_s) and first_s >= 0.0):
        raise ValueError(f"first_s must be a finite time >= 0 in s, got {first_s!r}")
    times = np.arange(first_s, duration_s - every_s + 1e-9, every_s)
    kicks = []
    for k, time_s in enumerate(times):
        if direction == "sideways":
            angle = math.pi / 2 if k % 2 == 0 else -math.pi / 2
        else:
            angle = float(rng.uniform(-math.pi, math.pi))  # type: ignore[union-attr]
        kicks.append(Kick(float(time_s), (size * math.cos(angle), size * math.sin(angle))))
    return tuple(kicks)


class KickRecorder:
    """A rollout recorder that kicks the torso at each :class:`Kick`'s time, between two steps."""

    def __init__(self, kicks: Sequence[Kick]) -> None:
        self.kicks = tuple(sorted(kicks, key=lambda kick: kick.time_s))
        self.applied_s: list[float] = []
        """The env time at which each kick was applied (the end of the step that reached it)."""

    def begin_episode(
        self, env: gym.Env, observation: np.ndarray, info: Mapping[str, Any], label: str
    ) -> None:
        """Arm every kick."""
        self.applied_s = []

    def record_step(
        self,
        env: gym.Env,
        observation: np.ndarray,
        action: np.ndarray,
        reward: float,
        info: Mapping[str, Any],
    ) -> None:
        """Kick now if the next kick is due."""
        n = len(self.applied_s)
        if n < len(self.kicks) and env.t >= self.kicks[n].time_s - 1e-9:
            env.data.qvel[0:2] += self.kicks[n].dv_m_s
            self.applied_s.append(float(env.t))

    def end_episode(self, env: gym.Env) -> None:
        """Nothing to close."""


@dataclass(frozen=True)
class RecoveryResult:
    """One kicked episode: per kick, the cycles until the feet were entrained again; and the episode."""

    kicks: list[dict[str, Any]]
    """One row per kick applied: ``time_s``, ``dv_x_m_s``, ``dv_y_m_s``, ``entrained_before``
    (the 3 cycles before the kick), ``cycles_to_entrain`` (nan: not entrained before the next
    kick or the episode's end, or the robot fell first), ``front_off`` and ``hind_off`` (whether a
    front or a hind foot misses a per-leg bound of the fidelity verdict over the 3 cycles after
    the kick; nan if the episode ended before them): which feet the kick threw out; and
    ``touchdown_error_cycles``, the largest |touchdown phase error| of the legs the feedback law
    listens to, over their first touchdowns in the cycle after the kick (what
    ``generator="cpg_feedback"`` would see and correct beyond its dead band; nan if none landed)."""
    fell: bool
    fell_at_s: float
    """nan if it did not fall."""
    speed_m_s: float
    """Mean forward speed over the episode (x travelled / time)."""
    trace: EpisodeTrace
    hip_targets_rad: np.ndarray
    """(N, 4) the hip targets at each sample (:class:`cpg_env.lab.rollout.RolloutExtras`)."""
    control_dt_s: float
    """Time between samples."""


def recovery_episode(
    gait: str,
    generator: str,
    kicks: Sequence[Kick],
    seed: int,
    duration_s: float = 20.0,
    env_kwargs: Mapping[str, Any] | None = None,
    agent: Agent | None = None,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
    feedback: TouchdownFeedbackSettings | None = None,
) -> RecoveryResult:
    """Run one episode of ``gait`` on ``generator`` (a zero residual unless ``agent``), kicked at
    ``kicks``, and measure the recovery after each kick. ``feedback`` sets the gains of
    ``generator="cpg_feedback"`` (None: its defaults)."""
    agent = agent if agent is not None else ZeroResidual()
    env = make_env(
        agent, {"gait": gait, "generator": generator, "time_limit_s": duration_s} | dict(env_kwargs or {})
    )
    if feedback is not None:
        if not isinstance(env.unwrapped.generator, FeedbackCPGGenerator):
            env.close()
            raise ValueError(f"feedback settings need generator='cpg_feedback', got generator={generator!r}")
        env.unwrapped.generator.set_feedback(feedback)
    recorder = KickRecorder(kicks)
    try:
        trace, extras = rollout(env, agent, seed, recorder=recorder)
    finally:
        env.close()
    table = [extras.gait_table[leg] for leg in LEGS]
    k = debounce_samples(extras.control_dt_s, contact_debounce_s)
    end_s = float(trace.t_s[-1])
    errors = touchdown_errors(trace, extras.frequency_hz)
    rows = []
    for i, (kick, at_s) in enumerate(zip(recorder.kicks, recorder.applied_s, strict=False)):
        until_s = recorder.kicks[i + 1].time_s if i + 1 < len(recorder.kicks) else end_s
        until_s = min(until_s, end_s)
        cycles = math.nan
        if not trace.fell or until_s < end_s:
            cycles = cycles_until_entrained(
                trace.t_s,
                trace.contacts,
                trace.oscillator_phase_rad,
                table,
                at_s,
                until_s,
                debounce_samples=k,
            )
        rows.append(
            {
                "time_s": at_s,
                "dv_x_m_s": kick.dv_m_s[0],
                "dv_y_m_s": kick.dv_m_s[1],
                "entrained_before": _entrained_before(trace, table, at_s, extras.frequency_hz, k),
                "cycles_to_entrain": cycles,
            }
            | _feet_off_after(trace, table, at_s, k)
            | {"touchdown_error_cycles": _first_errors_after(errors, at_s, extras.frequency_hz)}
        )
    fell_at = end_s if trace.fell else math.nan
    speed = float((trace.x_m[-1] - trace.x_m[0]) / max(end_s, 1e-9))
    return RecoveryResult(
        rows, trace.fell, fell_at, speed, trace, extras.hip_targets_rad, extras.control_dt_s
    )


def _entrained_before(
    trace: EpisodeTrace, table: list[float], at_s: float, frequency_hz: float, k: int
) -> bool:
    """Whether the 3 cycles before ``at_s`` were entrained (a kick can only be recovered from
    a gait that was there)."""
    window = (trace.t_s >= at_s - 3.0 / frequency_hz - 1e-9) & (trace.t_s <= at_s + 1e-9)
    if np.count_nonzero(window) < 2:
        return False
    return footfall_fidelity(
        trace.t_s[window],
        trace.contacts[window],
        trace.oscillator_phase_rad[window],
        table,
        debounce_samples=k,
    ).entrained


def touchdown_errors(
    trace: EpisodeTrace, frequency_hz: float, settings: TouchdownFeedbackSettings | None = None
) -> list[tuple[float, int, float]]:
    """(time_s, leg, error in cycles) of every touchdown the feedback law scores over a recorded
    episode, the law run offline on its contacts and phase (so an open-loop episode shows what
    ``cpg_feedback`` would have seen)."""
    law = TouchdownPhaseFeedback(settings)
    out = []
    for t_s, contacts, phase in zip(
        trace.t_s[1:], trace.contacts[1:], trace.oscillator_phase_rad[1:], strict=True
    ):
        law.last_error_cycles = [math.nan] * 4
        law.update(contacts, float(phase), float(t_s) * frequency_hz)
        out.extend((float(t_s), leg, e) for leg, e in enumerate(law.last_error_cycles) if math.isfinite(e))
    return out


def _first_errors_after(errors: list[tuple[float, int, float]], at_s: float, frequency_hz: float) -> float:
    """The largest |error| of each leg's first scored touchdown in the cycle after ``at_s``."""
    first: dict[int, float] = {}
    for t_s, leg, error in errors:
        if at_s < t_s <= at_s + 1.0 / frequency_hz and leg not in first:
            first[leg] = abs(error)
    return max(first.values()) if first else math.nan


FRONT, HIND = (0, 3), (1, 2)
"""LF, RF and LH, RH in LEGS order."""


def _feet_off_after(trace: EpisodeTrace, table: list[float], at_s: float, k: int) -> dict[str, float]:
    """Whether a front or a hind leg misses its per-leg bounds over the 3 oscillator cycles after
    ``at_s`` (the first window :func:`cycles_until_entrained` scores)."""
    cycle = np.unwrap(trace.oscillator_phase_rad) / (2.0 * np.pi)
    start = int(np.searchsorted(trace.t_s, at_s - 1e-9))
    if start >= cycle.size or cycle[-1] < cycle[start] + 3.0:
        return {"front_off": math.nan, "hind_off": math.nan}
    window = (trace.t_s >= at_s - 1e-9) & (cycle <= cycle[start] + 3.0)
    legs = footfall_fidelity(
        trace.t_s[window],
        trace.contacts[window],
        trace.oscillator_phase_rad[window],
        table,
        debounce_samples=k,
    ).leg_entrained
    return {"front_off": float(not legs[list(FRONT)].all()), "hind_off": float(not legs[list(HIND)].all())}


def recovery_rows(
    gaits: Sequence[str],
    generators: Sequence[str],
    sizes_m_s: Sequence[float],
    seeds: Sequence[int],
    duration_s: float = 20.0,
    direction: str = "sideways",
    env_kwargs: Mapping[str, Any] | None = None,
    feedback: TouchdownFeedbackSettings | None = None,
) -> list[dict[str, Any]]:
    """One row per (gait, generator, kick size, seed, kick): the kicks of :func:`kick_schedule`
    (a random direction drawn from ``np.random.default_rng(seed)``), same for every generator."""
    rows = []
    for gait in gaits:
        for size in sizes_m_s:
            for seed in seeds:
                kicks = kick_schedule(size, duration_s, direction, np.random.default_rng(seed))
                for generator in generators:
                    settings = feedback if generator == "cpg_feedback" else None
                    result = recovery_episode(
                        gait, generator, kicks, seed, duration_s, env_kwargs, feedback=settings
                    )
                    label = {"gait": gait, "generator": generator, "kick_m_s": size, "seed": seed}
                    episode = {
                        "fell": result.fell,
                        "fell_at_s": result.fell_at_s,
                        "speed_m_s": result.speed_m_s,
                    }
                    rows.extend(label | episode | {"kick": i} | row for i, row in enumerate(result.kicks))
                    if not result.kicks:
                        rows.append(label | episode | {"kick": -1})
    return rows


def recovery_summary(rows: Sequence[Mapping[str, Any]], within_cycles: float = 2.0) -> list[dict[str, Any]]:
    """Per (gait, generator, kick size): the median cycles to re-entrain (an unrecovered kick counts
    as inf), the share recovered within ``within_cycles``, the share of kicks that came on an
    entrained gait, the shares that threw a front or a hind foot out for the 3 cycles after, the
    median touchdown phase error just after the kicks, falls out of episodes and the mean speed."""
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["gait"], row["generator"], row["kick_m_s"]), []).append(row)
    summary = []
    for (gait, generator, size), group in groups.items():
        kicked = [r for r in group if r["kick"] >= 0]
        cycles = np.array([r["cycles_to_entrain"] for r in kicked], dtype=float)
        cycles = np.where(np.isfinite(cycles), cycles, math.inf)
        episodes = {r["seed"]: r for r in group}
        summary.append(
            {
                "gait": gait,
                "generator": generator,
                "kick_m_s": size,
                "kicks": len(kicked),
                "median_cycles": float(np.median(cycles)) if cycles.size else math.nan,
                "share_within": float(np.mean(cycles <= within_cycles)) if cycles.size else math.nan,
                "entrained_before": float(np.mean([r["entrained_before"] for r in kicked]))
                if kicked
                else math.nan,
                "front_off": _mean_finite(kicked, "front_off"),
                "hind_off": _mean_finite(kicked, "hind_off"),
                "median_touchdown_error_cycles": _median_finite(kicked, "touchdown_error_cycles"),
                "falls": sum(bool(r["fell"]) for r in episodes.values()),
                "episodes": len(episodes),
                "speed_m_s": float(np.mean([r["speed_m_s"] for r in episodes.values()])),
            }
        )
    return summary


def _mean_finite(rows: Sequence[Mapping[str, Any]], key: str) -> float:
    v = values(rows, key)
    return float(np.mean(v[np.isfinite(v)])) if np.any(np.isfinite(v)) else math.nan


def _median_finite(rows: Sequence[Mapping[str, Any]], key: str) -> float:
    v = values(rows, key)
    return float(np.median(v[np.isfinite(v)])) if np.any(np.isfinite(v)) else math.nan


def recovery_markdown(summary: Sequence[Mapping[str, Any]], within_cycles: float = 2.0) -> str:
    """:func:`recovery_summary`'s rows as a markdown table."""
    columns = [
        column("kicks", "kicks"),
        column("median cycles", "median_cycles", 1),
        column(f"within {within_cycles:g}", "share_within", 2),
        column("entrained before", "entrained_before", 2),
        column("front off after", "front_off", 2),
        column("hind off after", "hind_off", 2),
        column("touchdown error", "median_touchdown_error_cycles", 2),
        Column("falls", from_row(lambda r: f"{r['falls']}/{r['episodes']}")),
        column("speed m/s", "speed_m_s", 3),
    ]
    return markdown_table(summary, columns, ("gait", "kick_m_s", "generator"))


def flat_fidelity_rows(
    gaits: Sequence[str],
    generators: Sequence[str],
    seeds: Sequence[int],
    duration_s: float = 20.0,
    warmup_s: float = DEFAULT_WARMUP_S,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
) -> list[dict[str, Any]]:
    """One row per (gait, generator, seed) of an undisturbed episode: its footfall fidelity from
    ``warmup_s`` on (``entrained`` 0 for an episode that fell before it), and how far its hip
    targets ever were from the first generator's on the same seed, over the steps both ran (0.0:
    bit-identical)."""
    rows = []
    for gait in gaits:
        for seed in seeds:
            reference = None
            for generator in generators:
                result = recovery_episode(gait, generator, (), seed, duration_s)
                trace = result.trace
                table = [resolve_gait(gait).as_dict()[leg] for leg in LEGS]
                k = debounce_samples(result.control_dt_s, contact_debounce_s)
                try:
                    fidelity = footfall_fidelity(
                        trace.t_s, trace.contacts, trace.oscillator_phase_rad, table,
                        warmup_s=warmup_s, debounce_samples=k,
                    )  # fmt: skip
                    row = fidelity.as_row()
                except ValueError:  # fell before the warm-up was over: nothing to score
                    row = {"entrained": 0.0}
                hips = result.hip_targets_rad
                if reference is None:
                    reference = hips
                n = min(len(hips), len(reference))  # over the steps both ran (one may have fallen)
                gap = float(np.max(np.abs(hips[:n] - reference[:n])))
                rows.append(
                    {"gait": gait, "generator": generator, "seed": seed, "fell": result.fell,
                     "max_hip_gap_rad": gap} | row
                )  # fmt: skip
    return rows


def flat_fidelity_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """:func:`flat_fidelity_rows` as one line per gait and generator: episodes entrained, falls,
    the largest lag error and the largest hip-target gap to the reference generator."""
    columns = [
        Column("entrained", _from_group(lambda g: f"{sum(r['entrained'] == 1.0 for r in g)}/{len(g)}")),
        Column("falls", _from_group(lambda g: f"{sum(bool(r['fell']) for r in g)}/{len(g)}")),
        Column("max lag error", _from_group(lambda g: cell(_nanmax(g, "max_abs_lag_error_cycles"), 3))),
        Column("max hip gap rad", _from_group(lambda g: cell(_nanmax(g, "max_hip_gap_rad"), 3))),
    ]
    return markdown_table(rows, columns, ("gait", "generator"))


def _from_group(fmt: Callable[[Sequence[Mapping[str, Any]]], str]) -> CellFormat:
    """A cell built from the whole group of rows (not only its first)."""
    return lambda rows: fmt(rows) if rows else MISSING


def _nanmax(rows: Sequence[Mapping[str, Any]], key: str) -> float:
    v = values(rows, key)
    return float(np.nanmax(v)) if np.any(np.isfinite(v)) else math.nan
