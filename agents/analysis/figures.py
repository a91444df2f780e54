"""The comparison's figures: learning curves against the CPG's speed, and the residual sizes."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from agents.analysis.checkpoint_curve import CheckpointCurves
from agents.analysis.comparison import ResidualSize
from agents.analysis.curves import SPEED_COLUMN, Curve
from cpg_env.viz.plots import new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def learning_curve_figure(
    curves: Mapping[str, Curve],
    cpg_speed_m_s: float,
    steps: Mapping[str, int | None] | None = None,
    checkpoints: CheckpointCurves | None = None,
) -> Figure:
    """Training speed and reward of each run against env steps, the CPG's speed, and checkpoint markers."""
    fig = new_figure(figsize=(11, 4.2), layout="constrained")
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
    fig = new_figure(figsize=(10, 3.8), layout="constrained")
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


__all__ = ["learning_curve_figure", "residual_size_figure"]
