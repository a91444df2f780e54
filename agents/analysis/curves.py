"""Learning curves from a run's progress.csv (agents/callbacks.py): the speed and reward of its
stochastic training episodes against env steps."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from agents.runs import PROGRESS_FILE, run_folder

SPEED_COLUMN = "forward_speed_mean_m_s"
"""progress.csv's column of the mean forward speed of recent training episodes."""

Curve = dict[str, np.ndarray]
"""One run's progress.csv: column name -> float array (one entry per rollout)."""


def read_progress(path: str | Path) -> Curve:
    """A progress.csv as float columns (empty cells are nan)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no learning curve at {path}")
    with path.open(newline="") as file:
        rows = list(csv.DictReader(file))
    columns = list(rows[0]) if rows else []
    return {
        name: np.array([float(row[name]) if row.get(name) not in (None, "") else math.nan for row in rows])
        for name in columns
    }


def learning_curves(run_dirs: Mapping[str, str | Path] | Iterable[str | Path]) -> dict[str, Curve]:
    """Each run's progress.csv, keyed by the mapping's names (or by run folder name)."""
    named = (
        dict(run_dirs)
        if isinstance(run_dirs, Mapping)
        else {run_folder(p).resolve().name: p for p in run_dirs}
    )
    return {name: read_progress(run_folder(path) / PROGRESS_FILE) for name, path in named.items()}


def steps_to_reach(curve: Mapping[str, np.ndarray], speed_m_s: float) -> int | None:
    """Env steps at the first rollout whose training speed is >= ``speed_m_s`` (None: never)."""
    speeds = np.asarray(curve[SPEED_COLUMN], dtype=float)
    reached = np.flatnonzero(speeds >= speed_m_s)  # nan compares False: rollouts with no episode yet
    return int(curve["timesteps"][reached[0]]) if reached.size else None


__all__ = ["SPEED_COLUMN", "Curve", "learning_curves", "read_progress", "steps_to_reach"]
