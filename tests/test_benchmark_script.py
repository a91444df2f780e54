"""Smoke test of scripts/benchmark_gaits.py on a tiny budget."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def benchmark_main(load_script):
    """The script's main(argv), imported from its file."""
    return load_script("benchmark_gaits").main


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


@pytest.fixture(scope="module")
def shipped_trot(tmp_path_factory) -> Path:
    """A folder of shipped policies holding one tiny trot policy (128 env steps)."""
    from agents.config import DEFAULT_CONFIG, resolve_config
    from agents.pretrained import install_pretrained
    from agents.residual_ppo import train

    overrides = {
        "env": {"n_envs": 1, "time_limit_s": 1.0},
        "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
        "train": {
            "total_timesteps": 128,
            "checkpoint_every_steps": 128,
            "log_every_steps": 128,
            "progress_bar": False,
            "tensorboard": False,
            "run_root": str(tmp_path_factory.mktemp("runs")),
        },
    }
    config = resolve_config(DEFAULT_CONFIG, "trot", overrides)
    dest = tmp_path_factory.mktemp("pretrained")
    install_pretrained(train(config, command="pytest"), dest=dest)
    return dest


def test_pretrained_flag_runs_each_shipped_policy_on_its_own_gait(tmp_path, benchmark_main, shipped_trot):
    out = tmp_path / "results"
    argv = ["--gaits", "trot", "bound", "--seeds", "1", "--episode-s", "1.0", "--out", str(out)]
    assert benchmark_main([*argv, "--pretrained", "--pretrained-dir", str(shipped_trot)]) == 0
    with (out / "benchmark.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["gait"], r["agent"]) for r in rows] == [
        ("trot", "sine"),
        ("trot", "cpg"),
        ("trot", "pretrained"),
        ("bound", "sine"),
        ("bound", "cpg"),
    ]
    assert "| trot | pretrained |" in (out / "benchmark.md").read_text()


def test_pretrained_flag_names_the_shipped_gaits_when_one_is_missing(tmp_path, benchmark_main, shipped_trot):
    argv = ["--gaits", "trot", "bound", "--seeds", "1", "--episode-s", "0.2", "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match=r"'bound'.*available gaits: trot"):
        benchmark_main([*argv, "--pretrained", "bound", "--pretrained-dir", str(shipped_trot)])


def test_transitions_compare_sine_cpg_and_ramped_cpg_over_seeds(tmp_path, benchmark_main):
    out = tmp_path / "results"
    argv = ["--gaits", "trot", "--seeds", "2", "--episode-s", "0.5", "--out", str(out), "--transitions"]
    assert benchmark_main(argv) == 0
    with (out / "transitions.csv").open() as f:
        rows = list(csv.DictReader(f))
    # 2 plans x 3 generators x 2 seeds x 2 switches, each a row
    assert sorted({(r["plan"], r["agent"], r["seed"]) for r in rows}) == [
        (plan, agent, seed)
        for plan in ("trot_pace_bound", "walk_trot_gallop")
        for agent in ("cpg", "cpg_ramp", "sine")
        for seed in ("0", "1")
    ]
    assert len(rows) == 24
    first = {
        r["agent"]: float(r["max_hip_step_at_switch_rad"])
        for r in rows
        if r["switch"] == "1" and r["plan"] == "walk_trot_gallop"
    }
    # walk -> trot: the table (and the seed's CPG) take trot's mapping at once, the ramp glides in
    assert first["sine"] > 3 * first["cpg_ramp"] and first["cpg"] > 3 * first["cpg_ramp"]
    assert {r["cycles_to_entrain"] for r in rows} <= {"nan"} | {f"{k:.1f}" for k in range(40)}
    report = (out / "benchmark.md").read_text()
    assert "## Gait transitions" in report and "| cpg_ramp | 2 |" in report
    assert "### trot_pace_bound: trot 1.82 Hz → pace 2.07 Hz at 7 s → bound 2.83 Hz at 14 s, 21 s" in report
    for plan in ("walk_trot_gallop", "trot_pace_bound"):
        assert (out / f"transitions_{plan}.png").stat().st_size > 5_000
