"""The comparison as a report: comparison.md (tables and target lines) and the CSVs and figures
beside it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from agents.analysis.checkpoint_curve import CheckpointCurves, CurvePoint, steps_to_reach_deterministic
from agents.analysis.comparison import (
    AGENT_DESCRIPTIONS,
    CPG,
    DIRECT,
    RESIDUAL,
    SINE,
    ComparisonResult,
    ResidualSize,
)
from agents.analysis.figures import learning_curve_figure, residual_size_figure
from agents.runs import run_label
from cpg_env.batch.tables import MISSING, Column, from_row, markdown_table, mean_std, write_csv
from cpg_env.lab.baselines import CPGBaseline, SineBaseline, agent_title
from cpg_env.lab.benchmark import BENCHMARK_COLUMNS
from cpg_env.viz.plots import gait_diagram, save_figure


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


def _size_column(header: str, fmt: Callable[[ResidualSize], str]) -> Column:
    return Column(header, from_row(lambda row: fmt(row["size"])))


RESIDUAL_SIZE_COLUMNS: tuple[Column, ...] = (
    _size_column("dimension", lambda s: s.name),
    _size_column("limit", lambda s: f"{s.limit:g} {s.unit}"),
    _size_column("mean \\|a\\|", lambda s: f"{s.mean_abs:.4f} {s.unit}"),
    _size_column("max \\|a\\|", lambda s: f"{s.max_abs:.4f} {s.unit}"),
    _size_column("at limit (% of steps)", lambda s: f"{100 * s.at_limit_frac:.1f}"),
    _size_column("within limit", lambda s: "yes" if s.within_limits else "no"),
)
"""The residual-size table: one line per action dimension (rows ``{"size": ResidualSize}``)."""


def residual_size_table(sizes: Sequence[ResidualSize]) -> str:
    """The residual sizes as a markdown table, one line per action dimension."""
    return markdown_table([{"size": s} for s in sizes], RESIDUAL_SIZE_COLUMNS)


def _curve_cell(point: CurvePoint | None) -> str:
    if point is None:
        return MISSING
    cell = f"{point.speed_mean_m_s:.3f} ± {point.speed_std_m_s:.3f}, falls {point.falls}/{point.episodes}"
    cell += "" if point.kept is None else f", kept {point.kept}/{point.episodes}"
    return cell if point.checkpoint is not None else f"{cell} (CPG)"


def checkpoint_curve_table(curves: CheckpointCurves) -> str:
    """The deterministic learning curves as a markdown table: env steps × agent."""
    by_key = {(p.agent, p.env_steps): p for points in curves.points.values() for p in points}
    steps = sorted({env_steps for _, env_steps in by_key})
    columns = (
        Column("env steps", from_row(lambda row: f"{row['env_steps']:,}")),
        *(
            Column(name, from_row(lambda row, name=name: _curve_cell(by_key.get((name, row["env_steps"])))))
            for name in curves.points
        ),
    )
    return markdown_table([{"env_steps": env_steps} for env_steps in steps], columns)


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
            gait_diagram(footfalls, result.gait, start_s=result.warmup_s, titles=agent_titles(result)),
            out / "footfalls.png",
        )
    return paths


def agent_titles(result: ComparisonResult) -> dict[str, str]:
    """Each compared agent's title for figures: the trained ones by their run, the baselines by
    :func:`cpg_env.lab.baselines.agent_title`."""
    runs = {RESIDUAL: result.residual_run, DIRECT: result.direct_run}
    titles = {CPG: agent_title(CPGBaseline(), "cpg"), SINE: agent_title(SineBaseline(), "sine")}
    for name, run in runs.items():
        if run is not None:
            titles[name] = f"trained policy {run_label(run)} ({name})"
    return titles


__all__ = [
    "COMPARISON_COLUMNS",
    "agent_titles",
    "checkpoint_curve_markdown",
    "checkpoint_curve_table",
    "comparison_markdown",
    "deterministic_steps_line",
    "kept_steps_line",
    "residual_size_table",
    "write_outputs",
]
