"""Residual PPO against the baselines on one gait: evaluation and the issue's targets.

:func:`compare` evaluates, on the same gait and the same evaluation seeds,

- ``residual_ppo``: the trained residual policy (in the env settings it was trained with);
- ``cpg``: the hand-tuned CPG, i.e. the zero residual (in the residual run's env settings);
- ``sine``: the procedural sine gait (likewise);
- ``direct_ppo``: PPO from scratch on the hip targets, if a direct run is given (in its own settings),

and checks the targets: the residual's speed gain over the hand-tuned CPG, its change in cost of
transport, no more falls than the CPG, and how large the residuals it sends are against their
limits. Learning curves come from each run's ``progress.csv`` (agents/analysis/curves.py); the
deterministic learning curve of the saved checkpoints is agents/analysis/checkpoint_curve.py's, the report
(comparison.md) agents/analysis/report.py's and its figures agents/analysis/figures.py's.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from agents.analysis.baselines import CPGBaseline, SineBaseline
from agents.analysis.curves import Curve, learning_curves, steps_to_reach
from agents.config import EnvConfig
from agents.residual_ppo import ResidualPolicyAgent
from agents.runs import PROGRESS_FILE, load_agent, run_folder
from cpg_env.lab.benchmark import enough_seeds, gait_kept
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.metrics import LEGS
from cpg_env.lab.rollout import AGENT_FIXED_KEYS, NamedAgent, Recorder, default_warmup_s
from cpg_env.viz.plots import Episode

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
    """One row per (agent, seed), as cpg_env.lab.evaluation.evaluate writes them."""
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
    """Agent -> episodes that kept the gait (:func:`cpg_env.lab.evaluation.gait_kept`)."""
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


def evaluation_gait(env_cfg: EnvConfig, gait: str | None, run: Path) -> str:
    """The gait to evaluate a run on: ``gait``, else the one it was trained on (a multi-gait run needs ``gait``)."""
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


def cpg_rows_in(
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

    ``residual_run`` / ``direct_run``: run folders, checkpoint folders or shipped policy folders.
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

    residual = load_agent(residual_run, device, action_mode="residual")
    residual_env = residual.config.env
    gait = evaluation_gait(residual_env, gait, residual_run)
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
        direct = load_agent(direct_run, device, action_mode="direct")
        runs.append((NamedAgent(direct, DIRECT, direct.task_env_kwargs()), episode, None))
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


__all__ = [
    "AGENT_DESCRIPTIONS",
    "CPG",
    "DEFAULT_SEEDS",
    "DIRECT",
    "RESIDUAL",
    "SINE",
    "ActionRecorder",
    "Check",
    "ComparisonResult",
    "ResidualSize",
    "Targets",
    "baseline_env_kwargs",
    "compare",
    "cpg_rows_in",
    "evaluation_gait",
    "percent_change",
    "residual_sizes",
]
