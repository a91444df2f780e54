"""The deterministic learning curve: each saved step checkpoint of a run evaluated like the
comparison's agents (deterministic actions, the run's own env settings) on a few seeds."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.analysis.comparison import (
    CPG,
    DEFAULT_SEEDS,
    DIRECT,
    RESIDUAL,
    ComparisonResult,
    cpg_rows_in,
    evaluation_gait,
)
from agents.config import load_config
from agents.runs import CONFIG_FILE, load_agent, run_folder, step_checkpoints
from cpg_env.lab.benchmark import enough_seeds, gait_kept
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.rollout import NamedAgent, default_warmup_s

DEFAULT_CHECKPOINT_SEEDS = 3
"""Seeds per checkpoint of the deterministic learning curve (the comparison's first ones)."""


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
    """The checkpoint folder; None for step 0 of a residual run, which is the hand-tuned CPG's figure."""
    kept: int | None = None
    """Episodes that kept the gait (:func:`cpg_env.lab.evaluation.gait_kept`); None where the footfalls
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
    gait = evaluation_gait(config.env, gait, folder)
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
            cpg_rows = cpg_rows_in(config.env, episode, seeds, warmup)
        if sorted(int(r["seed"]) for r in cpg_rows) != sorted(seeds):
            raise ValueError(f"cpg_rows cover seeds {[r['seed'] for r in cpg_rows]}, not {list(seeds)}")
        points.append(_curve_point(name, 0, cpg_rows, None))
    for env_steps, path in checkpoints:
        agent = load_agent(path, device, action_mode=mode)
        result = evaluate(
            NamedAgent(agent, name, agent.task_env_kwargs()),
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
        cpg_rows = cpg_rows_in(residual_env, episode, seeds, result.warmup_s)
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


__all__ = [
    "DEFAULT_CHECKPOINT_SEEDS",
    "CheckpointCurves",
    "CurvePoint",
    "checkpoint_curve",
    "checkpoint_curves",
    "steps_to_keep_and_reach",
    "steps_to_reach_deterministic",
]
