"""Figures for the gait benchmark and the sweeps: gait diagrams, speed and cost-of-transport bars,
transitions, parameter sweeps.

Built on :class:`matplotlib.figure.Figure` directly rather than pyplot, so no global figure state
or GUI backend is involved; every function returns the Figure, and :func:`save_figure` writes it.
matplotlib comes with the ``viz`` extra: it is imported when a figure is drawn, so this module
imports on the base install and a figure function without it says which extra to install.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cpg_env.core.extras import require
from cpg_env.core.robot import HIP_RANGE_RAD
from cpg_env.lab.metrics import (
    DEFAULT_CONTACT_DEBOUNCE_S,
    LEGS,
    EpisodeTrace,
    FootfallFidelity,
    footfall_marks,
)
from cpg_env.lab.rollout import RolloutExtras
from cpg_env.lab.sweeps import PARAM_LABELS, PARAM_NOTES, SweepPoint
from cpg_env.lab.transitions import TransitionResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Episode = tuple[EpisodeTrace, RolloutExtras]


def new_figure(**kwargs: Any) -> Figure:
    """A new matplotlib Figure (no pyplot), or the error naming the ``viz`` extra."""
    return require("matplotlib.figure", extra="viz", needed_by="drawing a figure").Figure(**kwargs)


def save_figure(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Write ``fig`` as a PNG (parent folders created) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) index pairs of the True runs of a 1-D bool array, end exclusive."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2], edges[1::2], strict=True))


def _fidelity_text(fidelity: FootfallFidelity | None, target: Sequence[float]) -> str:
    """The legend beside a footfall diagram: per leg touchdowns per cycle, locking and lag."""
    if fidelity is None:
        return "too short to score"
    lines = ["leg  td/cyc  lock  lag (table)"]
    for i, leg in enumerate(LEGS):
        # the lag beside its table value, not wrapped apart from it: 0.999 behind a 0.0 reads -0.00
        near = target[i] - target[0] + fidelity.lag_error[i]
        lag = "  –  " if not math.isfinite(near) else f"{near:.2f}"
        mark = "" if fidelity.leg_entrained[i] else "  ✗"
        lines.append(
            f"{leg}   {fidelity.touchdowns_per_cycle[i]:5.2f}  {fidelity.locking[i]:4.2f}  {lag} ({target[i]:.2f}){mark}"
        )
    if not fidelity.order_kept:
        lines.append("split pair out of order ✗")
    lines.append("entrained" if fidelity.entrained else "NOT entrained")
    return "\n".join(lines)


def _rhythm_text(extras: RolloutExtras) -> str:
    if extras.generator is None or not math.isfinite(extras.frequency_hz):
        return "no generator (direct hip targets)"
    return f"{extras.frequency_hz:.2f} Hz, {extras.generator}"


def gait_diagram(
    episodes: Mapping[str, Episode],
    gait: str,
    *,
    start_s: float = 2.0,
    span_s: float = 4.0,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
    titles: Mapping[str, str] | None = None,
) -> Figure:
    """Footfall diagram of one gait, one panel per agent: a row per leg, black while in contact.

    Each panel is labelled with its key in ``episodes`` and titled with ``titles[key]`` where
    given: who drove the robot (:func:`cpg_env.lab.baselines.agent_title`: the hand-tuned CPG, the
    sine table, or a trained policy by its run), since a residual policy's feet run on the same CPG.

    Light grey under the black bars is the raw touch-sensor signal (its flicker is what the
    debouncing removes). Dotted lines mark the CPG's cycles (the oscillator passing phase 0), and a
    red tick on each leg's row where the table puts its footfall, one cycle after another, counted
    from LF's mean touchdown phase: in an entrained gait every black bar starts at a tick. Beside
    each panel: the footfall fidelity from ``start_s`` to the episode's end (touchdowns per CPG
    cycle, phase locking, lag behind LF against the table, ✗ on a leg that is not entrained).
    """
    names = list(episodes)
    if not names:
        raise ValueError("episodes is empty; nothing to draw")
    fig = new_figure(figsize=(12, 1.0 + 1.4 * len(names)), layout="constrained")
    axes = fig.subplots(len(names), 1, squeeze=False, sharex=True)[:, 0]
    n_legs = len(LEGS)
    for ax, name in zip(axes, names, strict=True):
        trace, extras = episodes[name]
        t = trace.t_s
        # The window starts after the warm-up, unless the episode ended before that.
        t0 = min(start_s, max(float(t[-1]) - span_s, 0.0))
        t1 = t0 + span_s
        window = (t >= t0) & (t <= t1)
        dt = extras.control_dt_s
        target = [extras.gait_table[leg] for leg in LEGS]
        marks = footfall_marks(trace, target, dt, t0, contact_debounce_s)
        contacts, fidelity, starts, due_per_leg = (
            marks.stance,
            marks.fidelity,
            marks.cycle_starts,
            marks.table_touchdowns,
        )
        for c in starts[(starts >= t0) & (starts <= t1)]:
            ax.axvline(c, color="tab:blue", lw=0.6, ls=":")
        for leg in range(n_legs):
            y = n_legs - 1 - leg  # LF on top, as the tables are read
            for a, b in _runs(trace.contacts[window, leg]):
                ax.broken_barh([(t[window][a], (b - a) * dt)], (y - 0.1, 0.2), color="0.8")
            for a, b in _runs(contacts[window, leg]):
                ax.broken_barh([(t[window][a], (b - a) * dt)], (y - 0.35, 0.7), color="black")
            due = due_per_leg[leg][(due_per_leg[leg] >= t0) & (due_per_leg[leg] <= t1)]
            if due.size:
                ax.plot(due, np.full(due.shape, y + 0.45), "v", color="tab:red", ms=4)
        if trace.fell and t[-1] <= t1:
            ax.axvline(t[-1], color="tab:red", lw=2)
            ax.text(t[-1], n_legs - 0.45, " fell", color="tab:red", va="top")
        ax.set_yticks(range(n_legs), list(reversed(LEGS)))
        ax.set_ylim(-0.6, n_legs - 0.3)
        ax.set_xlim(t0, t1)
        ax.set_ylabel(name)
        if titles is not None and name in titles:
            ax.set_title(titles[name], loc="left", fontsize=9)
        ax.text(
            1.01,
            0.5,
            f"{_fidelity_text(fidelity, target)}\n{_rhythm_text(extras)}",
            transform=ax.transAxes,
            va="center",
            family="monospace",
            fontsize=7.5,
        )
    axes[-1].set_xlabel("time (s)   dotted: CPG cycle starts; red ticks: where the table puts each footfall")
    fig.suptitle(f"{gait}: foot contacts (black = stance), counted on the CPG's cycle")
    return fig


def grouped_bars(
    rows: Sequence[Mapping[str, Any]],
    key: str,
    *,
    ylabel: str,
    gaits: Sequence[str] | None = None,
    agents: Sequence[str] | None = None,
    log_scale: bool = False,
) -> Figure:
    """Mean ± std of ``key`` per gait (groups) and agent (bars); notes falls and infinite values."""
    gaits = list(dict.fromkeys(r["gait"] for r in rows)) if gaits is None else list(gaits)
    agents = list(dict.fromkeys(r["agent"] for r in rows)) if agents is None else list(agents)
    fig = new_figure(
        figsize=(max(6.0, 1.1 * len(gaits) * max(1, len(agents)) / 2 + 2), 4.2), layout="constrained"
    )
    ax = fig.subplots()
    width = 0.8 / max(1, len(agents))
    x = np.arange(len(gaits))
    for j, agent in enumerate(agents):
        means, stds, notes = [], [], []
        for gait in gaits:
            group = [r for r in rows if r["gait"] == gait and r["agent"] == agent]
            values = np.array([float(r.get(key, math.nan)) for r in group])
            finite = values[np.isfinite(values)]
            means.append(finite.mean() if finite.size else math.nan)
            stds.append(finite.std() if finite.size else 0.0)
            note = []
            n_fell = int(sum(float(r.get("fell", 0.0)) for r in group))
            if n_fell:
                note.append(f"fell {n_fell}/{len(group)}")
            n_inf = int(np.sum(np.isinf(values)))
            if n_inf:
                note.append(f"∞ ×{n_inf}")
            notes.append(", ".join(note))
        pos = x + (j - (len(agents) - 1) / 2) * width
        bars = ax.bar(pos, np.nan_to_num(means, nan=0.0), width, yerr=stds, capsize=3, label=agent)
        for bar, note in zip(bars, notes, strict=True):
            if note:
                # At the foot of the axes, so a missing (all-infinite) bar still gets its note.
                ax.annotate(
                    note,
                    (bar.get_x() + bar.get_width() / 2, 0.02),
                    xycoords=("data", "axes fraction"),
                    rotation=90,
                    fontsize=7,
                    ha="center",
                    va="bottom",
                )
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xticks(x, gaits, rotation=30, ha="right")
    ax.set_ylabel(ylabel)
    if log_scale:
        ax.set_yscale("log")
    ax.legend()
    ax.set_title(f"{ylabel} per gait (mean ± std over seeds)")
    return fig


def speed_bars(rows: Sequence[Mapping[str, Any]], **kwargs: Any) -> Figure:
    """Mean forward speed per gait and agent."""
    return grouped_bars(rows, "mean_speed_m_s", ylabel="speed (m/s)", **kwargs)


def cost_of_transport_bars(rows: Sequence[Mapping[str, Any]], **kwargs: Any) -> Figure:
    """Cost of transport per gait and agent (log scale; going nowhere is infinite, noted on the bar)."""
    return grouped_bars(rows, "cost_of_transport", ylabel="cost of transport", log_scale=True, **kwargs)


def transition_figure(result: TransitionResult, *, around_s: float = 1.5) -> Figure:
    """Hip targets around each switch, one row per agent and one column per switch."""
    names = list(result.episodes)
    switches = result.plan.switches
    fig = new_figure(figsize=(4.0 * len(switches), 2.4 * len(names)), layout="constrained")
    axes = fig.subplots(len(names), len(switches), squeeze=False, sharey=True)
    for i, name in enumerate(names):
        trace, extras = result.episodes[name]
        for j, switch in enumerate(switches):
            ax = axes[i, j]
            window = np.abs(trace.t_s - switch.time_s) <= around_s
            if np.any(window):
                for leg, label in enumerate(LEGS):
                    ax.plot(
                        trace.t_s[window], extras.hip_targets_rad[window, leg], ".-", ms=3, lw=1, label=label
                    )
            else:
                ax.text(0.5, 0.5, "not reached (fell)", transform=ax.transAxes, ha="center")
            ax.axvline(switch.time_s, color="black", ls="--", lw=0.8)
            # the servos' reach: a target beyond it acts as clipped, and a diverging CPG chain
            # would otherwise squash every other agent's rows to a line
            ax.set_ylim(1.1 * HIP_RANGE_RAD[0], 1.1 * HIP_RANGE_RAD[1])
            ax.set_title(f"{name}: → {switch.gait.name} at {switch.time_s:g} s", fontsize=9)
            if j == 0:
                ax.set_ylabel("hip target (rad)")
            if i == len(names) - 1:
                ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=7, ncols=2)
    return fig


def sweep_figure(points: Sequence[SweepPoint], param: str, episode_s: float | None = None) -> Figure:
    """Mean speed and cost of transport against the parameter, error bars = std over seeds.

    Filled markers are values entrained on at least 4 of 5 seeds (every foot once per CPG cycle
    at the table's lag), hollow ones are not, so a fast point that is no longer the gait shows as
    such; large open circles flag values where some seed fell. The CoT panel leaves out episodes
    that made no forward progress (their CoT is infinite) and says how many in its legend.
    """
    fig = new_figure(figsize=(11, 4.2), layout="constrained")
    ax_speed, ax_cot = fig.subplots(1, 2, sharex=True)
    gaits = list(dict.fromkeys(p.gait for p in points))
    for index, gait in enumerate(gaits):
        ps = [p for p in points if p.gait == gait]
        x = np.array([p.value for p in ps])
        color = f"C{index}"
        ax_speed.errorbar(
            x,
            [p.speed_mean_m_s for p in ps],
            yerr=[p.speed_std_m_s for p in ps],
            color=color,
            capsize=3,
            label=f"{gait} (filled: entrained)",
        )
        entrained = np.array([p.n_entrained >= 0.8 * p.n_seeds for p in ps])
        speeds = np.array([p.speed_mean_m_s for p in ps])
        ax_speed.plot(x[entrained], speeds[entrained], "o", color=color)
        ax_speed.plot(x[~entrained], speeds[~entrained], "o", color=color, markerfacecolor="white")
        stuck = sum(p.n_no_progress for p in ps)
        label = f"{gait} ({stuck} episodes without progress left out)" if stuck else gait
        ax_cot.errorbar(
            x,
            [p.cot_mean for p in ps],
            yerr=[p.cot_std for p in ps],
            color=color,
            marker="o",
            capsize=3,
            label=label,
        )
        fell = [p for p in ps if p.n_fell]
        if fell:
            ax_speed.scatter(
                [p.value for p in fell],
                [p.speed_mean_m_s for p in fell],
                s=110,
                facecolors="none",
                edgecolors=color,
                linewidths=1.5,
            )
            for p in fell:
                ax_speed.annotate(
                    f"{p.n_fell}/{p.n_seeds} fell",
                    (p.value, p.speed_mean_m_s),
                    fontsize=7,
                    textcoords="offset points",
                    xytext=(4, -10),
                    color=color,
                )
    ax_speed.axhline(0.0, color="0.7", linewidth=0.8)
    ax_speed.set(xlabel=PARAM_LABELS[param], ylabel="mean forward speed (m/s)", title="speed")
    ax_cot.set(
        xlabel=PARAM_LABELS[param], ylabel="cost of transport ∫Σ|τ·q̇|dt / (m g d)", title="cost of transport"
    )
    ax_cot.set_yscale("log")
    if param == "frequency_hz":
        for ax in (ax_speed, ax_cot):
            top = ax.secondary_xaxis("top", functions=(lambda f: 2 * np.pi * f, lambda w: w / (2 * np.pi)))
            top.set_xlabel("ω (rad/s)")
    ax_speed.legend()
    ax_cot.legend(fontsize=8)
    n_seeds = max((p.n_seeds for p in points), default=0)
    length = f", {episode_s:g} s episodes" if episode_s else ""
    fig.suptitle(f"{param} sweep (mean ± std over {n_seeds} seeds{length}): {PARAM_NOTES[param]}")
    return fig


__all__ = [
    "cost_of_transport_bars",
    "gait_diagram",
    "grouped_bars",
    "new_figure",
    "save_figure",
    "speed_bars",
    "sweep_figure",
    "transition_figure",
]
