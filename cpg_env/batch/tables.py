"""Results tables: columns that format a group of result rows, markdown tables and CSV files.

A result row is a flat mapping (one episode, one candidate, one switch...). A :class:`Column`
turns a group of rows into one cell, so the same column serves a table with one line per row
(``group_keys=None``) and a table with one line per gait and agent (``mean ± std`` over seeds).
Every results table in the project is a tuple of columns handed to :func:`markdown_table`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

Rows = Sequence[Mapping[str, Any]]
CellFormat = Callable[[Rows], str]

MISSING = "–"
"""What a cell shows for a value that was not measured (nan, None, no rows)."""


@dataclass(frozen=True)
class Column:
    """One column of a results table: a header and how to format one group of rows."""

    header: str
    format: CellFormat


def values(rows: Rows, key: str) -> np.ndarray:
    """The rows' ``key`` as floats (a missing key or None is nan)."""
    out = []
    for row in rows:
        value = row.get(key)
        out.append(math.nan if value is None else float(value))
    return np.array(out, dtype=float)


def cell(value: Any, decimals: int = 3) -> str:
    """One value as a cell: floats rounded, nan and None as –, booleans as yes/no."""
    if value is None:
        return MISSING
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, float | np.floating):
        return MISSING if math.isnan(value) else f"{value:.{decimals}f}"
    return str(value)


def value(key: str, decimals: int = 3) -> CellFormat:
    """Formats the group's first row's ``key`` with :func:`cell` (for one line per row)."""
    return lambda rows: cell(rows[0].get(key), decimals) if rows else MISSING


def formatted(key: str, spec: str) -> CellFormat:
    """Formats the group's first row's ``key`` as ``format(value, spec)`` does (nan stays nan)."""
    return lambda rows: format(rows[0][key], spec) if rows else MISSING


def from_row(fmt: Callable[[Mapping[str, Any]], str]) -> CellFormat:
    """Formats the group's first row with ``fmt`` (a cell built from several keys of one row)."""
    return lambda rows: fmt(rows[0]) if rows else MISSING


def column(header: str, key: str, decimals: int = 3) -> Column:
    """A column that shows one row's ``key``."""
    return Column(header, value(key, decimals))


def mean_std(key: str, decimals: int = 2) -> CellFormat:
    """Formats the group's mean ± std of ``key``; nan entries are skipped, inf is shown as inf."""

    def fmt(rows: Rows) -> str:
        found = values(rows, key)
        found = found[~np.isnan(found)]
        if found.size == 0:
            return MISSING
        if not np.all(np.isfinite(found)):
            # CoT is inf when the robot went nowhere or backwards: say how often, not a fake mean.
            n_inf = int(np.sum(~np.isfinite(found)))
            finite = found[np.isfinite(found)]
            shown = f"{finite.mean():.{decimals}f}, " if finite.size else ""
            return f"{shown}inf ×{n_inf}"
        if found.size == 1:
            return f"{found[0]:.{decimals}f}"
        return f"{found.mean():.{decimals}f} ± {found.std():.{decimals}f}"

    return fmt


def count(key: str) -> CellFormat:
    """Formats how many of the group's rows have a true ``key``, as ``k/n``."""
    return lambda rows: f"{round(float(np.nansum(values(rows, key))))}/{len(rows)}"


def per_leg(prefix: str, legs: Sequence[str], decimals: int = 2) -> CellFormat:
    """Formats the group's mean of ``<prefix>_<leg>`` per leg, joined by slashes."""

    def fmt(rows: Rows) -> str:
        cells = []
        for leg in legs:
            found = values(rows, f"{prefix}_{leg}")
            found = found[np.isfinite(found)]
            cells.append(f"{found.mean():.{decimals}f}" if found.size else MISSING)
        return "/".join(cells)

    return fmt


def group_rows(rows: Rows, keys: Sequence[str]) -> dict[tuple[Any, ...], list[Mapping[str, Any]]]:
    """Rows grouped by the values of ``keys``, groups in first-seen order."""
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[k] for k in keys), []).append(row)
    return groups


def markdown_table(rows: Rows, columns: Sequence[Column], group_keys: Sequence[str] | None = None) -> str:
    """A GitHub markdown table: one line per row, or per group of rows with ``group_keys``
    (the keys become the first columns, e.g. one line per gait and agent)."""
    keys = tuple(group_keys or ())
    header = [*keys, *(c.header for c in columns)]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    groups = group_rows(rows, keys).items() if keys else (((), [row]) for row in rows)
    for key, group in groups:
        cells = [str(k) for k in key] + [c.format(group) for c in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(rows: Rows, path: str | Path, columns: Sequence[str] | None = None) -> Path:
    """Write rows as CSV: ``columns`` (a row with any other key is an error), else every key in
    first-seen order. A column missing from a row is left empty."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fields: dict[str, None] = dict.fromkeys(columns or ())
    if columns is None:
        for row in rows:
            fields.update(dict.fromkeys(row))
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fields))
        writer.writeheader()
        writer.writerows(rows)
    return path


__all__ = [
    "MISSING",
    "CellFormat",
    "Column",
    "Rows",
    "cell",
    "column",
    "count",
    "formatted",
    "from_row",
    "group_rows",
    "markdown_table",
    "mean_std",
    "per_leg",
    "value",
    "values",
    "write_csv",
]
