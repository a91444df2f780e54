"""The files a tuning run leaves: summary.csv and summary.md (each tuned set's validation),
convergence.csv, command.txt, and the merged mapping.yaml when asked.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from cpg_env.batch.tables import CellFormat, Column, Rows, column, markdown_table, write_csv
from cpg_env.core.mapping import SHARED_KEY
from cpg_env.tuning.search_space import LEFT_RIGHT_PARAM, MAPPING_PARAMS, PER_LEG_PARAMS
from cpg_env.tuning.tuned_mappings import entry_for, shared_entry_for, write_mapping_yaml
from cpg_env.tuning.tuner import TunedSet, TuningResult, Validation


def write_outputs(
    sets: Sequence[TunedSet],
    out_dir: str | Path,
    command: str,
    mapping_yaml: str | Path | None = None,
    keep_better: bool = False,
) -> dict[str, Path]:
    """summary.csv, summary.md, convergence.csv and command.txt in ``out_dir``; mapping.yaml if asked."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = [row for s in sets for row in summary_rows(s.name, s.result, s.validations)]
    paths = {
        "csv": out / "summary.csv",
        "md": out / "summary.md",
        "convergence": out / "convergence.csv",
        "command": out / "command.txt",
    }
    write_csv(rows, paths["csv"], SUMMARY_COLUMNS)
    lines = [
        "# Tuned hip mappings",
        "",
        f"Command: `{command}`",
        "",
        "Validation: the open-loop gait (zero residual) on seeds the search never used; speed is mean ± std",
        "over seeds of distance / time survived; *entrained* counts seeds on which every leg lands once per",
        "CPG cycle, phase-locked, at the table's lag, without a fall (walks: every duty >= 0.5); *td/cycle*",
        "and *worst lag err* are per leg LF LH RH RF over the seeds; *fast* counts seeds at >= 0.3 m/s for",
        "the whole episode; CoT is the median over seeds.",
        "",
        markdown_summary(rows),
        markdown_table(search_rows(sets), SEARCH_TABLE),
    ]
    paths["md"].write_text("\n".join(lines) + "\n")
    with paths["convergence"].open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["set", "evaluation", "best_objective"])
        for s in sets:
            writer.writerows([s.name, i + 1, round(v, 5)] for i, v in enumerate(s.result.best_so_far))
    paths["command"].write_text(command + "\n")
    if mapping_yaml is not None:
        gait_entries = {
            s.name: entry_for(s.result, s.validations[0].figures(), command)
            for s in sets
            if s.name != SHARED_KEY
        }
        shared = next((shared_entry_for(s, command) for s in sets if s.name == SHARED_KEY), None)
        paths["yaml"] = write_mapping_yaml(mapping_yaml, gait_entries, shared, keep_better)
    return paths


SUMMARY_COLUMNS: tuple[str, ...] = (
    "set",
    "gaits",
    *MAPPING_PARAMS,
    LEFT_RIGHT_PARAM,
    *PER_LEG_PARAMS,
    "frequency_hz",
    "objective",
    "evaluations",
    "gait",
    "speed_m_s_mean",
    "speed_m_s_std",
    "fell",
    "entrained_seeds",
    "fast_seeds",
    "heading_change_turns",
    "touchdowns_per_cycle",
    "locking",
    "duty",
    "lag_error_cycles",
    "cost_of_transport_median",
    "accepted",
)


def summary_rows(name: str, result: TuningResult, validations: Sequence[Validation]) -> list[dict[str, Any]]:
    """One row per validated gait of a tuned set, for CSV and markdown (per-leg lists joined by spaces)."""
    rows = []
    for v in validations:
        fig = v.figures()
        cells = {
            k: " ".join("–" if x is None else f"{x:g}" for x in fig[k])
            if isinstance(fig[k], list)
            else fig[k]
            for k in SUMMARY_COLUMNS
            if k in fig
        }
        rows.append(
            {"set": name, "gaits": " ".join(result.gaits)}
            | asdict(result.mapping)
            | {
                "frequency_hz": result.frequency_hz,
                "objective": round(result.objective, 4),
                "evaluations": result.n_evaluations,
                "gait": v.gait,
            }
            | cells
        )
    return rows


def _signed(key: str) -> CellFormat:
    return lambda rows: f"{rows[0][key]:+.3f}"


def _offset_scale(end: str) -> CellFormat:
    return lambda rows: f"{rows[0][f'{end}_offset_rad']:+.3f} / {rows[0][f'{end}_scale_rad']:.3f}"


def _speed(rows: Rows) -> str:
    return f"{rows[0]['speed_m_s_mean']:.3f} ± {rows[0]['speed_m_s_std']:.3f}"


SUMMARY_TABLE: tuple[Column, ...] = (
    column("set", "set"),
    column("gait", "gait"),
    Column("front off/scale", _offset_scale("front")),
    Column("hind off/scale", _offset_scale("hind")),
    Column("hind delay", _signed("hind_delay_cycles")),
    Column("left/right", _signed(LEFT_RIGHT_PARAM)),
    Column(
        "lr scale / diag off / diag scale",
        lambda rows: " / ".join(f"{rows[0][k]:+.3f}" for k in PER_LEG_PARAMS),
    ),
    column("f (Hz)", "frequency_hz", 2),
    Column("speed (m/s)", _speed),
    column("fell", "fell"),
    column("entrained", "entrained_seeds"),
    column("td/cycle", "touchdowns_per_cycle"),
    column("lag err", "lag_error_cycles"),
    column("duty", "duty"),
    column("fast", "fast_seeds"),
    column("turns", "heading_change_turns"),
    column("CoT", "cost_of_transport_median", 2),
    Column("accepted", lambda rows: "yes" if rows[0]["accepted"] else "no"),
)
"""summary.md's validation table, one line per :func:`summary_rows` row."""

SEARCH_TABLE: tuple[Column, ...] = (
    column("set", "set"),
    column("evaluations", "evaluations"),
    column("search objective", "objective", 3),
    column("start objective", "start_objective", 3),
    column("wall (s)", "wall_s", 0),
)
"""summary.md's search table, one line per :func:`search_rows` row."""


def markdown_summary(rows: Sequence[Mapping[str, Any]]) -> str:
    """A markdown table of :func:`summary_rows`."""
    return markdown_table(rows, SUMMARY_TABLE) + "\n"


def search_rows(sets: Sequence[TunedSet]) -> list[dict[str, Any]]:
    """One row per tuned set: how its search went."""
    return [
        {
            "set": s.name,
            "evaluations": s.result.n_evaluations,
            "objective": s.result.objective,
            "start_objective": s.result.start_objective,
            "wall_s": s.wall_s,
        }
        for s in sets
    ]


__all__ = [
    "SEARCH_TABLE",
    "SUMMARY_COLUMNS",
    "SUMMARY_TABLE",
    "markdown_summary",
    "search_rows",
    "summary_rows",
    "write_outputs",
]
