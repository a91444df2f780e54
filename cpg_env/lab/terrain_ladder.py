"""The open-loop gaits on terrain: fall rate and forward speed per gait on each rung of a ladder of
slopes and rough ground (:mod:`cpg_env.core.terrain`), against the same gait on the flat heightfield.

Each (gait, terrain, seed) is one zero-residual episode with the gait's tuned mapping, scored by
:func:`cpg_env.lab.evaluation.evaluate`; the terrain is the env's setting, so every episode of a
rung stands on its own ground, drawn from its seed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import partial
from typing import Any

from cpg_env.batch.executor import Executor, executor_or
from cpg_env.batch.tables import MISSING, Column, group_rows, markdown_table
from cpg_env.core.gaits import check_gaits
from cpg_env.core.terrain import TerrainSettings
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.rollout import default_warmup_s

DEFAULT_GAITS: tuple[str, ...] = ("trot", "pace", "bound", "pronk")
DEFAULT_SLOPES_DEG: tuple[float, ...] = (-10.0, -5.0, 5.0, 10.0)
DEFAULT_ROUGHNESS_M: tuple[float, ...] = (0.01, 0.02, 0.04)


def terrain_ladder(
    slopes_deg: Sequence[float] = DEFAULT_SLOPES_DEG,
    roughness_m: Sequence[float] = DEFAULT_ROUGHNESS_M,
    cell_m: float = TerrainSettings.cell_m,
) -> tuple[TerrainSettings, ...]:
    """The flat heightfield, then each slope, then each roughness (each checked by TerrainSettings)."""
    flat = TerrainSettings("flat", cell_m=cell_m)
    slopes = [TerrainSettings("slope", slope_deg=s, cell_m=cell_m) for s in slopes_deg]
    rough = [TerrainSettings("rough", roughness_m=r, cell_m=cell_m) for r in roughness_m]
    return (flat, *slopes, *rough)


def terrain_label(settings: TerrainSettings) -> str:
    """A short name of the rung: ``flat``, ``slope +5°``, ``rough 0.02 m``, ``steps 0.03/0.4 m``."""
    if settings.kind == "slope":
        return f"slope {settings.slope_deg:+g}°"
    if settings.kind == "rough":
        return f"rough {settings.roughness_m:g} m"
    if settings.kind == "steps":
        return f"steps {settings.step_height_m:g}/{settings.step_length_m:g} m"
    return "flat"


def terrain_episode(
    task: tuple[str, TerrainSettings, int], episode_s: float, env_kwargs: Mapping[str, Any]
) -> dict[str, Any]:
    """One zero-residual episode of (gait, terrain, seed): its speed, fall and gait keeping."""
    gait, terrain, seed = task
    kwargs = dict(env_kwargs) | {"gait": gait, "time_limit_s": episode_s, "terrain": terrain}
    (row,) = evaluate(
        ZeroResidual(name="open_loop"), kwargs, 1, [seed], warmup_s=default_warmup_s(episode_s)
    ).rows
    return {
        "gait": gait,
        "terrain": terrain_label(terrain),
        "seed": seed,
        "speed_m_s": row["mean_speed_m_s"],
        "distance_m": row["distance_m"],
        "duration_s": row["duration_s"],
        "fell": bool(row["fell"]),
        "termination_reason": row["termination_reason"],
        "entrained": bool(row["entrained"]),
    }


def measure_terrain(
    gaits: Sequence[str] = DEFAULT_GAITS,
    terrains: Sequence[TerrainSettings] | None = None,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    episode_s: float = 20.0,
    workers: int = 1,
    env_kwargs: Mapping[str, Any] | None = None,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """One row per (gait, terrain, seed) episode, in that order (terrains: :func:`terrain_ladder`'s),
    run by ``executor`` (left open), else ``workers`` local processes."""
    gaits = check_gaits(gaits)
    terrains = terrain_ladder() if terrains is None else tuple(terrains)
    if not terrains or not all(isinstance(t, TerrainSettings) for t in terrains):
        raise ValueError(f"terrains must be a non-empty sequence of TerrainSettings, got {terrains!r}")
    if not seeds:
        raise ValueError("need at least one seed")
    if not (math.isfinite(episode_s) and episode_s > 0):
        raise ValueError(f"episode_s must be a finite number > 0, got {episode_s!r}")
    tasks = [(g, t, int(s)) for g in gaits for t in terrains for s in seeds]
    run = partial(terrain_episode, episode_s=float(episode_s), env_kwargs=dict(env_kwargs or {}))
    with executor_or(executor, workers) as runner:
        return runner.map(run, tasks)


def terrain_summary(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (gait, terrain), in first-seen order: episodes, falls, the fall rate, the mean speed
    over every episode (a fallen one's up to its fall) and how many kept the gait entrained."""
    summary = []
    for (gait, terrain), group in group_rows(rows, ("gait", "terrain")).items():
        n = len(group)
        falls = sum(bool(r["fell"]) for r in group)
        summary.append(
            {
                "gait": gait,
                "terrain": terrain,
                "n": n,
                "n_fell": falls,
                "fall_rate": falls / n,
                "speed_m_s": sum(float(r["speed_m_s"]) for r in group) / n,
                "n_entrained": sum(bool(r["entrained"]) for r in group),
            }
        )
    return summary


def terrain_markdown(summary: Sequence[Mapping[str, Any]]) -> str:
    """A markdown table of :func:`terrain_summary`: a line per gait, a column per terrain, each
    cell ``falls/n fell, speed``."""

    def cell(terrain: str):
        def fmt(rows: Sequence[Mapping[str, Any]]) -> str:
            found = [p for p in rows if p["terrain"] == terrain]
            if not found:
                return MISSING
            p = found[0]
            return f"{p['n_fell']}/{p['n']} fell, {p['speed_m_s']:+.3f} m/s"

        return fmt

    terrains = dict.fromkeys(p["terrain"] for p in summary)
    columns = [Column(terrain, cell(terrain)) for terrain in terrains]
    return markdown_table(summary, columns, group_keys=("gait",)) + "\n"


__all__ = [
    "DEFAULT_GAITS",
    "DEFAULT_ROUGHNESS_M",
    "DEFAULT_SLOPES_DEG",
    "measure_terrain",
    "terrain_episode",
    "terrain_label",
    "terrain_ladder",
    "terrain_markdown",
    "terrain_summary",
]
