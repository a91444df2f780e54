"""Residual PPO vs the baselines: compare(), residual sizes, learning curves, shipped policies, evaluate.py.

Two tiny runs (256 env steps, 2 s episodes) stand in for the real residual and direct trainings.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from agents.callbacks import PROGRESS_COLUMNS
from agents.comparison import (
    CPG,
    DIRECT,
    RESIDUAL,
    SINE,
    compare,
    learning_curves,
    percent_change,
    residual_sizes,
    steps_to_reach,
)
from agents.config import resolve_config
from agents.pretrained import (
    PretrainedNotFoundError,
    install_pretrained,
    list_pretrained,
    load_pretrained,
)
from agents.residual_ppo import ResidualPolicyAgent, train

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "configs" / "ppo_residual.yaml"
TOTAL_STEPS = 256
EVAL_SEEDS = (100, 101)


def tiny_run(root: Path, action_mode: str) -> Path:
    """A 256-step run of the shipped trot config in ``action_mode``."""
    overrides = {
        "env": {"n_envs": 1, "time_limit_s": 2.0, "action_mode": action_mode},
        "ppo": {"n_steps": 128, "batch_size": 64, "n_epochs": 2},
        "train": {
            "total_timesteps": TOTAL_STEPS,
            "checkpoint_every_steps": TOTAL_STEPS,
            "log_every_steps": TOTAL_STEPS,
            "progress_bar": False,
            "tensorboard": False,
            "run_root": str(root),
        },
    }
    return train(resolve_config(CONFIG, gait="trot", overrides=overrides), command=f"pytest {action_mode}")


@pytest.fixture(scope="module")
def residual_run(tmp_path_factory) -> Path:
    return tiny_run(tmp_path_factory.mktemp("runs"), "residual")


@pytest.fixture(scope="module")
def direct_run(tmp_path_factory) -> Path:
    return tiny_run(tmp_path_factory.mktemp("runs"), "direct")


@pytest.fixture(scope="module")
def comparison(residual_run, direct_run):
    return compare(residual_run, direct_run=direct_run, seeds=EVAL_SEEDS, episode_s=2.0)


def fixed_observations(agent: ResidualPolicyAgent, n: int = 20) -> np.ndarray:
    """Raw observations of a zero-action rollout, to feed two agents the same inputs."""
    env = agent.make_env()
    obs, _ = env.reset(seed=3)
    observations = [obs]
    for _ in range(n - 1):
        obs, *_ = env.step(np.zeros(env.action_space.shape))
        observations.append(obs)
    env.close()
    return np.array(observations)


def test_compare_runs_all_four_agents_on_the_same_gait_and_seeds(comparison):
    assert comparison.agents == (RESIDUAL, CPG, SINE, DIRECT)
    assert [(r["agent"], r["seed"]) for r in comparison.rows] == [
        (a, s) for a in comparison.agents for s in EVAL_SEEDS
    ]
    assert {r["gait"] for r in comparison.rows} == {"trot"}
    assert {r["generator"] for r in comparison.rows if r["agent"] == SINE} == {"sine"}
    for row in comparison.rows:
        assert {"mean_speed_m_s", "cost_of_transport", "fell", "distance_m", "episode_reward"} <= set(row)
        assert row["duration_s"] <= 2.0 + 1e-9
    for agent in comparison.agents:
        speeds = [r["mean_speed_m_s"] for r in comparison.rows if r["agent"] == agent]
        assert comparison.mean(agent, "mean_speed_m_s") == pytest.approx(np.mean(speeds))
        assert 0 <= comparison.falls[agent] <= len(EVAL_SEEDS)


def test_speed_gain_and_its_target_line_follow_the_summary(comparison):
    v_res, v_cpg = (comparison.mean(a, "mean_speed_m_s") for a in (RESIDUAL, CPG))
    assert comparison.speed_gain_pct == pytest.approx(100 * (v_res - v_cpg) / abs(v_cpg))
    speed_check = comparison.checks[0]
    assert speed_check.text.startswith(
        f"residual speed {comparison.speed_gain_pct:+.1f} % over hand-tuned CPG"
    )
    assert "target ≥ 20 %" in speed_check.text
    assert speed_check.met == (comparison.speed_gain_pct >= 20.0)
    assert speed_check.line.endswith(": met" if speed_check.met else ": not met")
    falls_check = comparison.checks[2]
    assert falls_check.met == (comparison.falls[RESIDUAL] <= comparison.falls[CPG])


def test_a_barely_trained_residual_stays_well_within_its_limits(comparison):
    sizes = comparison.residual_sizes
    assert [s.name for s in sizes] == [
        f"{k}_{leg}" for k in ("offset", "scale") for leg in ("LF", "LH", "RH", "RF")
    ]
    assert all(s.within_limits and s.at_limit_frac == 0.0 for s in sizes)
    # Zero-initialised action head, 256 steps of training: a few hundredths of the range at most.
    assert all(0.0 <= s.mean_abs <= s.max_abs < 0.2 * s.limit for s in sizes)
    assert {s.limit for s in sizes if s.kind == "offset"} == {0.15}
    assert {s.limit for s in sizes if s.kind == "scale"} == {0.25}


def test_residual_sizes_are_in_radians_and_fractions_and_flag_clipping():
    actions = np.zeros((4, 8))
    actions[:, 0] = [0.1, -0.3, 0.2, 0.0]  # offset LF: mean |a| 0.15, max 0.3
    actions[:, 5] = [1.0, -2.0, 0.5, 0.5]  # scale LH: clipped to |a| = 1 on 2 of 4 steps
    sizes = {s.name: s for s in residual_sizes(actions, max_offset_rad=0.15, max_scale_frac=0.25)}
    assert sizes["offset_LF"].mean_abs == pytest.approx(0.15 * 0.15)
    assert sizes["offset_LF"].max_abs == pytest.approx(0.3 * 0.15)
    assert sizes["offset_LF"].unit == "rad" and sizes["offset_LF"].within_limits
    assert sizes["scale_LH"].max_abs == pytest.approx(0.25)
    assert sizes["scale_LH"].mean_abs == pytest.approx(0.25 * 0.75)
    assert sizes["scale_LH"].at_limit_frac == 0.5 and not sizes["scale_LH"].within_limits
    assert sizes["scale_LH"].unit == "frac"
    with pytest.raises(ValueError, match="residual actions"):
        residual_sizes(np.zeros((3, 4)), 0.15, 0.25)


def test_learning_curves_read_each_runs_progress(comparison, residual_run, direct_run):
    curves = learning_curves({"residual": residual_run, "direct": direct_run})
    for curve in curves.values():
        assert tuple(curve) == PROGRESS_COLUMNS
        assert curve["timesteps"].tolist() == [128.0, 256.0]
    by_folder = learning_curves([residual_run / "checkpoints"])
    assert list(by_folder) == [residual_run.name]
    assert set(comparison.curves) == {RESIDUAL, DIRECT}
    with pytest.raises(FileNotFoundError, match=r"progress\.csv"):
        learning_curves([residual_run / "no_such_run"])


def test_steps_to_reach_is_the_first_rollout_at_or_above_the_speed():
    curve = {
        "timesteps": np.array([2048.0, 4096.0, 6144.0, 8192.0]),
        "forward_speed_mean_m_s": np.array([math.nan, 0.1, 0.3, 0.25]),
    }
    assert steps_to_reach(curve, 0.05) == 4096
    assert steps_to_reach(curve, 0.2) == 6144
    assert steps_to_reach(curve, 0.3) == 6144
    assert steps_to_reach(curve, 0.5) is None


def test_percent_change_is_undefined_against_zero_or_infinite_reference():
    assert percent_change(1.2, 1.0) == pytest.approx(20.0)
    assert percent_change(-0.5, -1.0) == pytest.approx(50.0)
    assert math.isnan(percent_change(1.0, 0.0)) and math.isnan(percent_change(1.0, math.inf))


def test_compare_refuses_a_direct_run_as_the_residual_policy(direct_run):
    with pytest.raises(ValueError, match="action_mode='direct'"):
        compare(direct_run, seeds=EVAL_SEEDS, episode_s=0.5)


def test_installed_pretrained_policy_acts_like_its_run(tmp_path, residual_run):
    dest = tmp_path / "pretrained"
    folder = install_pretrained(residual_run, dest=dest)
    assert folder == dest / "trot"
    assert list_pretrained(dest) == {"trot": folder}
    names = {p.name for p in folder.iterdir()}
    assert {"model.zip", "vecnormalize.pkl", "config.yaml", "progress.csv", "source.txt"} <= names
    assert (folder / "model.zip").stat().st_size < 400_000

    shipped, original = load_pretrained("trot", root=dest), ResidualPolicyAgent.load(residual_run)
    observations = fixed_observations(original)
    np.testing.assert_array_equal(shipped.predict(observations)[0], original.predict(observations)[0])
    assert shipped.config == original.config

    # Installing again replaces the folder whole.
    (folder / "stale.txt").write_text("from an older policy")
    install_pretrained(residual_run, "trot", dest=dest)
    assert not (folder / "stale.txt").exists()


def test_missing_pretrained_gait_lists_the_available_ones(tmp_path, residual_run):
    dest = tmp_path / "pretrained"
    with pytest.raises(PretrainedNotFoundError, match="available gaits: none"):
        load_pretrained("trot", root=dest)
    install_pretrained(residual_run, "trot", dest=dest)
    install_pretrained(residual_run, "bound", dest=dest)
    with pytest.raises(PretrainedNotFoundError, match=r"'pace'.*available gaits: bound, trot"):
        load_pretrained("pace", root=dest)


def test_evaluate_script_writes_the_report_and_installs_the_run(tmp_path, residual_run, direct_run, capsys):
    spec = importlib.util.spec_from_file_location("evaluate_script", REPO / "scripts" / "evaluate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out, dest = tmp_path / "out", tmp_path / "pretrained"
    argv = [str(residual_run), "--direct", str(direct_run), "--seeds", "2", "--episode-s", "1.0"]
    argv += ["--out", str(out), "--install-pretrained", "--pretrained-dir", str(dest)]
    assert module.main(argv) == 0

    report = (out / "comparison.md").read_text()
    assert "| agent | description | speed (m/s) | CoT | falls |" in report
    for agent in (RESIDUAL, CPG, SINE, DIRECT):
        assert f"| {agent} |" in report
    assert "over hand-tuned CPG" in report and "(target ≥ 20 %):" in report
    assert report in capsys.readouterr().out
    for name in ("learning_curves.png", "residuals.png"):
        assert (out / name).stat().st_size > 5_000, name
    assert len((out / "comparison.csv").read_text().splitlines()) == 1 + 4 * 2
    assert (dest / "trot" / "comparison.md").read_text() == report

    # A shipped policy folder is a valid RUN_DIR too; a missing run is an error, not a traceback.
    assert (
        module.main(
            [
                str(dest / "trot"),
                "--seeds",
                "1",
                "--episode-s",
                "0.5",
                "--out",
                str(out / "again"),
                "--no-plots",
            ]
        )
        == 0
    )
    assert module.main([str(tmp_path / "nowhere"), "--out", str(out / "x")]) == 2
