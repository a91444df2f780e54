"""Residual PPO vs the baselines: compare(), residual sizes, learning curves, the checkpoint curve,
the report, shipped policies, evaluate.py.

Two tiny runs (256 env steps, 2 s episodes, checkpoints at 128 and 256) stand in for the real
residual and direct trainings.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO

from agents.analysis.baselines import CPGBaseline
from agents.analysis.checkpoint_curve import (
    CheckpointCurves,
    CurvePoint,
    checkpoint_curve,
    checkpoint_curves,
    steps_to_reach_deterministic,
)
from agents.analysis.comparison import (
    CPG,
    DIRECT,
    RESIDUAL,
    SINE,
    compare,
    percent_change,
    residual_sizes,
)
from agents.analysis.curves import learning_curves, steps_to_reach
from agents.analysis.report import comparison_markdown, deterministic_steps_line, residual_size_table
from agents.callbacks import PROGRESS_COLUMNS
from agents.config import DEFAULT_CONFIG, load_config, resolve_config
from agents.pretrained import (
    PretrainedNotFoundError,
    install_pretrained,
    list_pretrained,
    load_pretrained,
)
from agents.residual_ppo import ResidualPolicyAgent, train
from agents.runs import load_agent, load_vec_normalize
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.rollout import AGENT_FIXED_KEYS, NamedAgent

CONFIG = DEFAULT_CONFIG
TOTAL_STEPS = 256
CHECKPOINT_STEPS = (128, 256)
EVAL_SEEDS = (100, 101)
CURVE_EPISODE_S = 1.0


def tiny_run(root: Path, action_mode: str) -> Path:
    """A 256-step run of the shipped trot config in ``action_mode``."""
    overrides = {
        "env": {"n_envs": 1, "time_limit_s": 2.0, "action_mode": action_mode},
        "ppo": {"n_steps": 128, "batch_size": 64, "n_epochs": 2},
        "train": {
            "total_timesteps": TOTAL_STEPS,
            "checkpoint_every_steps": CHECKPOINT_STEPS[0],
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
    table = residual_size_table(list(sizes.values())).splitlines()
    assert table[:2] == [
        "| dimension | limit | mean \\|a\\| | max \\|a\\| | at limit (% of steps) | within limit |",
        "|---|---|---|---|---|---|",
    ]
    assert table[2] == "| offset_LF | 0.15 rad | 0.0225 rad | 0.0450 rad | 0.0 | yes |"
    assert table[7] == "| scale_LH | 0.25 frac | 0.1875 frac | 0.2500 frac | 50.0 | no |"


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


def test_percent_change_is_undefined_against_zero_negative_or_infinite_reference():
    assert percent_change(1.2, 1.0) == pytest.approx(20.0)
    # a gain over a CPG that walks backwards (canter: -0.022 m/s) is no figure at all
    assert math.isnan(percent_change(0.27, -0.022)) and math.isnan(percent_change(-0.5, -1.0))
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
    assert (folder / "source.txt").read_text().endswith(f"checkpoint: checkpoints/step_{TOTAL_STEPS:09d}\n")

    shipped, original = load_pretrained("trot", root=dest), load_agent(residual_run)
    observations = fixed_observations(original)
    np.testing.assert_array_equal(shipped.predict(observations)[0], original.predict(observations)[0])
    assert shipped.config == original.config

    # Installing again replaces the folder whole.
    (folder / "stale.txt").write_text("from an older policy")
    install_pretrained(residual_run, "trot", dest=dest)
    assert not (folder / "stale.txt").exists()


def test_a_robust_variant_installs_beside_the_flat_policies_and_loads_by_its_variant(tmp_path, residual_run):
    dest = tmp_path / "pretrained"
    folder = install_pretrained(residual_run, dest=dest, variant="robust")
    assert folder == dest / "robust" / "trot"
    assert list_pretrained(dest) == {}  # the flat default has no trot: robust/ is not a gait
    with pytest.raises(PretrainedNotFoundError, match="no flat pretrained policy for gait 'trot'"):
        load_pretrained("trot", root=dest)
    robust, original = load_pretrained("trot", root=dest, variant="robust"), load_agent(residual_run)
    observations = fixed_observations(original)
    np.testing.assert_array_equal(robust.predict(observations)[0], original.predict(observations)[0])
    with pytest.raises(
        ValueError, match=r"unknown pretrained variant 'rough'; valid variants are \['flat', 'robust'\]"
    ):
        load_pretrained("trot", root=dest, variant="rough")


def test_missing_pretrained_gait_lists_the_available_ones(tmp_path, residual_run):
    dest = tmp_path / "pretrained"
    with pytest.raises(PretrainedNotFoundError, match="available gaits: none"):
        load_pretrained("trot", root=dest)
    install_pretrained(residual_run, "trot", dest=dest)
    install_pretrained(residual_run, "bound", dest=dest)
    with pytest.raises(PretrainedNotFoundError, match=r"'pace'.*available gaits: bound, trot"):
        load_pretrained("pace", root=dest)


def test_evaluate_script_writes_the_report_and_installs_the_run(
    tmp_path, residual_run, direct_run, capsys, load_script
):
    module = load_script("evaluate")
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


def _evaluate_on_its_own(checkpoint: Path, seeds: tuple[int, ...]) -> list[dict]:
    """A checkpoint loaded from its two files and its run's config, evaluated as compare() would."""
    config = load_config(checkpoint.parent.parent / "config.yaml")
    model = PPO.load(checkpoint / "model.zip", device="cpu")
    agent = ResidualPolicyAgent(model, load_vec_normalize(checkpoint / "vecnormalize.pkl"), config)
    episode = {"gait": "trot", "time_limit_s": CURVE_EPISODE_S}
    named = NamedAgent(agent, "alone", config.env.env_kwargs())
    return evaluate(named, episode, len(seeds), seeds, warmup_s=CURVE_EPISODE_S / 4).rows


def test_checkpoint_curve_evaluates_each_checkpoint_deterministically(residual_run, direct_run):
    seeds = EVAL_SEEDS
    points = checkpoint_curve(residual_run, seeds=seeds, episode_s=CURVE_EPISODE_S)
    assert [p.env_steps for p in points] == [0, *CHECKPOINT_STEPS]
    assert [p.checkpoint.name for p in points[1:]] == ["step_000000128", "step_000000256"]
    assert {p.agent for p in points} == {RESIDUAL} and {p.episodes for p in points} == {len(seeds)}

    # Step 0 is the hand-tuned CPG in the run's env settings (the run has zero_init_action_mean).
    env = load_config(residual_run / "config.yaml").env
    shared = {k: v for k, v in env.env_kwargs().items() if k not in AGENT_FIXED_KEYS}
    episode = {"gait": "trot", "time_limit_s": CURVE_EPISODE_S}
    cpg = evaluate(CPGBaseline(), shared | episode, len(seeds), seeds, warmup_s=CURVE_EPISODE_S / 4).rows
    assert points[0].checkpoint is None and points[0].source == "hand-tuned CPG (zero residual)"
    assert points[0].speed_mean_m_s == np.mean([r["mean_speed_m_s"] for r in cpg])

    for point in points[1:]:
        rows = _evaluate_on_its_own(point.checkpoint, seeds)
        speeds = [r["mean_speed_m_s"] for r in rows]
        assert point.speed_mean_m_s == np.mean(speeds) and point.speed_std_m_s == np.std(speeds)
        assert point.falls == sum(int(r["fell"]) for r in rows)

    # PPO from scratch starts from a random policy that was never saved: no step-0 point.
    direct = checkpoint_curve(direct_run, seeds=seeds[:1], episode_s=CURVE_EPISODE_S)
    assert [(p.agent, p.env_steps) for p in direct] == [(DIRECT, s) for s in CHECKPOINT_STEPS]
    rows = _evaluate_on_its_own(direct[-1].checkpoint, seeds[:1])
    assert direct[-1].speed_mean_m_s == rows[0]["mean_speed_m_s"]


def test_checkpoint_curves_reuse_the_comparisons_cpg_and_add_a_report_section(comparison):
    curves = checkpoint_curves(comparison, n_seeds=1)
    assert curves.seeds == (EVAL_SEEDS[0],) and curves.episode_s == comparison.episode_s
    assert list(curves.points) == [RESIDUAL, DIRECT]
    cpg_row = next(r for r in comparison.rows if r["agent"] == CPG and r["seed"] == EVAL_SEEDS[0])
    assert curves.cpg_speed_m_s == cpg_row["mean_speed_m_s"]
    assert curves.points[RESIDUAL][0].speed_mean_m_s == cpg_row["mean_speed_m_s"]
    assert curves.steps_to_cpg_speed[RESIDUAL] == 0
    assert [r["env_steps"] for r in curves.rows] == [0, *CHECKPOINT_STEPS, *CHECKPOINT_STEPS]

    report = comparison_markdown(comparison, curves)
    assert report.startswith(comparison_markdown(comparison).split("## Residual sizes")[0].rstrip("\n"))
    assert "## Deterministic learning curve (checkpoints)" in report
    assert "| env steps | residual_ppo | direct_ppo |" in report
    assert "| 0 | " in report and " (CPG) | – |" in report
    for steps in CHECKPOINT_STEPS:
        assert f"| {steps} | " in report
    assert f"- {deterministic_steps_line(curves)}" in report
    assert "training speed (stochastic training episodes, progress.csv)" in report
    assert "Deterministic learning curve" not in comparison_markdown(comparison)


def _point(
    agent: str, env_steps: int, speed: float, from_checkpoint: bool = True, falls: int = 0
) -> CurvePoint:
    checkpoint = Path(f"step_{env_steps:09d}") if from_checkpoint else None
    return CurvePoint(agent, env_steps, speed, 0.01, falls, 3, checkpoint)


def test_deterministic_steps_are_the_first_checkpoint_at_or_above_the_cpg():
    residual = (_point(RESIDUAL, 0, 0.45, False), _point(RESIDUAL, 100, 0.40), _point(RESIDUAL, 200, 0.5))
    direct = (_point(DIRECT, 100, 0.2), _point(DIRECT, 200, 0.3, falls=2))
    assert steps_to_reach_deterministic(residual, 0.45) == 0
    assert steps_to_reach_deterministic(residual[1:], 0.45) == 200
    assert steps_to_reach_deterministic(direct, 0.3) == 200
    assert steps_to_reach_deterministic(direct, 0.31) is None
    curves = CheckpointCurves(
        points={RESIDUAL: residual, DIRECT: direct},
        seeds=(100, 101, 102),
        episode_s=20.0,
        cpg_speed_m_s=0.45,
        steps_to_cpg_speed={RESIDUAL: 0, DIRECT: None},
    )
    assert deterministic_steps_line(curves) == (
        "env steps until the deterministic policy (saved checkpoints) reached the hand-tuned CPG's "
        "0.450 m/s on seeds 100–102: residual_ppo 0 (step 0 is the hand-tuned CPG itself; first "
        "checkpoint at or above it: 200); direct_ppo not reached within 200 steps"
    )
    slower = CheckpointCurves(
        points={DIRECT: direct},
        seeds=(100,),
        episode_s=20.0,
        cpg_speed_m_s=0.25,
        steps_to_cpg_speed={DIRECT: 200},
    )
    assert deterministic_steps_line(slower).endswith("on seeds 100: direct_ppo 200 (falls 2/3 there)")


def test_evaluate_script_checkpoint_curve(tmp_path, residual_run, direct_run, load_script):
    module = load_script("evaluate")
    out = tmp_path / "out"
    # Two curve seeds against a one-seed comparison: the CPG's step 0 needs its own evaluation.
    argv = [str(residual_run), "--direct", str(direct_run), "--seeds", "1", "--episode-s", "1.0"]
    argv += ["--out", str(out), "--checkpoint-curve", "--checkpoint-seeds", "2"]
    assert module.main(argv) == 0

    lines = (out / "checkpoint_curve.csv").read_text().splitlines()
    assert lines[0].split(",")[:2] == ["agent", "env_steps"]
    assert [line.split(",")[:2] for line in lines[1:]] == [
        [RESIDUAL, "0"],
        *([RESIDUAL, str(s)] for s in CHECKPOINT_STEPS),
        *([DIRECT, str(s)] for s in CHECKPOINT_STEPS),
    ]
    report = (out / "comparison.md").read_text()
    assert "## Deterministic learning curve (checkpoints)" in report
    assert "env steps until the deterministic policy (saved checkpoints) reached" in report
    assert "on 2 seeds (100, 101) × 1 s" in report
    assert (out / "learning_curves.png").stat().st_size > 5_000

    # A shipped policy folder has no step checkpoints: an error before any evaluation.
    shipped = install_pretrained(residual_run, dest=tmp_path / "pretrained")
    assert module.main([str(shipped), "--checkpoint-curve", "--out", str(out / "x")]) == 2
    assert not (out / "x").exists()


def test_evaluate_script_logs_each_agents_first_episode_to_rerun(tmp_path, residual_run, load_script):
    from cpg_env.viz.rerun_log import read_rrd

    module = load_script("evaluate")
    rrd = tmp_path / "eval.rrd"
    argv = [str(residual_run), "--seeds", "2", "--first-seed", "7", "--episode-s", "0.5"]
    assert module.main([*argv, "--out", str(tmp_path / "out"), "--no-plots", "--rerun", str(rrd)]) == 0
    entities = read_rrd(rrd)
    for agent in (RESIDUAL, CPG, SINE):
        times = entities[f"/{agent}/trot/seed7/reward/total"]["sim_time"]
        assert times[-1] == pytest.approx(0.5)  # the whole episode, against simulated time
    assert not any("seed8" in entity for entity in entities)  # first seed only


def test_the_footfall_diagram_titles_each_agent_by_what_drove_it(comparison, residual_run, direct_run):
    from agents.analysis.report import agent_titles

    titles = agent_titles(comparison)
    assert titles["cpg"] == "hand-tuned CPG (generator cpg)"
    assert titles["sine"] == "sine table (generator sine)"
    assert titles["residual_ppo"] == f"trained policy {residual_run.name} (residual_ppo)"
    assert titles["direct_ppo"] == f"trained policy {direct_run.name} (direct_ppo)"
