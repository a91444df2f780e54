"""Parameter sweeps of the open-loop CPG gait: speed, footfall fidelity and cost of transport
against f (ω), r0 and g.

The seed's fourth investigation: "the effect of parameters (omega, r0, etc.) on the speed of one
or more gaits". Each (gait, value, seed) is one zero-residual episode with the gait's mapping from
``cpg_env/configs/mapping.yaml``; the swept parameter overrides the env's, everything else stays default.

What each parameter does in this env (worth saying next to any curve):

- ``frequency_hz``: ω = 2πf of the oscillator; the legs' amplitudes stay as the mapping sets them.
- ``r0``: the limit-cycle radius, so it scales every leg output; the hip amplitude is scale · r0.
- ``g``: how fast the oscillator returns to its limit cycle. Started settled and never perturbed,
  the CPG would make every g give the same episode, so the g sweep starts the CPG cold, as the
  seed does (y0 = 0.1, all else 0): the legs then grow to full amplitude at rate g, and a slow g
  spends the first seconds of the episode at a shuffling amplitude.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from cpg_env.batch.executor import Executor, executor_or
from cpg_env.batch.tables import (
    MISSING,
    Column,
    column,
    formatted,
    from_row,
    group_rows,
    markdown_table,
    write_csv,
)
from cpg_env.core.gaits import check_gaits
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.rollout import default_warmup_s

SWEEP_PARAMS: tuple[str, ...] = ("frequency_hz", "r0", "g")
PARAM_NOTES: dict[str, str] = {
    "frequency_hz": "ω = 2πf; hip amplitudes fixed by the mapping",
    "r0": "r0 scales the CPG output: hip amplitude = scale · r0",
    "g": "g only acts in transients, so this sweep starts the CPG cold (the seed's y0 = 0.1 start)",
}
PARAM_LABELS: dict[str, str] = {
    "frequency_hz": "CPG frequency f (Hz)",
    "r0": "limit-cycle radius r0",
    "g": "convergence rate g (1/s)",
}
DEFAULT_VALUES: dict[str, tuple[float, ...]] = {
    "frequency_hz": (0.6, 0.9, 1.2, 1.5, 1.8, 2.1, 2.4, 2.7, 3.0),
    "r0": (0.5, 0.75, 1.0, 1.25, 1.5, 1.75),
    "g": (0.5, 1.0, 2.0, 5.0, 10.0, 20.0),
}
"""The default sweep's values per parameter (the frequencies span the tuned gaits' 1.0-3.0 Hz)."""
PARAM_ENV_KWARGS: dict[str, dict[str, Any]] = {"g": {"cpg_start": "cold"}}
"""Env settings a parameter's sweep needs to show anything (a caller's ``env_kwargs`` win)."""
CSV_COLUMNS: tuple[str, ...] = (
    "gait",
    "param",
    "value",
    "seed",
    "frequency_hz",
    "speed_m_s",
    "distance_m",
    "duration_s",
    "fell",
    "termination_reason",
    "energy_j",
    "cost_of_transport",
    "entrained",
    "legs_entrained",
    "max_abs_lag_error_cycles",
)


def check_sweep(param: str, values: Sequence[float]) -> tuple[float, ...]:
    """The swept values, checked: a known parameter and finite values > 0."""
    if param not in SWEEP_PARAMS:
        raise ValueError(f"unknown sweep parameter {param!r}; valid parameters are {list(SWEEP_PARAMS)}")
    checked = []
    for value in values:
        v = float(value)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{param} values must be finite numbers > 0, got {value!r}")
        checked.append(v)
    if not checked:
        raise ValueError(f"need at least one {param} value")
    return tuple(checked)


def sweep_episode(
    task: tuple[str, float, int], param: str, episode_s: float, env_kwargs: Mapping[str, Any]
) -> dict[str, Any]:
    """One zero-residual episode of (gait, value, seed) with ``param`` set to value, scored by
    :func:`cpg_env.lab.evaluation.evaluate` (the benchmark's speed, footfall fidelity, energy and cost
    of transport)."""
    gait, value, seed = task
    kwargs = dict(env_kwargs) | {"gait": gait, "time_limit_s": episode_s, param: value}
    (row,) = evaluate(
        ZeroResidual(name="cpg_tuned"), kwargs, 1, [seed], warmup_s=default_warmup_s(episode_s)
    ).rows
    return {
        "gait": gait,
        "param": param,
        "value": value,
        "seed": seed,
        "frequency_hz": row["frequency_hz"],
        "speed_m_s": row["mean_speed_m_s"],
        "distance_m": row["distance_m"],
        "duration_s": row["duration_s"],
        "fell": bool(row["fell"]),
        "termination_reason": row["termination_reason"],
        "energy_j": row["energy_j"],
        "cost_of_transport": row["cost_of_transport"],
        "entrained": bool(row["entrained"]),
        "legs_entrained": int(row["legs_entrained"]),
        "max_abs_lag_error_cycles": row["max_abs_lag_error_cycles"],
    }


def sweep(
    gaits: Sequence[str],
    param: str,
    values: Sequence[float],
    seeds: Sequence[int] = (0, 1, 2),
    episode_s: float = 20.0,
    workers: int = 1,
    env_kwargs: Mapping[str, Any] | None = None,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """One row per (gait, value, seed) episode, in that order, the same rows whatever runs them:
    ``executor`` (:mod:`cpg_env.batch.executor`, left open), else ``workers`` local processes."""
    gaits = check_gaits(gaits)
    values = check_sweep(param, values)
    if not seeds:
        raise ValueError("need at least one seed")
    if not (math.isfinite(episode_s) and episode_s > 0):
        raise ValueError(f"episode_s must be a finite number > 0, got {episode_s!r}")
    tasks = [(g, v, int(s)) for g in gaits for v in values for s in seeds]
    kwargs = PARAM_ENV_KWARGS.get(param, {}) | dict(env_kwargs or {})
    run = partial(sweep_episode, param=param, episode_s=float(episode_s), env_kwargs=kwargs)
    with executor_or(executor, workers) as runner:
        return runner.map(run, tasks)


@dataclass(frozen=True)
class SweepPoint:
    """One (gait, value) over seeds."""

    gait: str
    value: float
    speed_mean_m_s: float
    speed_std_m_s: float
    cot_mean: float
    """Mean cost of transport over the seeds that moved forward (nan if none did)."""
    cot_std: float
    n_seeds: int
    n_fell: int
    n_no_progress: int
    """Seeds with no forward distance (infinite cost of transport, left out of its mean)."""
    frequency_hz: float = field(default=math.nan)
    n_entrained: int = 0
    """Seeds whose every foot lands once per CPG cycle at the table's lag."""


def summarize_sweep(rows: Sequence[Mapping[str, Any]]) -> list[SweepPoint]:
    """Mean ± std over seeds per (gait, value), in first-seen order."""
    points = []
    for (gait, value), group in group_rows(rows, ("gait", "value")).items():
        speeds = np.array([r["speed_m_s"] for r in group], dtype=float)
        cot = np.array([r["cost_of_transport"] for r in group], dtype=float)
        finite = cot[np.isfinite(cot)]
        points.append(
            SweepPoint(
                gait,
                float(value),
                float(speeds.mean()),
                float(speeds.std()),
                float(finite.mean()) if finite.size else math.nan,
                float(finite.std()) if finite.size else math.nan,
                len(group),
                int(sum(bool(r["fell"]) for r in group)),
                int(cot.size - finite.size),
                float(group[0]["frequency_hz"]),
                int(sum(bool(r["entrained"]) for r in group)),
            )
        )
    return points


def write_sweep_csv(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """The per-episode rows as CSV (every row must have every column)."""
    return write_csv([{k: row[k] for k in CSV_COLUMNS} for row in rows], path, CSV_COLUMNS)


def sweep_markdown(points: Sequence[SweepPoint], param: str) -> str:
    """A markdown table of the summary: one line per (gait, value)."""

    def cot(p: Mapping[str, Any]) -> str:
        return MISSING if math.isnan(p["cot_mean"]) else f"{p['cot_mean']:.2f} ± {p['cot_std']:.2f}"

    columns = (
        column("gait", "gait"),
        Column(param, formatted("value", "g")),
        Column("speed (m/s)", from_row(lambda p: f"{p['speed_mean_m_s']:.3f} ± {p['speed_std_m_s']:.3f}")),
        Column("entrained", from_row(lambda p: f"{p['n_entrained']}/{p['n_seeds']}")),
        Column("CoT", from_row(cot)),
        Column("fell", from_row(lambda p: f"{p['n_fell']}/{p['n_seeds']}")),
        column("no progress", "n_no_progress"),
    )
    return markdown_table([asdict(p) for p in points], columns) + "\n"


__all__ = [
    "DEFAULT_VALUES",
    "SWEEP_PARAMS",
    "SweepPoint",
    "check_sweep",
    "summarize_sweep",
    "sweep",
    "sweep_episode",
    "sweep_markdown",
    "write_sweep_csv",
]
