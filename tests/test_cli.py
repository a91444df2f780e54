"""The ``cpgquad`` command (``python -m cpg_env``): its subcommands, their help, a tiny real run,
the errors, ``--version``, and the shared episode flags."""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

import cpg_env
from cpg_env.cli import CHECKOUT_PYPROJECT, Registered, commands, main, registered, run_command, version
from cpg_env.lab.episode_flags import EpisodeFlags

REPO = Path(__file__).resolve().parents[1]
COMMANDS = (
    "analyze-residual",
    "benchmark",
    "compare-multi-gait",
    "distill",
    "evaluate",
    "gait-tradeoff",
    "robustness",
    "sweep",
    "train",
    "tune",
    "video",
    "video-pretrained",
)


def cpgquad(*args: str, timeout_s: float = 240) -> subprocess.CompletedProcess:
    """``python -m cpg_env ARGS`` in a subprocess, with this checkout's packages first on the path."""
    env = os.environ | {"PYTHONPATH": str(REPO), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(
        [sys.executable, "-m", "cpg_env", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def test_the_checkout_registers_every_command_in_its_pyproject():
    assert CHECKOUT_PYPROJECT.is_file()
    assert set(COMMANDS) <= set(commands())
    # each entry point names a callable main(argv)
    for name, command in commands().items():
        if command.module.startswith("agents."):
            pytest.importorskip("stable_baselines3")
        assert callable(command.load()), name


def test_help_lists_every_command_with_one_line_each():
    result = cpgquad("--help")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    for name in COMMANDS:
        (line,) = [line for line in lines if line.split()[:1] == [name]]
        assert len(line.split()) > 3, line  # a summary follows the name
    assert "usage: python -m cpg_env" in result.stdout


@pytest.mark.parametrize(
    ("command", "flag"),
    [
        ("benchmark", "--first-seed"),
        ("benchmark", "--pretrained"),  # contributed by agents through cpgquad.benchmark_agents
        ("evaluate", "--checkpoint-curve"),
        ("sweep", "--param"),
        ("train", "--vec-env"),
        ("tune", "--budget"),
        ("video", "--no-diagram"),
        ("video-pretrained", "--pretrained"),
        ("distill", "--episodes-per-gait"),
        ("compare-multi-gait", "--first-seed"),
        ("analyze-residual", "--bins"),
        ("gait-tradeoff", "--episode-s"),
    ],
)
def test_each_command_help_lists_its_flags(command, flag):
    result = cpgquad(command, "--help")
    assert result.returncode == 0, result.stderr
    assert flag in result.stdout


def test_an_unknown_command_is_refused_naming_the_valid_ones(capsys):
    assert main(["benchmrk"]) == 2
    err = capsys.readouterr().err
    assert f"unknown command 'benchmrk'; the commands are: {', '.join(commands())}" in err
    assert "benchmark" in err and "train" in err


def test_an_unknown_command_exits_2_from_the_module_too():
    result = cpgquad("benchmrk")
    assert result.returncode == 2
    assert f"unknown command 'benchmrk'; the commands are: {', '.join(COMMANDS)}" in result.stderr


def test_a_command_whose_package_is_missing_names_the_module(capsys):
    broken = Registered("broken", "cpgquad_no_such_module.commands:main")
    assert run_command(broken, ["--help"]) == 1
    err = capsys.readouterr().err
    assert "cpgquad broken: needs the module 'cpgquad_no_such_module', which is not installed" in err


def test_a_command_runs_with_its_arguments_and_its_exit_code_comes_back(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "argv", list(sys.argv))  # run_command sets the command's argv[0]
    # a real command (the sweep) refusing a bad value: argparse's exit 2 comes back through the CLI
    with pytest.raises(SystemExit) as exit_info:
        run_command(commands()["sweep"], ["--param", "r0", "--seeds", "0", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert sys.argv[0] == "cpgquad sweep"


def test_no_command_prints_the_usage_and_exits_2(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_version_is_the_package_metadata_or_the_checkout_pyproject():
    import importlib.metadata

    import tomllib

    declared = tomllib.loads(CHECKOUT_PYPROJECT.read_text())["project"]["version"]
    try:
        installed = importlib.metadata.version("cpgquad")
    except importlib.metadata.PackageNotFoundError:
        installed = declared
    assert cpg_env.__version__ == version() == installed
    result = cpgquad("--version")
    assert result.returncode == 0
    assert result.stdout.strip() == f"python -m cpg_env {cpg_env.__version__}"


def test_a_group_without_entry_points_is_empty():
    assert registered("cpgquad.no_such_group") == {}


def test_a_tiny_benchmark_through_the_cli_writes_its_outputs(tmp_path):
    out = tmp_path / "bench"
    argv = ["--quick", "--gaits", "trot", "--seeds", "1", "--episode-s", "1", "--out", str(out)]
    result = cpgquad("benchmark", *argv)
    assert result.returncode == 0, result.stderr
    with (out / "benchmark.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["gait"], r["agent"], r["seed"]) for r in rows] == [("trot", "sine", "0"), ("trot", "cpg", "0")]
    assert all(float(r["duration_s"]) <= 1.0 + 1e-9 for r in rows)
    report = (out / "benchmark.md").read_text()
    assert "quick: 1 seed(s) (0–0) × 1 s per gait and agent" in report
    assert "## Acceptance" in report
    for name in ("gait_trot.png", "speed.png", "cost_of_transport.png"):
        assert (out / name).stat().st_size > 5_000, name


def test_a_bad_episode_flag_is_refused_naming_it():
    result = cpgquad("benchmark", "--gaits", "trot", "--seeds", "0", "--episode-s", "-1")
    assert result.returncode == 2
    assert "--seeds 0 (must be >= 1); --episode-s -1 (must be > 0)" in result.stderr


def test_episode_flags_declare_the_four_flags_with_the_command_defaults():
    parser = argparse.ArgumentParser()
    flags = EpisodeFlags(seeds=3, first_seed=100, episode_s=8.0, out=Path("results/x"))
    flags.add_to(parser)
    args = flags.check(parser, parser.parse_args(["--seeds", "2"]))
    assert (args.seeds, args.first_seed, args.episode_s, args.out) == (2, 100, 8.0, Path("results/x"))
    assert EpisodeFlags.seed_range(args) == range(100, 102)


def test_episode_flags_without_first_seed_run_from_seed_zero():
    parser = argparse.ArgumentParser()
    flags = EpisodeFlags(seeds=3, first_seed_flag=False)
    flags.add_to(parser)
    args = flags.check(parser, parser.parse_args([]))
    assert EpisodeFlags.seed_range(args) == range(3)
    with pytest.raises(SystemExit):
        parser.parse_args(["--first-seed", "4"])


def test_a_negative_first_seed_is_refused(capsys):
    parser = argparse.ArgumentParser()
    flags = EpisodeFlags()
    flags.add_to(parser)
    with pytest.raises(SystemExit):
        flags.check(parser, parser.parse_args(["--first-seed", "-3"]))
    assert "--first-seed -3 (must be >= 0)" in capsys.readouterr().err
