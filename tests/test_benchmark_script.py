"""Smoke test of scripts/benchmark_gaits.py on a tiny budget."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "benchmark_gaits.py"


@pytest.fixture(scope="module")
def benchmark_main():
    """The script's main(argv), imported from its file."""
    spec = importlib.util.spec_from_file_location("benchmark_gaits", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main


def test_tiny_benchmark_writes_csv_markdown_plots_and_rerun(tmp_path, benchmark_main):
    out = tmp_path / "results"
    rrd = tmp_path / "bench.rrd"
    argv = [
        "--gaits",
        "trot",
        "bound",
        "--seeds",
        "1",
        "--episode-s",
        "1.5",
        "--out",
        str(out),
        "--rerun",
        str(rrd),
    ]
    assert benchmark_main(argv) == 0

    with (out / "benchmark.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["gait"], r["agent"]) for r in rows] == [
        ("trot", "sine"),
        ("trot", "cpg"),
        ("bound", "sine"),
        ("bound", "cpg"),
    ]
    assert all(float(r["duration_s"]) <= 1.5 + 1e-9 for r in rows)

    report = (out / "benchmark.md").read_text()
    assert "| gait | agent | speed (m/s) |" in report
    assert "| trot | cpg |" in report and "| bound | sine |" in report
    for name in ("gait_trot.png", "gait_bound.png", "speed.png", "cost_of_transport.png"):
        assert (out / name).stat().st_size > 5_000, name
    assert rrd.stat().st_size > 10_000


def test_ppo_flag_fails_clearly_for_a_missing_run(tmp_path, benchmark_main):
    with pytest.raises(SystemExit, match="no_such_run"):
        benchmark_main(
            [
                "--gaits",
                "trot",
                "--seeds",
                "1",
                "--episode-s",
                "0.2",
                "--out",
                str(tmp_path),
                "--ppo",
                str(tmp_path / "no_such_run"),
            ]
        )
