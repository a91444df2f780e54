"""Speed against footfall fidelity over the gait-keeping reward's weight.

Each run is a residual-PPO run folder (or shipped policy folder) trained with some
``env.reward_weights.gait``. Every run, and the hand-tuned CPG once, is evaluated on the same
seeds, and the report sets each weight's speed beside its fidelity: how many episodes kept the
gait, the footfall score (the term's own per-step score before its weight) and the largest lag
error. ``scripts/gait_tradeoff.py`` is the command line.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.analysis.baselines import CPGBaseline
from agents.analysis.comparison import CPG, baseline_env_kwargs
from agents.pretrained import as_agent
from agents.runs import load_agent
from cpg_env.batch.tables import Column, formatted, from_row, markdown_table
from cpg_env.lab.benchmark import gait_kept
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.rollout import default_warmup_s
from cpg_env.viz.plots import new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

GROUP_KEY = "gait_weight"


def tradeoff_rows(
    runs: Iterable[str | Path],
    seeds: Sequence[int],
    episode_s: float = 20.0,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """One row per (run, seed), plus the CPG's (weight nan), each with ``gait_weight`` and ``run``.

    Every run must be trained on the same single gait; the CPG runs in the first run's env settings.
    """
    policies = [(Path(run), load_agent(run, action_mode="residual")) for run in runs]
    if not policies:
        raise ValueError("tradeoff_rows needs at least one run")
    gaits = {policy.config.env.gait for _, policy in policies if not policy.config.env.multi_gait}
    if len(gaits) != 1 or any(policy.config.env.multi_gait for _, policy in policies):
        raise ValueError(f"every run must be trained on the same single gait, got {sorted(gaits)}")
    gait = gaits.pop()
    episode = {"gait": gait, "time_limit_s": float(episode_s)}
    warmup = default_warmup_s(episode_s)
    rows: list[dict[str, Any]] = []
    first_env = policies[0][1].config.env
    cpg = evaluate(
        CPGBaseline(),
        baseline_env_kwargs(first_env) | episode,
        len(seeds),
        seeds,
        warmup_s=warmup,
        on_episode=on_episode,
    )
    rows += [r | {GROUP_KEY: math.nan, "run": CPG} for r in cpg.rows]
    for path, policy in policies:
        weight = policy.config.env.reward_weights.gait
        agent = as_agent(policy, f"gait weight {weight:g}")
        result = evaluate(agent, episode, len(seeds), seeds, warmup_s=warmup, on_episode=on_episode)
        rows += [r | {GROUP_KEY: weight, "run": path.resolve().name} for r in result.rows]
    return rows


def _by_run(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(str(row["run"]), []).append(row)
    return groups


def tradeoff_summary(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per run (CPG first, then by weight): weight, speed mean/std, falls, episodes that kept the
    gait, mean footfall score, mean of the largest |lag error|."""
    out = []
    for run, group in _by_run(rows).items():
        speeds = np.array([float(r["mean_speed_m_s"]) for r in group])
        lag = np.array([float(r["max_abs_lag_error_cycles"]) for r in group])
        out.append(
            {
                "run": run,
                GROUP_KEY: float(group[0][GROUP_KEY]),
                "episodes": len(group),
                "speed_m_s": float(speeds.mean()),
                "speed_std_m_s": float(speeds.std()),
                "falls": int(sum(bool(r["fell"]) for r in group)),
                "kept": int(sum(gait_kept(r, str(r["gait"])) for r in group)),
                "footfall_score": float(np.nanmean([float(r["footfall_score"]) for r in group])),
                "max_abs_lag_error_cycles": float(np.nanmean(lag)) if np.any(np.isfinite(lag)) else math.nan,
            }
        )
    cpg = [s for s in out if s["run"] == CPG]
    return cpg + sorted((s for s in out if s["run"] != CPG), key=lambda s: s[GROUP_KEY])


def tradeoff_markdown(summary: Sequence[Mapping[str, Any]]) -> str:
    """The summary as a markdown table, speed gains against the CPG's."""
    cpg_speed = next((s["speed_m_s"] for s in summary if s["run"] == CPG), math.nan)

    def gain(s: Mapping[str, Any]) -> str:
        percent = 100.0 * (s["speed_m_s"] - cpg_speed) / cpg_speed if cpg_speed else math.nan
        return f"{percent:+.1f} %"

    columns = (
        Column(
            "gait weight", from_row(lambda s: "CPG (no residual)" if s["run"] == CPG else f"{s[GROUP_KEY]:g}")
        ),
        Column("speed (m/s)", from_row(lambda s: f"{s['speed_m_s']:.3f} ± {s['speed_std_m_s']:.3f}")),
        Column("vs CPG", from_row(gain)),
        Column("falls", from_row(lambda s: f"{s['falls']}/{s['episodes']}")),
        Column("kept the gait", from_row(lambda s: f"{s['kept']}/{s['episodes']}")),
        Column("footfall score", formatted("footfall_score", ".3f")),
        Column("max \\|lag err\\| (cyc)", formatted("max_abs_lag_error_cycles", ".3f")),
    )
    return markdown_table(summary, columns)


def tradeoff_figure(summaries: Mapping[str, Sequence[Mapping[str, Any]]]) -> Figure:
    """Speed against the share of episodes that kept the gait, one line per gait through its
    weights (labelled), and the hand-tuned CPG as a hollow marker of the gait's colour.

    Speeds, not gains: a gain over a CPG that covers no x-distance (the rotary gallop turns in circles, 0.004 m/s) would
    dwarf every other line."""
    fig = new_figure(figsize=(7.0, 4.6))
    ax = fig.subplots()
    for k, (gait, summary) in enumerate(summaries.items()):
        color = f"C{k}"
        cpg = next(s for s in summary if s["run"] == CPG)
        trained = [s for s in summary if s["run"] != CPG]
        kept = [100.0 * s["kept"] / s["episodes"] for s in trained]
        speed = [s["speed_m_s"] for s in trained]
        ax.plot(kept, speed, "o-", color=color, label=gait)
        ax.plot(100.0 * cpg["kept"] / cpg["episodes"], cpg["speed_m_s"], "o", mfc="none", color=color)
        for s, x, y in zip(trained, kept, speed, strict=True):
            ax.annotate(f"w={s[GROUP_KEY]:g}", (x, y), textcoords="offset points", xytext=(5, 3), fontsize=8)
    ax.set_xlabel("episodes that kept the gait (%)")
    ax.set_ylabel("forward speed (m/s)")
    ax.set_title("Residual PPO over the gait-reward weight w (hollow: the hand-tuned CPG)")
    ax.set_xlim(-5, 112)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig
