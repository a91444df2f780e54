"""The multi-gait policy against the per-gait policies and the hand-tuned CPG, gait by gait.

For each gait, the multi-gait policy (held on that gait), the gait's own shipped policy (where
there is one) and the hand-tuned CPG run on the same seeds. The targets: the multi-gait policy is
entrained wherever the per-gait policy is, and within ``SPEED_TOLERANCE`` of its speed on at least
``MIN_GAITS_WITHIN`` gaits. ``scripts/compare_multi_gait.py`` is the command line.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.analysis.baselines import CPGBaseline
from agents.analysis.comparison import CPG, baseline_env_kwargs
from agents.pretrained import MULTI_GAIT, PRETRAINED_DIR, as_agent, list_pretrained
from agents.residual_ppo import ResidualPolicyAgent
from agents.runs import load_agent
from cpg_env.batch.tables import MISSING, Column, column, from_row, markdown_table
from cpg_env.lab.benchmark import enough_seeds, gait_kept
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.rollout import default_warmup_s

PER_GAIT = "per_gait"
SPEED_TOLERANCE = 0.10
"""The multi-gait policy counts as matching a per-gait one within this fraction of its speed."""
MIN_GAITS_WITHIN = 6


def multi_gait_rows(
    multi: ResidualPolicyAgent,
    gaits: Sequence[str],
    seeds: Sequence[int],
    episode_s: float = 20.0,
    root: str | Path = PRETRAINED_DIR,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Every episode of the three agents on every gait (``agent``: multi_gait, per_gait, cpg)."""
    if not multi.config.env.multi_gait:
        raise ValueError(f"{multi} was trained on {multi.config.env.gait!r} alone, not on several gaits")
    unknown = sorted(set(gaits) - set(multi.config.env.multi_gait))
    if unknown:
        raise ValueError(
            f"the multi-gait policy was not trained on {unknown}; it knows {list(multi.config.env.multi_gait)}"
        )
    shipped = {name: path for name, path in list_pretrained(root).items() if name != MULTI_GAIT}
    warmup = default_warmup_s(episode_s)
    rows: list[dict[str, Any]] = []
    for gait in gaits:
        episode = {"gait": gait, "time_limit_s": float(episode_s)}
        runs: list[tuple[str, Any, Mapping[str, Any]]] = [(MULTI_GAIT, as_agent(multi, MULTI_GAIT), episode)]
        if gait in shipped:
            own = load_agent(shipped[gait])
            runs.append((PER_GAIT, as_agent(own, PER_GAIT), episode))
            # the CPG in the per-gait policy's settings: its pinned mapping is the gait's tuned one
            runs.append((CPG, CPGBaseline(), baseline_env_kwargs(own.config.env) | episode))
        else:
            runs.append((CPG, CPGBaseline(), baseline_env_kwargs(multi.config.env) | episode))
        for _, agent, kwargs in runs:
            result = evaluate(agent, kwargs, len(seeds), seeds, warmup_s=warmup, on_episode=on_episode)
            rows += result.rows
    return rows


def multi_gait_summary(rows: Sequence[Mapping[str, Any]], gaits: Sequence[str]) -> list[dict[str, Any]]:
    """Per gait: each agent's speed, falls, episodes that kept the gait and footfall score, and the
    two target verdicts."""
    out = []
    for gait in gaits:
        entry: dict[str, Any] = {"gait": gait}
        for agent in (MULTI_GAIT, PER_GAIT, CPG):
            group = [r for r in rows if r["gait"] == gait and r["agent"] == agent]
            if not group:
                continue
            entry[agent] = {
                "speed_m_s": float(np.mean([float(r["mean_speed_m_s"]) for r in group])),
                "falls": int(sum(bool(r["fell"]) for r in group)),
                "kept": int(sum(gait_kept(r, gait) for r in group)),
                "episodes": len(group),
                "footfall_score": float(np.nanmean([float(r["footfall_score"]) for r in group])),
            }
        multi, own = entry[MULTI_GAIT], entry.get(PER_GAIT)
        if own is not None:
            own_entrained = enough_seeds(own["kept"], own["episodes"])
            entry["entrained_where_per_gait_is"] = (
                enough_seeds(multi["kept"], multi["episodes"]) if own_entrained else None
            )
            entry["speed_ratio"] = (
                multi["speed_m_s"] / own["speed_m_s"] if own["speed_m_s"] > 0 else float("nan")
            )
            entry["within_tolerance"] = bool(entry["speed_ratio"] >= 1.0 - SPEED_TOLERANCE)
        out.append(entry)
    return out


def _agent_cell(agent: str) -> Callable[[Mapping[str, Any]], str]:
    """Formats one agent's figures in a :func:`multi_gait_summary` entry (– where it did not run)."""

    def fmt(entry: Mapping[str, Any]) -> str:
        stats = entry.get(agent)
        if stats is None:
            return MISSING
        return (
            f"{stats['speed_m_s']:.3f} m/s, kept {stats['kept']}/{stats['episodes']}, "
            f"falls {stats['falls']}, score {stats['footfall_score']:.2f}"
        )

    return fmt


MULTI_GAIT_COLUMNS: tuple[Column, ...] = (
    column("gait", "gait"),
    Column("multi-gait policy", from_row(_agent_cell(MULTI_GAIT))),
    Column("per-gait policy", from_row(_agent_cell(PER_GAIT))),
    Column("hand-tuned CPG", from_row(_agent_cell(CPG))),
    Column(
        "multi / per-gait speed",
        from_row(lambda s: f"{s['speed_ratio']:.2f}" if "speed_ratio" in s else MISSING),
    ),
)
"""The :func:`multi_gait_summary` table: one line per gait."""


def multi_gait_markdown(summary: Sequence[Mapping[str, Any]]) -> str:
    """The per-gait table and the two target lines."""
    lines = [markdown_table(summary, MULTI_GAIT_COLUMNS)]
    judged = [s for s in summary if s.get("entrained_where_per_gait_is") is not None]
    entrained_ok = [s["gait"] for s in judged if s["entrained_where_per_gait_is"]]
    missed = [s["gait"] for s in judged if not s["entrained_where_per_gait_is"]]
    within = [s["gait"] for s in summary if s.get("within_tolerance")]
    lines += [
        "",
        f"- keeps the gait (≥ 80 % of episodes) wherever the per-gait policy does: "
        f"{len(entrained_ok)}/{len(judged)} gaits"
        + (f" (missed: {', '.join(missed)})" if missed else "")
        + (": met" if not missed else ": not met"),
        f"- within {100 * SPEED_TOLERANCE:.0f} % of the per-gait policy's speed on {len(within)} gaits "
        f"({', '.join(within) or 'none'}; target ≥ {MIN_GAITS_WITHIN})"
        + (": met" if len(within) >= MIN_GAITS_WITHIN else ": not met"),
    ]
    return "\n".join(lines)
