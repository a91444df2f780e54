"""The robustness benchmark's figures: fall rate up each ladder, and recovery after kicks."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from cpg_env.lab.robustness import RECOVERED_WITHIN_CYCLES, ladder
from cpg_env.viz.plots import new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Summary = Sequence[Mapping[str, Any]]


def _ordered(summary: Summary, key: str) -> list[Any]:
    return list(dict.fromkeys(r[key] for r in summary))


def fall_rate_figure(summary: Summary, gait: str) -> Figure:
    """One panel per ladder: each agent's fall rate on ``gait`` against the rung, with its 95 %
    Wilson interval as a band."""
    rows = [r for r in summary if r["gait"] == gait]
    ladders, agents = _ordered(rows, "ladder"), _ordered(rows, "agent")
    columns = min(3, max(1, len(ladders)))
    n_rows = -(-max(1, len(ladders)) // columns)
    fig = new_figure(figsize=(4.0 * columns, 3.0 * n_rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(n_rows, columns, sharey=True, squeeze=False).ravel())
    for ax in axes[len(ladders) :]:
        ax.set_visible(False)
    for ax, name in zip(axes, ladders, strict=False):
        for agent in agents:
            points = sorted((r["value"], r) for r in rows if r["ladder"] == name and r["agent"] == agent)
            if not points:
                continue
            x = [v for v, _ in points]
            ax.plot(x, [r["fall_rate"] for _, r in points], marker="o", label=agent)
            low, high = [r["fall_rate_low"] for _, r in points], [r["fall_rate_high"] for _, r in points]
            ax.fill_between(x, low, high, alpha=0.15)
        ax.set_xlabel(f"{name} ({ladder(name).unit})")
        ax.set_ylim(-0.03, 1.03)
    for ax in axes[::columns]:
        ax.set_ylabel("fall rate (95 % interval)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{gait}: falls up each ladder")
    return fig


def recovery_figure(summary: Summary) -> Figure:
    """One panel per gait: the share of kicks after which each agent's feet were entrained again
    within :data:`RECOVERED_WITHIN_CYCLES` cycles, against the kick's size."""
    rows = [r for r in summary if r["ladder"] == "kick" and r["kicks_scored"]]
    gaits, agents = _ordered(rows, "gait"), _ordered(rows, "agent")
    fig = new_figure(figsize=(3.2 * max(1, len(gaits)), 3.2), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, max(1, len(gaits)), sharey=True))
    for ax, gait in zip(axes, gaits, strict=False):
        for agent in agents:
            points = sorted(
                (r["value"], r["recovered_share"]) for r in rows if r["gait"] == gait and r["agent"] == agent
            )
            if points:
                ax.plot(*zip(*points, strict=True), marker="o", label=agent)
        ax.set_title(gait)
        ax.set_xlabel("kick (m/s)")
        ax.set_ylim(-0.03, 1.03)
    axes[0].set_ylabel(f"kicks recovered within {RECOVERED_WITHIN_CYCLES:g} cycles")
    axes[0].legend(fontsize=7)
    return fig


__all__ = ["fall_rate_figure", "recovery_figure"]
