"""Recovery from kicks: how many CPG cycles the feet take to find their gait again after a push.

The kicks are the env's own (its ``pushes`` setting, :class:`cpg_env.core.perturbations.Kick`): a
change of the torso's world xy velocity at a scheduled time, as legged_gym's ``push_robots``.
:func:`kick_recoveries` is the one rule that scores them: per kick, the cycles until the footfalls
are entrained on the gait's table again (:func:`cpg_env.lab.footfalls.cycles_until_entrained`, the
measure gait switches are scored with), up to the next kick. :func:`recovery_episode` runs one
kicked episode and adds diagnostics per kick (was the gait there before it, which feet it threw
out, the touchdown errors the feedback law sees); :func:`recovery_rows` and
:func:`recovery_summary` tabulate them over gaits, generators, kick sizes and seeds.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cpg_env.batch.tables import MISSING, CellFormat, Column, cell, column, from_row, markdown_table, values
from cpg_env.core.contacts import DEFAULT_CONTACT_DEBOUNCE_S, debounce_samples
from cpg_env.core.feedback import LegFeedbackSettings, TouchdownFeedbackSettings, TouchdownPhaseFeedback
from cpg_env.core.gaits import LEGS, resolve_gait
from cpg_env.core.generators import FeedbackCPGGenerator, LegFeedbackCPGGenerator
from cpg_env.core.perturbations import Kick, PushSettings
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.footfalls import cycles_until_entrained, footfall_fidelity
from cpg_env.lab.rollout import DEFAULT_WARMUP_S, Agent, RolloutExtras, make_env, rollout
from cpg_env.lab.trace import EpisodeTrace

KICK_DIRECTIONS: tuple[str, ...] = ("sideways", "random")
"""``sideways``: along world y, alternating +y, -y (so the kicks do not add up to a drift);
``random``: a direction drawn uniformly from the generator passed in."""
FIRST_KICK_S = 4.0
"""The first kick, after the start-up has settled (the issue's protocol)."""
KICK_EVERY_S = 3.0
"""Time between kicks: about 3-9 cycles of the tuned gaits, room for the recovery window to slide."""
RECOVERY_WINDOW_CYCLES = 2
"""Cycles of the window that must be entrained (:func:`cycles_until_entrained`): two, so that
between kicks 3 s apart a 1 Hz gait has room for the window to slide."""
RECOVERED_WITHIN_CYCLES = 2
"""A kick counts as recovered from when the feet are entrained again within this many cycles."""
DIAGNOSTIC_CYCLES = 3
"""The cycles before a kick that say whether the gait was there, and after it, which feet it threw
out (the diagnostics, not the recovery count)."""
_EPS_S = 1e-9
"""Slack on times: a kick at t is given at the control step that starts at t, despite rounding."""
_FEEDBACK_GENERATORS: dict[type, tuple[str, type]] = {
    TouchdownFeedbackSettings: ("generator='cpg_feedback'", FeedbackCPGGenerator),
    LegFeedbackSettings: ("generator='cpg_leg_feedback'", LegFeedbackCPGGenerator),
}
"""Each feedback law's settings and the generator that runs that law."""
_ENV_KWARGS_SET_HERE = ("gait", "generator", "time_limit_s", "pushes")
"""Env settings :func:`recovery_episode` takes as its own arguments (refused in ``env_kwargs``)."""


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
    times = np.arange(first_s, duration_s - every_s + _EPS_S, every_s)
    kicks = []
    for k, time_s in enumerate(times):
        if direction == "sideways":
            angle = math.pi / 2 if k % 2 == 0 else -math.pi / 2
        else:
            angle = float(rng.uniform(-math.pi, math.pi))  # type: ignore[union-attr]
        kicks.append(Kick(float(time_s), (size * math.cos(angle), size * math.sin(angle))))
    return tuple(kicks)


def kick_recoveries(
    trace: EpisodeTrace,
    extras: RolloutExtras,
    kick_times_s: Sequence[float],
    every_s: float,
    episode_s: float,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
) -> list[float]:
    """Per kick, the CPG cycles until the footfalls are entrained again, up to the next kick.

    Kicks are scored in order, up to the first the episode did not reach or that has less than
    ``every_s`` before the next kick (or ``episode_s``), so the answer is for the first
    ``len(answer)`` of ``kick_times_s``. Each is :func:`cycles_until_entrained` over a window of
    :data:`RECOVERY_WINDOW_CYCLES` cycles from the kick to the next one; nan when the robot fell
    before the next kick, or the feet were not entrained again by then.
    """
    if not (math.isfinite(every_s) and every_s > 0.0):
        raise ValueError(f"every_s must be a finite time > 0 in s, got {every_s!r}")
    if not (math.isfinite(episode_s) and episode_s > 0.0):
        raise ValueError(f"episode_s must be a finite time > 0 in s, got {episode_s!r}")
    times = [float(t) for t in kick_times_s]
    if not all(math.isfinite(t) and t >= 0.0 for t in times) or any(
        b <= a for a, b in itertools.pairwise(times)
    ):
        raise ValueError(
            f"kick_times_s must be finite times >= 0 in s, increasing, got {list(kick_times_s)!r}"
        )
    if times and (extras.generator is None or not np.all(np.isfinite(trace.oscillator_phase_rad))):
        raise ValueError(
            f"kick_recoveries counts CPG cycles, and this episode has no oscillator phase "
            f"(generator={extras.generator!r}: direct mode runs none)"
        )
    table = [extras.gait_table[leg] for leg in LEGS]
    k = debounce_samples(extras.control_dt_s, contact_debounce_s)
    end_s = float(trace.t_s[-1])
    recoveries = []
    for i, start_s in enumerate(times):
        if start_s >= end_s:
            break  # the episode ended (or the robot fell) before this kick
        until_s = times[i + 1] if i + 1 < len(times) else episode_s
        if until_s - start_s < every_s - _EPS_S:
            break  # no full interval to re-entrain in
        if trace.fell and until_s > end_s:
            recoveries.append(math.nan)  # it fell before the next kick
            continue
        recoveries.append(
            cycles_until_entrained(
                trace.t_s, trace.contacts, trace.oscillator_phase_rad, table, start_s, min(until_s, end_s),
                window_cycles=RECOVERY_WINDOW_CYCLES, debounce_samples=k,
            )
        )  # fmt: skip
    return recoveries


@dataclass(frozen=True)
class RecoveryResult:
    """One kicked episode: per kick, the cycles until the feet were entrained again; and the episode."""

    kicks: list[dict[str, Any]]
    """One row per kick :func:`kick_recoveries` scores: ``time_s``, ``dv_x_m_s``, ``dv_y_m_s``,
    ``cycles_to_entrain`` (its answer), ``entrained_before`` (the :data:`DIAGNOSTIC_CYCLES`
    cycles before the kick), ``front_off`` and ``hind_off`` (whether a front or a hind foot misses
    a per-leg bound of the fidelity verdict over the :data:`DIAGNOSTIC_CYCLES` cycles after the
    kick; nan if the episode ended before them): which feet the kick threw out; and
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
    kicks: Sequence[Kick | Mapping[str, Any]],
    seed: int,
    duration_s: float = 20.0,
    env_kwargs: Mapping[str, Any] | None = None,
    agent: Agent | None = None,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
    feedback: TouchdownFeedbackSettings | LegFeedbackSettings | None = None,
    every_s: float = KICK_EVERY_S,
) -> RecoveryResult:
    """Run one episode of ``gait`` on ``generator`` (a zero residual unless ``agent``) with
    ``kicks`` as the env's ``pushes``, and measure the recovery after each kick that has
    ``every_s`` to recover in (:func:`kick_recoveries`). ``feedback`` sets the gains of
    ``generator="cpg_feedback"`` (a :class:`TouchdownFeedbackSettings`) or of
    ``generator="cpg_leg_feedback"`` (a :class:`LegFeedbackSettings`); None: their defaults.

    Kicks of size 0 leave the env unkicked (no ``pushes`` at all, so the episode is the
    undisturbed one), and are scored at their times all the same: the control."""
    given = sorted(set(env_kwargs or {}) & set(_ENV_KWARGS_SET_HERE))
    if given:
        raise ValueError(
            f"env_kwargs must not set {given}: recovery_episode sets them from its gait, generator, "
            "duration_s and kicks arguments"
        )
    # checked (and mappings of Kick's fields taken) as the env's pushes setting checks them
    kicks = PushSettings(kicks=tuple(kicks)).kicks if kicks else ()
    pushes = {"kicks": list(kicks)} if any(any(kick.dv_xy_m_s) for kick in kicks) else None
    agent = agent if agent is not None else ZeroResidual()
    env = make_env(
        agent,
        dict(env_kwargs or {})
        | {"gait": gait, "generator": generator, "time_limit_s": duration_s, "pushes": pushes},
    )
    if feedback is not None:
        needs = _FEEDBACK_GENERATORS.get(type(feedback))
        if needs is None or not isinstance(env.unwrapped.generator, needs[1]):
            env.close()
            wanted = "a TouchdownFeedbackSettings or a LegFeedbackSettings" if needs is None else needs[0]
            raise ValueError(f"feedback settings need {wanted}, got generator={generator!r} "
                             f"and feedback={feedback!r}")  # fmt: skip
        env.unwrapped.generator.set_feedback(feedback)
    try:
        trace, extras = rollout(env, agent, seed)
    finally:
        env.close()
    recoveries = kick_recoveries(
        trace, extras, [kick.time_s for kick in kicks], every_s, duration_s, contact_debounce_s
    )
    table = [extras.gait_table[leg] for leg in LEGS]
    k = debounce_samples(extras.control_dt_s, contact_debounce_s)
    errors = touchdown_errors(trace, extras.frequency_hz)
    rows = [
        {
            "time_s": kick.time_s,
            "dv_x_m_s": kick.dv_xy_m_s[0],
            "dv_y_m_s": kick.dv_xy_m_s[1],
            "cycles_to_entrain": cycles,
            "entrained_before": _entrained_before(trace, table, kick.time_s, extras.frequency_hz, k),
        }
        | _feet_off_after(trace, table, kick.time_s, k)
        | {"touchdown_error_cycles": _first_errors_after(errors, kick.time_s, extras.frequency_hz)}
        for kick, cycles in zip(kicks, recoveries, strict=False)  # the recoveries are the first kicks'
    ]
    end_s = float(trace.t_s[-1])
    fell_at = end_s if trace.fell else math.nan
    speed = float((trace.x_m[-1] - trace.x_m[0]) / max(end_s, 1e-9))
    return RecoveryResult(
        rows, trace.fell, fell_at, speed, trace, extras.hip_targets_rad, extras.control_dt_s
    )


def _entrained_before(
    trace: EpisodeTrace, table: list[float], at_s: float, frequency_hz: float, k: int
) -> bool:
    """Whether the cycles before ``at_s`` were entrained (a kick can only be recovered from
    a gait that was there)."""
    window = (trace.t_s >= at_s - DIAGNOSTIC_CYCLES / frequency_hz - _EPS_S) & (trace.t_s <= at_s + _EPS_S)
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
    """Whether a front or a hind leg misses its per-leg bounds over the :data:`DIAGNOSTIC_CYCLES`
    oscillator cycles after ``at_s``."""
    cycle = np.unwrap(trace.oscillator_phase_rad) / (2.0 * np.pi)
    start = int(np.searchsorted(trace.t_s, at_s - _EPS_S))
    if start >= cycle.size or cycle[-1] < cycle[start] + DIAGNOSTIC_CYCLES:
        return {"front_off": math.nan, "hind_off": math.nan}
    window = (trace.t_s >= at_s - _EPS_S) & (cycle <= cycle[start] + DIAGNOSTIC_CYCLES)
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
    feedback: TouchdownFeedbackSettings | LegFeedbackSettings | None = None,
    first_s: float = FIRST_KICK_S,
    every_s: float = KICK_EVERY_S,
) -> list[dict[str, Any]]:
    """One row per (gait, generator, kick size, seed, kick scored): the kicks of
    :func:`kick_schedule` (a random direction drawn from ``np.random.default_rng(seed)``), the same
    for every generator; an episode with no kick scored gets one row with ``kick`` -1."""
    rows = []
    for gait in gaits:
        for size in sizes_m_s:
            for seed in seeds:
                rng = np.random.default_rng(seed)
                kicks = kick_schedule(size, duration_s, direction, rng, first_s, every_s)
                for generator in generators:
                    runs_it = _FEEDBACK_GENERATORS.get(type(feedback), ("", None))[1]
                    settings = feedback if runs_it is not None and runs_it.name == generator else None
                    result = recovery_episode(
                        gait, generator, kicks, seed, duration_s, env_kwargs, feedback=settings,
                        every_s=every_s,
                    )  # fmt: skip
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


def recovery_summary(
    rows: Sequence[Mapping[str, Any]], within_cycles: float = RECOVERED_WITHIN_CYCLES
) -> list[dict[str, Any]]:
    """Per (gait, generator, kick size): the median cycles to re-entrain (an unrecovered kick counts
    as inf), the share recovered within ``within_cycles``, the share of kicks that came on an
    entrained gait, the shares that threw a front or a hind foot out for the cycles after, the
    median touchdown phase error just after the kicks, falls out of episodes, the mean time of
    the falls and the mean speed."""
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
                "fell_at_s": _mean_finite(list(episodes.values()), "fell_at_s"),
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


def recovery_markdown(
    summary: Sequence[Mapping[str, Any]], within_cycles: float = RECOVERED_WITHIN_CYCLES
) -> str:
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
        column("fell at s", "fell_at_s", 1),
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
