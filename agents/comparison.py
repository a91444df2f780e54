"""Residual PPO against the baselines on one gait: evaluation, the issue's targets, learning curves.

:func:`compare` evaluates, on the same gait and the same evaluation seeds,

- ``residual_ppo``: the trained residual policy (in the env settings it was trained with);
- ``cpg``: the hand-tuned CPG, i.e. the zero residual (in the residual run's env settings);
- ``sine``: the procedural sine gait (likewise);
- ``direct_ppo``: PPO from scratch on the hip targets, if a direct run is given (in its own settings),

and checks the targets: the residual's speed gain over the hand-tuned CPG, its change in cost of
transport, no more falls than the CPG, and how large the residuals it sends are against their
limits. Learning curves come from each run's ``progress.csv`` (agents/callbacks.py): the speed of
its stochastic training episodes. :func:`checkpoint_curves` adds the deterministic learning curve,
each saved step checkpoint evaluated like the agents above.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from matplotlib.figure import Figure

from agents.baselines import CPGBaseline, SineBaseline
from agents.callbacks import CHECKPOINT_DIR, PROGRESS_FILE
from agents.config import EnvConfig, load_config
from agents.pretrained import load_policy_folder
from agents.residual_ppo import CONFIG_FILE, ResidualPolicyAgent
from cpg_env.evaluation import (
    AGENT_FIXED_KEYS,
    BENCHMARK_COLUMNS,
    Column,
    NamedAgent,
    Recorder,
    default_warmup_s,
    enough_seeds,
    evaluate,
    gait_kept,
    markdown_table,
    mean_std,
    write_csv,
)
from cpg_env.metrics import LEGS
from cpg_env.plots import Episode, gait_diagram, save_figure

RESIDUAL = "residual_ppo"
CPG = CPGBaseline.name
SINE = SineBaseline.name
DIRECT = "direct_ppo"
AGENT_DESCRIPTIONS: Mapping[str, str] = {
    RESIDUAL: "residual PPO on the hand-tuned CPG",
    CPG: "hand-tuned CPG (zero residual)",
    SINE: "procedural sine gait",
    DIRECT: "PPO from scratch (hip targets)",
}
DEFAULT_SEEDS = range(100, 110)
"""Evaluation seeds: apart from the training seeds (0 + env index), the same for every agent."""
AT_LIMIT = 1.0 - 1e-6
"""|action| from which a residual counts as at its limit (SB3 clips actions to the ±1 box)."""
SPEED_COLUMN = "forward_speed_mean_m_s"
"""progress.csv's column of the mean forward speed of recent training episodes."""
DEFAULT_CHECKPOINT_SEEDS = 3
"""Seeds per checkpoint of the deterministic learning curve (the comparison's first ones)."""
STEP_CHECKPOINT = re.compile(r"step_(\d+)\.zip")
"""A step checkpoint's file name (agents.callbacks.step_tag), with its env steps."""

Curve = dict[str, np.ndarray]
"""One run's progress.csv: column name -> float array (one entry per rollout)."""


# --- learning curves ------------------------------------------------------------------------


def read_progress(path: str | Path) -> Curve:
    """A progress.csv as float columns (empty cells are nan)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no learning curve at {path}")
    with path.open(newline="") as file:
        rows = list(csv.DictReader(file))
    columns = list(rows[0]) if rows else []
    return {
        name: np.array([float(row[name]) if row.get(name) not in (None, "") else math.nan for row in rows])
        for name in columns
    }


def run_folder(path: str | Path) -> Path:
    """The run folder of a run folder, its checkpoints/ folder or a checkpoint .zip in it."""
    path = Path(path)
    if path.is_file():
        path = path.parent
    return path.parent if path.name == CHECKPOINT_DIR else path


def learning_curves(run_dirs: Mapping[str, str | Path] | Iterable[str | Path]) -> dict[str, Curve]:
    """Each run's progress.csv, keyed by the mapping's names (or by run folder name)."""
    named = (
        dict(run_dirs)
        if isinstance(run_dirs, Mapping)
        else {run_folder(p).resolve().name: p for p in run_dirs}
    )
    return {name: read_progress(run_folder(path) / PROGRESS_FILE) for name, path in named.items()}


def steps_to_reach(curve: Mapping[str, np.ndarray], speed_m_s: float) -> int | None:
    """Env steps at the first rollout whose training speed is >= ``speed_m_s`` (None: never)."""
    speeds = np.asarray(curve[SPEED_COLUMN], dtype=float)
    reached = np.flatnonzero(speeds >= speed_m_s)  # nan compares False: rollouts with no episode yet
    return int(curve["timesteps"][reached[0]]) if reached.size else None


# --- residual sizes -------------------------------------------------------------------------


class ActionRecorder:
    """An evaluation Recorder that keeps every action the agent sent."""

    def __init__(self) -> None:
        self.actions: list[np.ndarray] = []

    def begin_episode(
        self, env: gym.Env, observation: np.ndarray, info: Mapping[str, Any], label: str
    ) -> None:
        """Nothing to do at reset: an episode's first action comes with its first step."""

    def record_step(
        self,
        env: gym.Env,
        observation: np.ndarray,
        action: np.ndarray,
        reward: float,
        info: Mapping[str, Any],
    ) -> None:
        """Keep a copy of the action."""
        self.actions.append(np.array(action, dtype=float, copy=True))

    def end_episode(self, env: gym.Env) -> None:
        """Nothing to flush."""

    def array(self, action_dim: int) -> np.ndarray:
        """(steps, action_dim) of every recorded action."""
        return np.stack(self.actions) if self.actions else np.zeros((0, action_dim))


@dataclass(frozen=True)
class ResidualSize:
    """How large one residual dimension was over the evaluation episodes, in the env's units."""

    name: str
    """``offset_<leg>`` or ``scale_<leg>``."""
    kind: Literal["offset", "scale"]
    """Offset shift (rad) or relative amplitude change (fraction)."""
    limit: float
    """The size at |a| = 1: max_offset_rad or max_scale_frac."""
    mean_abs: float
    """Mean |a| * limit over all evaluation steps."""
    max_abs: float
    """Max |a| * limit."""
    at_limit_frac: float
    """Fraction of steps with |a| clipped at 1."""

    @property
    def unit(self) -> str:
        """The unit: "rad" for offsets, "frac" for scales."""
        return "rad" if self.kind == "offset" else "frac"

    @property
    def within_limits(self) -> bool:
        """Never at the limit: the policy did not need more room than the env gives it."""
        return self.at_limit_frac == 0.0


def residual_sizes(actions: np.ndarray, max_offset_rad: float, max_scale_frac: float) -> list[ResidualSize]:
    """Per dimension of (steps, 8) residual actions (offsets LF..RF, then scales), their sizes."""
    a = np.abs(np.clip(np.asarray(actions, dtype=float), -1.0, 1.0))
    if a.ndim != 2 or a.shape[1] != 2 * len(LEGS) or a.shape[0] == 0:
        raise ValueError(f"need (steps >= 1, {2 * len(LEGS)}) residual actions, got shape {a.shape}")
    sizes = []
    for i in range(a.shape[1]):
        kind: Literal["offset", "scale"] = "offset" if i < len(LEGS) else "scale"
        limit = max_offset_rad if kind == "offset" else max_scale_frac
        column = a[:, i]
        sizes.append(
            ResidualSize(
                name=f"{kind}_{LEGS[i % len(LEGS)]}",
                kind=kind,
                limit=float(limit),
                mean_abs=float(column.mean() * limit),
                max_abs=float(column.max() * limit),
                at_limit_frac=float(np.mean(column >= AT_LIMIT)),
            )
        )
    return sizes


# --- the comparison -------------------------------------------------------------------------


@dataclass(frozen=True)
class Targets:
    """What the residual policy should achieve against the hand-tuned CPG."""

    min_speed_gain_pct: float = 20.0
    """Mean forward speed at least this much above the CPG's."""
    max_cot_change_pct: float | None = None
    """Cost of transport at most this much above the CPG's; None reports the change unjudged."""


@dataclass(frozen=True)
class Check:
    """One line of the report: what was measured, against what, and whether it was met."""

    text: str
    met: bool | None
    """None: reported without a target."""

    @property
    def line(self) -> str:
        """The text, then ": met" / ": not met" when there is a target."""
        return self.text if self.met is None else f"{self.text}: {'met' if self.met else 'not met'}"


@dataclass(frozen=True)
class ComparisonResult:
    """Every agent's evaluation episodes and summary, and the target checks."""

    rows: list[dict[str, Any]]
    """One row per (agent, seed), as cpg_env.evaluation.evaluate writes them."""
    summary: dict[str, dict[str, tuple[float, float]]]
    """Agent -> metric -> (mean, std) over seeds."""
    agents: tuple[str, ...]
    """Agent names in evaluation order."""
    gait: str
    seeds: tuple[int, ...]
    episode_s: float
    warmup_s: float
    residual_run: Path
    direct_run: Path | None
    trained_on: dict[str, str]
    """Trained agent -> the gait (or multi-gait label) it was trained on."""
    residual_sizes: tuple[ResidualSize, ...]
    curves: dict[str, Curve]
    """Trained agent -> its learning curve (only runs that have a progress.csv)."""
    steps_to_cpg_speed: dict[str, int | None]
    """Trained agent -> env steps until its training speed reached the CPG's evaluation speed."""
    speed_gain_pct: float
    """Residual over CPG mean speed, in % of the CPG's."""
    cot_change_pct: float
    """Residual vs CPG mean cost of transport, in % of the CPG's (negative: cheaper)."""
    falls: dict[str, int]
    """Agent -> episodes that ended in a fall."""
    kept: dict[str, int]
    """Agent -> episodes that kept the gait (:func:`cpg_env.evaluation.gait_kept`)."""
    first_episodes: dict[str, Episode]
    """Agent -> its first seed's (trace, extras), for the footfall diagram."""
    checks: tuple[Check, ...]

    def mean(self, agent: str, key: str) -> float:
        """An agent's mean of one metric over seeds."""
        return self.summary[agent][key][0]

    @property
    def all_targets_met(self) -> bool:
        """Every check that has a target is met."""
        return all(c.met for c in self.checks if c.met is not None)


def percent_change(value: float, reference: float) -> float:
    """100 * (value - reference) / reference; nan where the reference is not a finite positive
    number (a gain over a robot that stands still or walks backwards means nothing)."""
    if not (math.isfinite(reference) and reference > 0.0) or math.isnan(value):
        return math.nan
    return 100.0 * (value - reference) / reference


def _evaluation_gait(env_cfg: EnvConfig, gait: str | None, run: Path) -> str:
    if gait is not None:
        return gait
    if env_cfg.multi_gait:
        raise ValueError(
            f"{run.name} was trained on several gaits {list(env_cfg.multi_gait)}; pass the gait to evaluate"
        )
    return env_cfg.gait


def baseline_env_kwargs(env_cfg: EnvConfig) -> dict[str, Any]:
    """A residual run's env settings for the baselines, less the ones each baseline pins."""
    # The baselines run in the residual run's env (reward weights, health limits, noise), so
    # that "cpg" is exactly the residual policy at a = 0.
    return {k: v for k, v in env_cfg.env_kwargs().items() if k not in AGENT_FIXED_KEYS}


def _cpg_rows(
    env_cfg: EnvConfig, episode: Mapping[str, Any], seeds: Sequence[int], warmup_s: float
) -> list[dict[str, Any]]:
    """The hand-tuned CPG's evaluation rows in a residual run's env settings."""
    return evaluate(
        CPGBaseline(), baseline_env_kwargs(env_cfg) | dict(episode), len(seeds), seeds, warmup_s=warmup_s
    ).rows


def _trained_label(agent: ResidualPolicyAgent) -> str:
    env_cfg = agent.config.env if agent.config is not None else None
    if env_cfg is None:
        return "?"
    return "multi-" + "-".join(env_cfg.multi_gait) if env_cfg.multi_gait else env_cfg.gait


def load_trained(path: Path, action_mode: str, device: str) -> ResidualPolicyAgent:
    agent = load_policy_folder(path, device=device)
    if agent.config is None:
        raise ValueError(f"{path} has no config.yaml beside its checkpoint; cannot tell its env settings")
    if agent.config.env.action_mode != action_mode:
        raise ValueError(
            f"{path} was trained with action_mode={agent.config.env.action_mode!r}, expected {action_mode!r} "
            "(the residual run comes first, PPO from scratch goes in direct_run / --direct)"
        )
    return agent


def _fmt_pct(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:+.1f} %"


def _steps_text(name: str, steps: int | None, curve: Curve) -> str:
    trained = int(curve["timesteps"][-1]) if curve["timesteps"].size else 0
    return f"{name} {steps:,}" if steps is not None else f"{name} not reached in {trained:,}"


def _checks(
    result_means: Mapping[str, Mapping[str, tuple[float, float]]],
    falls: Mapping[str, int],
    kept: Mapping[str, int],
    n_episodes: int,
    sizes: Sequence[ResidualSize],
    curves: Mapping[str, Curve],
    steps: Mapping[str, int | None],
    targets: Targets,
) -> tuple[Check, ...]:
    """The report's lines, stated plainly."""
    speed = {a: s["mean_speed_m_s"][0] for a, s in result_means.items()}
    cot = {a: s["cost_of_transport"][0] for a, s in result_means.items()}
    gain = percent_change(speed[RESIDUAL], speed[CPG])
    cot_change = percent_change(cot[RESIDUAL], cot[CPG])
    checks = [
        Check(
            f"residual speed {_fmt_pct(gain)} over hand-tuned CPG, {speed[RESIDUAL]:.3f} vs {speed[CPG]:.3f} m/s "
            f"(target ≥ {targets.min_speed_gain_pct:g} %)",
            bool(math.isfinite(gain) and gain >= targets.min_speed_gain_pct),
        ),
        Check(
            f"residual cost of transport {_fmt_pct(cot_change)} vs hand-tuned CPG, {cot[RESIDUAL]:.2f} vs "
            f"{cot[CPG]:.2f} "
            + (
                "(lower is better; no target)"
                if targets.max_cot_change_pct is None
                else f"(target ≤ {targets.max_cot_change_pct:+g} %)"
            ),
            None
            if targets.max_cot_change_pct is None
            else bool(math.isfinite(cot_change) and cot_change <= targets.max_cot_change_pct),
        ),
        Check(
            f"residual falls {falls[RESIDUAL]}/{n_episodes} vs hand-tuned CPG {falls[CPG]}/{n_episodes} "
            "(target: no more than the CPG)",
            falls[RESIDUAL] <= falls[CPG],
        ),
        Check(
            f"residual keeps the gait (every foot entrained, no fall, walks without flight) on "
            f"{kept[RESIDUAL]}/{n_episodes} episodes vs hand-tuned CPG {kept[CPG]}/{n_episodes} "
            "(target: at least 80 % of episodes)",
            enough_seeds(kept[RESIDUAL], n_episodes),
        ),
    ]
    at_limit = [s for s in sizes if not s.within_limits]
    largest = {
        kind: max((s for s in sizes if s.kind == kind), key=lambda s: s.max_abs)
        for kind in ("offset", "scale")
    }
    extent = "; ".join(
        f"largest {kind} {s.name} {s.max_abs:.3f} of {s.limit:g} {s.unit}" for kind, s in largest.items()
    )
    if at_limit:
        where = ", ".join(f"{s.name} ({100 * s.at_limit_frac:.0f} % of steps)" for s in at_limit)
        checks.append(Check(f"residuals at their limit on {where} ({extent}; target: within limits)", False))
    else:
        checks.append(Check(f"residuals within their limits on all {len(sizes)} dimensions ({extent})", True))
    if DIRECT in speed:
        checks.append(
            Check(
                f"PPO from scratch speed {_fmt_pct(percent_change(speed[DIRECT], speed[CPG]))} vs hand-tuned "
                f"CPG, {speed[DIRECT]:.3f} m/s; falls {falls[DIRECT]}/{n_episodes}",
                None,
            )
        )
    if curves:
        reached = "; ".join(_steps_text(name, steps[name], curve) for name, curve in curves.items())
        checks.append(
            Check(
                f"env steps until the training speed (stochastic training episodes, progress.csv) reached "
                f"the hand-tuned CPG's {speed[CPG]:.3f} m/s: {reached}",
                None,
            )
        )
    return tuple(checks)


def compare(
    residual_run: str | Path,
    *,
    direct_run: str | Path | None = None,
    gait: str | None = None,
    seeds: Iterable[int] = DEFAULT_SEEDS,
    episode_s: float = 20.0,
    warmup_s: float | None = None,
    targets: Targets | None = None,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
    device: str = "cpu",
    recorder: Recorder | None = None,
) -> ComparisonResult:
    """Evaluate the residual policy, the hand-tuned CPG, the sine gait and PPO from scratch, and check targets.

    ``residual_run`` / ``direct_run``: run folders, checkpoint .zips or shipped policy folders.
    ``gait`` defaults to the residual run's gait; ``warmup_s`` to min(2 s, episode_s / 4).
    ``recorder`` (e.g. a Rerun logger) sees each agent's first-seed episode.
    """
    targets = targets or Targets()
    residual_run = Path(residual_run)
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("compare needs at least one evaluation seed")
    if episode_s <= 0:
        raise ValueError(f"episode_s must be > 0, got {episode_s}")
    warmup = default_warmup_s(episode_s) if warmup_s is None else float(warmup_s)

    residual = load_trained(residual_run, "residual", device)
    residual_env = residual.config.env
    gait = _evaluation_gait(residual_env, gait, residual_run)
    episode = {"gait": gait, "time_limit_s": float(episode_s)}
    shared = baseline_env_kwargs(residual_env)

    actions = ActionRecorder()
    runs: list[tuple[Any, dict[str, Any], ActionRecorder | None]] = [
        (NamedAgent(residual, RESIDUAL, residual_env.env_kwargs()), episode, actions),
        (CPGBaseline(), shared | episode, None),
        (SineBaseline(), shared | episode, None),
    ]
    trained = {RESIDUAL: residual_run}
    trained_on = {RESIDUAL: _trained_label(residual)}
    if direct_run is not None:
        direct_run = Path(direct_run)
        direct = load_trained(direct_run, "direct", device)
        runs.append((NamedAgent(direct, DIRECT, direct.config.env.env_kwargs()), episode, None))
        trained[DIRECT] = direct_run
        trained_on[DIRECT] = _trained_label(direct)

    rows: list[dict[str, Any]] = []
    summary: dict[str, dict[str, tuple[float, float]]] = {}
    first_episodes: dict[str, Episode] = {}
    for agent, env_kwargs, hook in runs:
        result = evaluate(
            agent,
            env_kwargs,
            len(seeds),
            seeds,
            warmup_s=warmup,
            recorder=hook,
            on_episode=on_episode,
            keep_episodes=True,
        )
        rows.extend(result.rows)
        summary[result.rows[0]["agent"]] = result.summary
        first_episodes[result.rows[0]["agent"]] = result.episodes[0]
        if recorder is not None:
            # One more run of the first seed: every agent acts deterministically, so it is the
            # table's episode, and the action recorder above keeps seeing only its own.
            evaluate(agent, env_kwargs, 1, seeds[:1], warmup_s=warmup, recorder=recorder)

    falls = {name: int(sum(float(r["fell"]) for r in rows if r["agent"] == name)) for name in summary}
    kept = {name: sum(gait_kept(r, gait) for r in rows if r["agent"] == name) for name in summary}
    sizes = residual_sizes(
        actions.array(2 * len(LEGS)), residual_env.max_offset_rad, residual_env.max_scale_frac
    )
    curves = learning_curves(
        {name: path for name, path in trained.items() if (run_folder(path) / PROGRESS_FILE).is_file()}
    )
    cpg_speed = summary[CPG]["mean_speed_m_s"][0]
    steps = {name: steps_to_reach(curve, cpg_speed) for name, curve in curves.items()}
    return ComparisonResult(
        rows=rows,
        summary=summary,
        agents=tuple(summary),
        gait=gait,
        seeds=seeds,
        episode_s=float(episode_s),
        warmup_s=warmup,
        residual_run=residual_run,
        direct_run=direct_run,
        trained_on=trained_on,
        residual_sizes=tuple(sizes),
        curves=curves,
        steps_to_cpg_speed=steps,
        speed_gain_pct=percent_change(summary[RESIDUAL]["mean_speed_m_s"][0], cpg_speed),
        cot_change_pct=percent_change(
            summary[RESIDUAL]["cost_of_transport"][0], summary[CPG]["cost_of_transport"][0]
        ),
        falls=falls,
        kept=kept,
        first_episodes=first_episodes,
        checks=_checks(summary, falls, kept, len(seeds), sizes, curves, steps, targets),
    )


# --- deterministic learning curve -----------------------------------------------------------


@dataclass(frozen=True)
class CurvePoint:
    """One checkpoint of a run, evaluated deterministically on the curve's seeds."""

    agent: str
    env_steps: int
    speed_mean_m_s: float
    speed_std_m_s: float
    """Population std over seeds, as the comparison table's."""
    falls: int
    episodes: int
    checkpoint: Path | None
    """The checkpoint .zip; None for step 0 of a residual run, which is the hand-tuned CPG's figure."""
    kept: int | None = None
    """Episodes that kept the gait (:func:`cpg_env.evaluation.gait_kept`); None where the footfalls
    have no CPG cycle to be scored on (direct hip targets)."""

    @property
    def source(self) -> str:
        """Where the figure comes from: the checkpoint's file name, or the CPG stand-in."""
        return self.checkpoint.name if self.checkpoint is not None else "hand-tuned CPG (zero residual)"

    @property
    def row(self) -> dict[str, Any]:
        """The point as a checkpoint_curve.csv row."""
        return {
            "agent": self.agent,
            "env_steps": self.env_steps,
            "speed_mean_m_s": self.speed_mean_m_s,
            "speed_std_m_s": self.speed_std_m_s,
            "falls": self.falls,
            "episodes": self.episodes,
            "kept": "" if self.kept is None else self.kept,
            "source": self.source,
        }


def step_checkpoints(run: str | Path) -> list[tuple[int, Path]]:
    """(env steps, .zip) of every step checkpoint of a run folder, by env steps."""
    folder = run_folder(run) / CHECKPOINT_DIR
    found = [
        (int(match.group(1)), path)
        for path in (folder.iterdir() if folder.is_dir() else ())
        if (match := STEP_CHECKPOINT.fullmatch(path.name))
    ]
    if not found:
        raise FileNotFoundError(f"no step checkpoints (step_<n>.zip) in {folder}")
    return sorted(found)


def _curve_point(
    agent: str, env_steps: int, rows: Sequence[Mapping[str, Any]], checkpoint: Path | None
) -> CurvePoint:
    speeds = np.array([float(r["mean_speed_m_s"]) for r in rows])
    scored = all(math.isfinite(float(r.get("footfall_score", math.nan))) for r in rows)
    return CurvePoint(
        agent=agent,
        env_steps=env_steps,
        speed_mean_m_s=float(speeds.mean()),
        speed_std_m_s=float(speeds.std()),
        falls=int(sum(float(r["fell"]) for r in rows)),
        episodes=len(rows),
        checkpoint=checkpoint,
        kept=sum(gait_kept(r, str(r["gait"])) for r in rows) if scored else None,
    )


def checkpoint_curve(
    run: str | Path,
    *,
    gait: str | None = None,
    seeds: Iterable[int] = DEFAULT_SEEDS[:DEFAULT_CHECKPOINT_SEEDS],
    episode_s: float = 20.0,
    warmup_s: float | None = None,
    cpg_rows: Sequence[Mapping[str, Any]] | None = None,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
    device: str = "cpu",
) -> list[CurvePoint]:
    """Each step checkpoint of a run evaluated deterministically on ``seeds`` (``cpg_rows``: the CPG's, for step 0)."""
    folder = run_folder(run)
    config = load_config(folder / CONFIG_FILE)
    checkpoints = step_checkpoints(folder)
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("checkpoint_curve needs at least one evaluation seed")
    gait = _evaluation_gait(config.env, gait, folder)
    warmup = default_warmup_s(episode_s) if warmup_s is None else float(warmup_s)
    episode = {"gait": gait, "time_limit_s": float(episode_s)}
    mode = config.env.action_mode
    name = RESIDUAL if mode == "residual" else DIRECT

    points = []
    # No checkpoint holds the initial policy. A zero-initialised action head makes a residual run's
    # initial deterministic action exactly 0, i.e. the hand-tuned CPG, so that is its step 0; a
    # direct run (or one without zero_init_action_mean) has no known step 0 and gets none.
    if mode == "residual" and config.ppo.zero_init_action_mean:
        if cpg_rows is None:
            cpg_rows = _cpg_rows(config.env, episode, seeds, warmup)
        if sorted(int(r["seed"]) for r in cpg_rows) != sorted(seeds):
            raise ValueError(f"cpg_rows cover seeds {[r['seed'] for r in cpg_rows]}, not {list(seeds)}")
        points.append(_curve_point(name, 0, cpg_rows, None))
    for env_steps, path in checkpoints:
        agent = load_trained(path, mode, device)
        result = evaluate(
            NamedAgent(agent, name, agent.config.env.env_kwargs()),
            episode,
            len(seeds),
            seeds,
            warmup_s=warmup,
            on_episode=on_episode,
        )
        points.append(_curve_point(name, env_steps, result.rows, path))
    return points


def steps_to_reach_deterministic(points: Sequence[CurvePoint], speed_m_s: float) -> int | None:
    """Env steps of the first point whose mean deterministic speed is >= ``speed_m_s`` (None: never)."""
    return next((p.env_steps for p in points if p.speed_mean_m_s >= speed_m_s), None)


def steps_to_keep_and_reach(points: Sequence[CurvePoint], speed_m_s: float) -> int | None:
    """Env steps of the first *trained* checkpoint that both kept the gait on >= 80 % of its seeds
    and was at least ``speed_m_s`` fast (None: never, or its footfalls cannot be scored)."""
    return next(
        (
            p.env_steps
            for p in points
            if p.checkpoint is not None
            and p.kept is not None
            and enough_seeds(p.kept, p.episodes)
            and p.speed_mean_m_s >= speed_m_s
        ),
        None,
    )


@dataclass(frozen=True)
class CheckpointCurves:
    """The deterministic learning curve of each trained agent of a comparison."""

    points: dict[str, tuple[CurvePoint, ...]]
    """Trained agent -> its points, by env steps."""
    seeds: tuple[int, ...]
    episode_s: float
    cpg_speed_m_s: float
    """The hand-tuned CPG's mean speed on these seeds: the speed each curve has to reach."""
    steps_to_cpg_speed: dict[str, int | None]
    """Trained agent -> env steps of its first point at or above the CPG's speed."""
    steps_to_kept_cpg_speed: dict[str, int | None] = field(default_factory=dict)
    """Trained agent -> env steps of its first checkpoint that kept the gait at the CPG's speed."""

    @property
    def rows(self) -> list[dict[str, Any]]:
        """Every point as a checkpoint_curve.csv row."""
        return [p.row for points in self.points.values() for p in points]


def checkpoint_curves(
    result: ComparisonResult,
    n_seeds: int = DEFAULT_CHECKPOINT_SEEDS,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
    device: str = "cpu",
) -> CheckpointCurves:
    """The deterministic learning curves of a comparison's runs, on its first ``n_seeds`` seeds."""
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be >= 1, got {n_seeds}")
    seeds = tuple(range(result.seeds[0], result.seeds[0] + n_seeds))
    cpg_rows = [r for r in result.rows if r["agent"] == CPG and r["seed"] in seeds]
    if len(cpg_rows) != len(seeds):
        # More curve seeds than the comparison ran: evaluate the CPG on all of them.
        residual_env = load_config(run_folder(result.residual_run) / CONFIG_FILE).env
        episode = {"gait": result.gait, "time_limit_s": result.episode_s}
        cpg_rows = _cpg_rows(residual_env, episode, seeds, result.warmup_s)
    runs = {RESIDUAL: result.residual_run, DIRECT: result.direct_run}
    points = {
        name: tuple(
            checkpoint_curve(
                run,
                gait=result.gait,
                seeds=seeds,
                episode_s=result.episode_s,
                warmup_s=result.warmup_s,
                cpg_rows=cpg_rows if name == RESIDUAL else None,
                on_episode=on_episode,
                device=device,
            )
        )
        for name, run in runs.items()
        if run is not None
    }
    cpg_speed = float(np.mean([float(r["mean_speed_m_s"]) for r in cpg_rows]))
    return CheckpointCurves(
        points=points,
        seeds=seeds,
        episode_s=result.episode_s,
        cpg_speed_m_s=cpg_speed,
        steps_to_cpg_speed={name: steps_to_reach_deterministic(p, cpg_speed) for name, p in points.items()},
        steps_to_kept_cpg_speed={name: steps_to_keep_and_reach(p, cpg_speed) for name, p in points.items()},
    )


# --- report ---------------------------------------------------------------------------------


def _benchmark_column(header: str, shown_as: str | None = None) -> Column:
    column = next(c for c in BENCHMARK_COLUMNS if c.header == header)
    return Column(shown_as or header, column.format)


COMPARISON_COLUMNS: tuple[Column, ...] = (
    Column("description", lambda rows: AGENT_DESCRIPTIONS.get(str(rows[0]["agent"]), "")),
    _benchmark_column("speed (m/s)"),
    _benchmark_column("CoT"),
    _benchmark_column("fell", "falls"),
    _benchmark_column("entrained"),
    Column("footfall score", mean_std("footfall_score", 3)),
    _benchmark_column("touchdowns/cycle LF/LH/RH/RF"),
    _benchmark_column("locking"),
    _benchmark_column("lag err LH/RH/RF (cyc)"),
    _benchmark_column("duty"),
)
"""The comparison table: one line per agent, mean ± std over the evaluation seeds; per-leg cells
are means over seeds. ``entrained`` counts the seeds on which every foot lands once per CPG cycle
at the table's lag; ``footfall score`` is the gait-keeping reward's per-step score before its
weight (1: every foot entrained)."""


def _seed_text(seeds: Sequence[int]) -> str:
    contiguous = len(seeds) > 2 and list(seeds) == list(range(seeds[0], seeds[0] + len(seeds)))
    return f"{seeds[0]}–{seeds[-1]}" if contiguous else ", ".join(map(str, seeds))


def residual_size_table(sizes: Sequence[ResidualSize]) -> str:
    """The residual sizes as a markdown table, one line per action dimension."""
    lines = [
        "| dimension | limit | mean \\|a\\| | max \\|a\\| | at limit (% of steps) | within limit |",
        "|---|---|---|---|---|---|",
    ]
    for s in sizes:
        lines.append(
            f"| {s.name} | {s.limit:g} {s.unit} | {s.mean_abs:.4f} {s.unit} | {s.max_abs:.4f} {s.unit} | "
            f"{100 * s.at_limit_frac:.1f} | {'yes' if s.within_limits else 'no'} |"
        )
    return "\n".join(lines)


def _curve_cell(point: CurvePoint | None) -> str:
    if point is None:
        return "–"
    cell = f"{point.speed_mean_m_s:.3f} ± {point.speed_std_m_s:.3f}, falls {point.falls}/{point.episodes}"
    cell += "" if point.kept is None else f", kept {point.kept}/{point.episodes}"
    return cell if point.checkpoint is not None else f"{cell} (CPG)"


def checkpoint_curve_table(curves: CheckpointCurves) -> str:
    """The deterministic learning curves as a markdown table: env steps × agent."""
    by_key = {(p.agent, p.env_steps): p for points in curves.points.values() for p in points}
    steps = sorted({env_steps for _, env_steps in by_key})
    lines = [
        "| env steps | " + " | ".join(curves.points) + " |",
        "|---|" + "---|" * len(curves.points),
    ]
    for env_steps in steps:
        cells = [_curve_cell(by_key.get((name, env_steps))) for name in curves.points]
        lines.append(f"| {env_steps:,} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _steps_with_falls(points: Sequence[CurvePoint], steps: int) -> str:
    # A policy can be fast over the few seconds before it falls: say so beside the figure.
    point = next(p for p in points if p.env_steps == steps)
    return f"{steps:,}" + (f" (falls {point.falls}/{point.episodes} there)" if point.falls else "")


def _deterministic_steps_text(
    name: str, points: Sequence[CurvePoint], steps: int | None, speed: float
) -> str:
    if steps is None:
        return f"{name} not reached within {points[-1].env_steps:,} steps"
    if points[0].env_steps == steps and points[0].checkpoint is None:
        # Step 0 is the CPG itself, so it "reaches" the CPG by construction; say when training did.
        trained = steps_to_reach_deterministic([p for p in points if p.checkpoint is not None], speed)
        after = (
            _steps_with_falls(points, trained)
            if trained is not None
            else f"none within {points[-1].env_steps:,} steps"
        )
        return f"{name} {steps:,} (step 0 is the hand-tuned CPG itself; first checkpoint at or above it: {after})"
    return f"{name} {_steps_with_falls(points, steps)}"


def deterministic_steps_line(curves: CheckpointCurves) -> str:
    """The report line: env steps until each deterministic curve reached the CPG's speed."""
    reached = "; ".join(
        _deterministic_steps_text(name, points, curves.steps_to_cpg_speed[name], curves.cpg_speed_m_s)
        for name, points in curves.points.items()
    )
    return (
        f"env steps until the deterministic policy (saved checkpoints) reached the hand-tuned CPG's "
        f"{curves.cpg_speed_m_s:.3f} m/s on seeds {_seed_text(curves.seeds)}: {reached}"
    )


def kept_steps_line(curves: CheckpointCurves) -> str:
    """The report line: env steps until each run's checkpoints kept the gait at the CPG's speed."""
    parts = []
    for name, points in curves.points.items():
        steps = curves.steps_to_kept_cpg_speed.get(name)
        if all(p.kept is None for p in points):
            parts.append(f"{name} never scored (direct hip targets run no CPG cycle to keep footfalls on)")
        elif steps is None:
            parts.append(f"{name} not within {points[-1].env_steps:,} steps")
        else:
            parts.append(f"{name} {steps:,}")
    return (
        "env steps until a trained checkpoint both kept the gait (≥ 80 % of seeds) and was as fast as "
        f"the hand-tuned CPG's {curves.cpg_speed_m_s:.3f} m/s: " + "; ".join(parts)
    )


def checkpoint_curve_markdown(curves: CheckpointCurves) -> str:
    """The deterministic learning curves as a report section: how they were made, then the table."""
    step0 = any(p.checkpoint is None for points in curves.points.values() for p in points)
    about_step0 = []
    if step0:
        about_step0.append(
            "Step 0 of the residual run is the hand-tuned CPG on the same seeds: the run was trained with "
            "zero_init_action_mean, so its initial deterministic action is exactly the zero residual."
        )
    if DIRECT in curves.points:
        about_step0.append("PPO from scratch's initial policy was not saved, so it has no step-0 point.")
    lines = [
        "## Deterministic learning curve (checkpoints)",
        "",
        " ".join(
            [
                f"Each saved step checkpoint evaluated like the comparison table (deterministic actions, the "
                f"run's own env settings) on {len(curves.seeds)} seeds ({_seed_text(curves.seeds)}) × "
                f"{curves.episode_s:g} s; checkpoint_curve.csv holds the figures. Cells are speed (m/s) "
                "mean ± std over seeds, and falls.",
                *about_step0,
                "A steps-to-speed figure is resolved only to the spacing of the checkpoints.",
            ]
        ),
        "",
        checkpoint_curve_table(curves),
    ]
    return "\n".join(lines)


def comparison_markdown(result: ComparisonResult, checkpoints: CheckpointCurves | None = None) -> str:
    """The comparison as a markdown report: the table, the target lines, the residual sizes, the checkpoints."""
    runs = f"Residual run: `{result.residual_run.resolve().name}` (trained on {result.trained_on[RESIDUAL]})"
    if result.direct_run is not None:
        runs += f"; PPO from scratch: `{result.direct_run.resolve().name}` (trained on {result.trained_on[DIRECT]})"
    lines = [
        f"# Residual PPO vs baselines: {result.gait}",
        "",
        runs + ".",
        "",
        f"Evaluation: {len(result.seeds)} seeds ({_seed_text(result.seeds)}) × {result.episode_s:g} s on "
        f"{result.gait}, deterministic actions, the same seeds for every agent; gait statistics after "
        f"{result.warmup_s:g} s warm-up. The baselines run in the residual run's env settings. Cells are "
        "mean ± std over seeds; 'falls' counts episodes ended by a fall.",
        "",
        markdown_table(result.rows, group_keys=("agent",), columns=COMPARISON_COLUMNS),
        "",
        "## Targets",
        "",
        *(f"- {check.line}" for check in result.checks),
        *(
            [f"- {deterministic_steps_line(checkpoints)}", f"- {kept_steps_line(checkpoints)}"]
            if checkpoints is not None
            else []
        ),
        "",
        "## Residual sizes",
        "",
        "|a| of the residual policy's actions over all evaluation steps, in the env's units "
        "(offsets: a · max_offset_rad; scales: a · max_scale_frac). A dimension clipped at |a| = 1 "
        "is at its limit.",
        "",
        residual_size_table(result.residual_sizes),
    ]
    if result.curves or checkpoints is not None:
        lines += [
            "",
            "Learning curves (learning_curves.png) show the mean forward speed of recent training episodes "
            "(stochastic actions), against the hand-tuned CPG's evaluation speed"
            + ("; markers are the deterministic checkpoint evaluations below." if checkpoints else "."),
        ]
    if checkpoints is not None:
        lines += ["", checkpoint_curve_markdown(checkpoints)]
    return "\n".join(lines) + "\n"


# --- figures --------------------------------------------------------------------------------


def learning_curve_figure(
    curves: Mapping[str, Curve],
    cpg_speed_m_s: float,
    steps: Mapping[str, int | None] | None = None,
    checkpoints: CheckpointCurves | None = None,
) -> Figure:
    """Training speed and reward of each run against env steps, the CPG's speed, and checkpoint markers."""
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax_speed, ax_reward = fig.subplots(1, 2, sharex=True)
    deterministic = checkpoints.points if checkpoints is not None else {}
    names = list(dict.fromkeys([*curves, *deterministic]))
    for name, curve in curves.items():
        color = f"C{names.index(name)}"
        ax_speed.plot(
            curve["timesteps"],
            curve[SPEED_COLUMN],
            color=color,
            label=f"{name}: stochastic training episodes",
        )
        ax_reward.plot(curve["timesteps"], curve["ep_reward_mean"], color=color, label=name)
        reached = (steps or {}).get(name)
        if reached is not None:
            ax_speed.plot([reached], [cpg_speed_m_s], "o", color=color, ms=6)
    for name, points in deterministic.items():
        ax_speed.errorbar(
            [p.env_steps for p in points],
            [p.speed_mean_m_s for p in points],
            yerr=[p.speed_std_m_s for p in points],
            fmt="D",
            ms=6,
            mfc="white",
            color=f"C{names.index(name)}",
            capsize=3,
            label=f"{name}: deterministic, checkpoints ({len(checkpoints.seeds)} seeds)",
        )
    ax_speed.axhline(
        cpg_speed_m_s, color="black", ls="--", lw=1, label=f"hand-tuned CPG ({cpg_speed_m_s:.3f} m/s)"
    )
    ax_speed.set_ylabel("forward speed (m/s)")
    ax_speed.set_title("forward speed (dot: stochastic curve reaches the CPG's)")
    ax_reward.set_ylabel("episode reward")
    ax_reward.set_title("training-episode reward")
    for ax in (ax_speed, ax_reward):
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    ax_speed.legend(fontsize=8)
    if not curves:
        ax_speed.text(0.5, 0.5, "no progress.csv", transform=ax_speed.transAxes, ha="center")
    return fig


def residual_size_figure(sizes: Sequence[ResidualSize]) -> Figure:
    """Mean and max |residual| per action dimension against its limit (offsets in rad, scales as fraction)."""
    fig = Figure(figsize=(10, 3.8), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, kind, title in zip(
        axes, ("offset", "scale"), ("hip offset shift", "hip amplitude change"), strict=True
    ):
        group = [s for s in sizes if s.kind == kind]
        if not group:
            continue
        x = np.arange(len(group))
        ax.bar(x - 0.2, [s.mean_abs for s in group], 0.4, label="mean |a|")
        bars = ax.bar(x + 0.2, [s.max_abs for s in group], 0.4, label="max |a|")
        limit, unit = group[0].limit, group[0].unit
        ax.axhline(limit, color="tab:red", ls="--", lw=1, label=f"limit {limit:g} {unit}")
        for bar, s in zip(bars, group, strict=True):
            if not s.within_limits:
                ax.annotate(
                    f"{100 * s.at_limit_frac:.0f} % at limit",
                    (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                    ha="center",
                    va="bottom",
                    fontsize=7,
                )
        ax.set_xticks(x, [s.name.split("_", 1)[1] for s in group])
        ax.set_ylim(0, 1.15 * limit if limit > 0 else 1.0)
        ax.set_ylabel(unit)
        ax.set_title(title)
        ax.legend(fontsize=8)
    fig.suptitle("residual sizes over the evaluation episodes")
    return fig


def write_outputs(
    result: ComparisonResult,
    out: str | Path,
    plots: bool = True,
    checkpoints: CheckpointCurves | None = None,
) -> dict[str, Path]:
    """Write comparison.md, comparison.csv, residuals.csv, checkpoint_curve.csv and (``plots``) the figures."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "markdown": out / "comparison.md",
        "csv": write_csv(result.rows, out / "comparison.csv"),
        "residuals_csv": write_csv(
            [
                {
                    "dimension": s.name,
                    "unit": s.unit,
                    "limit": s.limit,
                    "mean_abs": s.mean_abs,
                    "max_abs": s.max_abs,
                    "at_limit_frac": s.at_limit_frac,
                    "within_limits": s.within_limits,
                }
                for s in result.residual_sizes
            ],
            out / "residuals.csv",
        ),
    }
    if checkpoints is not None:
        paths["checkpoint_curve"] = write_csv(checkpoints.rows, out / "checkpoint_curve.csv")
    paths["markdown"].write_text(comparison_markdown(result, checkpoints))
    if plots:
        cpg_speed = result.mean(CPG, "mean_speed_m_s")
        paths["learning_curves"] = save_figure(
            learning_curve_figure(result.curves, cpg_speed, result.steps_to_cpg_speed, checkpoints),
            out / "learning_curves.png",
        )
        paths["residuals"] = save_figure(residual_size_figure(result.residual_sizes), out / "residuals.png")
        # the feet of every agent on the first seed: judge the gait by them, not by the numbers
        footfalls = {name: ep for name, ep in result.first_episodes.items() if name != SINE}
        paths["footfalls"] = save_figure(
            gait_diagram(footfalls, result.gait, start_s=result.warmup_s), out / "footfalls.png"
        )
    return paths


__all__ = [
    "CPG",
    "DEFAULT_CHECKPOINT_SEEDS",
    "DIRECT",
    "RESIDUAL",
    "SINE",
    "ActionRecorder",
    "Check",
    "CheckpointCurves",
    "ComparisonResult",
    "CurvePoint",
    "ResidualSize",
    "Targets",
    "checkpoint_curve",
    "checkpoint_curve_markdown",
    "checkpoint_curve_table",
    "checkpoint_curves",
    "compare",
    "comparison_markdown",
    "deterministic_steps_line",
    "learning_curve_figure",
    "learning_curves",
    "percent_change",
    "read_progress",
    "residual_size_figure",
    "residual_sizes",
    "run_folder",
    "step_checkpoints",
    "steps_to_reach",
    "steps_to_reach_deterministic",
    "write_outputs",
]
