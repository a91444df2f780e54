"""Periodic evaluation during training: the eval/* scalars of a tiny run, the rule that keeps the
best checkpoint (on policies whose figures are known), resume, VecNormalize left untouched, and
bad eval settings.

The known policies hold one residual: zero (the hand-tuned CPG) or a scale shift, made by a zero
action head whose bias is that residual. On seeds 200 and 202 with 4 s trot episodes, measured:
a scale of -1 keeps the gait on both at ~0.45 m/s, zero keeps it on both at ~0.72 m/s, and +0.5 is
faster still (~0.77 m/s) but loses the gait on seed 200.
"""

from __future__ import annotations

import csv
import importlib
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3.common.logger import configure
from test_training import tiny_config
from test_training_logs import tensorboard_scalars

from agents.callbacks import EvalCallback
from agents.config import DEFAULT_CONFIG, ConfigError, load_config, resolve_config, with_overrides
from agents.residual_ppo import build_model, make_vec_env, normalize, train
from agents.runs import load_agent, run_label
from agents.training_eval import EVALUATION_COLUMNS, Evaluation, evaluate_policy, read_best
from cpg_env.lab.baselines import CPGBaseline, agent_title
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.rollout import default_warmup_s

SEEDS = [200, 202]
EPISODE = {"env": {"time_limit_s": 4.0}, "eval": {"every_steps": 64, "seeds": SEEDS}}
SLOW_KEPT = [0, 0, 0, 0, -1, -1, -1, -1]
ZERO = [0] * 8
FAST_LOST = [0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5]


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def rule_pick(rows: list[dict[str, str]]) -> dict[str, str] | None:
    """The rule, applied to evaluations.csv's figures here on their own: the fastest evaluation with
    no fall and every episode keeping its gait; the earlier on a tie."""
    best = None
    for row in rows:
        qualifies = int(row["falls"]) == 0 and float(row["gait_kept"]) == 1.0
        if qualifies and (best is None or float(row["speed_m_s"]) > float(best["speed_m_s"])):
            best = row
    return best


@pytest.fixture(scope="module")
def evaluated_run(tmp_path_factory) -> Path:
    config = tiny_config(tmp_path_factory.mktemp("runs"), train={"tensorboard": True}, **EPISODE)
    return train(config, command="pytest eval run")


def test_a_tiny_run_logs_eval_scalars_at_step_0_and_every_every_steps(evaluated_run):
    rows = read_rows(evaluated_run / "evaluations.csv")
    assert tuple(rows[0]) == EVALUATION_COLUMNS
    assert [int(r["timesteps"]) for r in rows] == [0, 64, 128]  # step 0, each multiple, the end
    scalars = tensorboard_scalars(evaluated_run)
    for key in ("eval/speed_m_s", "eval/falls", "eval/footfall_fidelity", "eval/gait_kept", "eval/return"):
        assert len(scalars[key]) == 3, key
    for row, speed, fell, fidelity, ret in zip(
        rows,
        *(scalars[k] for k in ("eval/speed_m_s", "eval/falls", "eval/footfall_fidelity", "eval/return")),
        strict=True,
    ):  # TensorBoard stores float32
        assert speed == pytest.approx(float(row["speed_m_s"]), rel=1e-6)
        assert fell == int(row["falls"]) and fidelity == pytest.approx(float(row["footfall_fidelity"]))
        assert ret == pytest.approx(float(row["return"]), rel=1e-6)
    # TensorBoard has them at the evaluation's own step: step 0 is there before any episode ended
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = (evaluated_run / "tensorboard").glob("events.out.tfevents.*")
    accumulator = EventAccumulator(str(events))
    accumulator.Reload()
    assert [e.step for e in accumulator.Scalars("eval/speed_m_s")] == [0, 64, 128]
    # the other scalars stay at their rollouts' ends; no episode (200 steps) has ended by then
    assert [e.step for e in accumulator.Scalars("time/env_steps_per_s")] == [64, 128]
    assert "rollout/fall_rate" not in accumulator.Tags()["scalars"]


def test_step_0_is_the_hand_tuned_cpg_scored_by_the_one_evaluation_loop(evaluated_run):
    config = load_config(evaluated_run / "config.yaml")
    cpg = evaluate(
        CPGBaseline(), config.env.env_kwargs() | {"gait": "trot"}, 2, SEEDS, warmup_s=default_warmup_s(4.0)
    )
    first = read_rows(evaluated_run / "evaluations.csv")[0]
    # the zero action head's deterministic action is exactly the zero residual
    assert float(first["speed_m_s"]) == pytest.approx(cpg.summary["mean_speed_m_s"][0], abs=1e-6)
    assert float(first["footfall_fidelity"]) == cpg.summary["entrained"][0] == 1.0


def test_the_tiny_run_keeps_the_evaluation_its_rule_picks(evaluated_run):
    rows = read_rows(evaluated_run / "evaluations.csv")
    picked = rule_pick(rows)
    assert picked is not None and int(rows[0]["qualifies"])  # step 0 (the CPG) keeps trot on both seeds
    # each row that beat every earlier qualifying one became the best in turn
    assert [int(r["best"]) for r in rows] == [
        int(bool(int(r["qualifies"])) and float(r["speed_m_s"]) > max_before(rows, r)) for r in rows
    ]
    best = read_best(evaluated_run / "best")
    assert best.timesteps == int(picked["timesteps"])
    assert best.speed_m_s == pytest.approx(float(picked["speed_m_s"]), abs=1e-6)
    # best/ is a checkpoint whose config is the run's: it loads and acts like a run's policy
    agent = load_agent(evaluated_run / "best")
    assert agent.config is not None and agent.config.env.gait == "trot"
    assert agent.model.num_timesteps == best.timesteps
    assert run_label(evaluated_run / "best") == f"{evaluated_run.name}/best"


def max_before(rows: list[dict[str, str]], row: dict[str, str]) -> float:
    """The fastest qualifying speed before ``row`` (-inf: none): a row became best if it beat it."""
    earlier = rows[: rows.index(row)]
    speeds = [float(r["speed_m_s"]) for r in earlier if int(r["qualifies"])]
    return max(speeds, default=-math.inf)


def test_evaluating_moves_no_trained_weight_nor_the_statistics(evaluated_run, tmp_path):
    quiet = tiny_config(tmp_path, env=EPISODE["env"], eval={"every_steps": 0})
    plain = load_agent(train(quiet, command="pytest no eval"))
    evaluated = load_agent(evaluated_run)
    for a, b in zip(plain.model.policy.parameters(), evaluated.model.policy.parameters(), strict=True):
        assert torch.equal(a, b)
    assert np.array_equal(plain.obs_normalizer.obs_rms.mean, evaluated.obs_normalizer.obs_rms.mean)
    assert np.array_equal(plain.obs_normalizer.ret_rms.var, evaluated.obs_normalizer.ret_rms.var)
    (quiet_run,) = tmp_path.iterdir()
    assert not (quiet_run / "evaluations.csv").exists() and not (quiet_run / "best").exists()


# --- the rule on known policies ---------------------------------------------------------------


def held_residual(model, residual) -> None:
    """Make the policy's deterministic action the constant ``residual`` (zero weights, that bias)."""
    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.copy_(torch.tensor(residual, dtype=torch.float32))


def session(run_dir: Path, config, residuals, start_steps: int = 0) -> EvalCallback:
    """Drive an EvalCallback through SB3's hooks as training would, the policy holding each of
    ``residuals`` in turn for one rollout of 64 steps."""
    vec_normalize = normalize(make_vec_env(config.env, seed=config.train.seed), config)
    model = build_model(config, vec_normalize, seed=config.train.seed)
    model.num_timesteps = start_steps
    model.set_logger(configure(str(run_dir / "sb3_log"), ["csv"]))  # SB3's CSV output: sb3_log/progress.csv
    callback = EvalCallback(run_dir, config, vec_normalize, print_fn=lambda line: None)
    callback.init_callback(model)
    callback.on_training_start({}, {})
    for residual in residuals:
        held_residual(model, residual)
        callback.on_rollout_start()
        model.num_timesteps += 64
        callback.on_step()  # (where SB3's callbacks learn the step count)
    vec_normalize.close()
    return callback


@pytest.fixture(scope="module")
def eval_config(tmp_path_factory):
    return tiny_config(tmp_path_factory.mktemp("unused"), **EPISODE)


def test_the_rule_keeps_the_fastest_evaluation_that_never_falls_and_keeps_the_gait(tmp_path, eval_config):
    callback = session(tmp_path, eval_config, [SLOW_KEPT, FAST_LOST, ZERO, SLOW_KEPT])
    slow, fast, zero, slow_again = callback.evaluations
    assert [e.timesteps for e in callback.evaluations] == [0, 64, 128, 192]
    assert slow.qualifies and zero.qualifies and slow_again.qualifies and not fast.qualifies
    assert fast.speed_m_s > zero.speed_m_s > slow.speed_m_s  # the fastest is not the best
    assert fast.gait_kept == 0.5 and fast.falls == 0
    assert [int(r["best"]) for r in read_rows(tmp_path / "evaluations.csv")] == [1, 0, 1, 0]
    logged = read_rows(tmp_path / "sb3_log" / "progress.csv")  # through SB3's logger, one line each
    assert [float(r["eval/speed_m_s"]) for r in logged] == pytest.approx(
        [e.speed_m_s for e in callback.evaluations]
    )
    assert [float(r["eval/gait_kept"]) for r in logged] == [1.0, 0.5, 1.0, 1.0]
    assert [float(r["eval/best_speed_m_s"]) for r in logged] == pytest.approx(
        [slow.speed_m_s, slow.speed_m_s, zero.speed_m_s, zero.speed_m_s]
    )
    best = read_best(tmp_path / "best")
    assert best == zero and best.timesteps == 128
    # best/ holds the policy of that evaluation: it acts the zero residual on any observation
    agent = load_agent(tmp_path / "best")
    action, _ = agent.predict(np.ones(agent.model.observation_space.shape, dtype=np.float32))
    assert np.array_equal(action, np.zeros(8, dtype=np.float32))
    assert agent.obs_normalizer.training is False and agent.obs_normalizer.norm_reward is False


def test_the_best_so_far_survives_a_resume(tmp_path, eval_config):
    session(tmp_path, eval_config, [ZERO, SLOW_KEPT])
    kept = (tmp_path / "best" / "model.zip").read_bytes()
    # the resumed session starts from step 128: the slower policy there does not replace the best
    resumed = session(tmp_path, eval_config, [SLOW_KEPT], start_steps=128)
    assert resumed.best.timesteps == 0 and (tmp_path / "best" / "model.zip").read_bytes() == kept
    assert [int(r["timesteps"]) for r in read_rows(tmp_path / "evaluations.csv")] == [0, 64, 128]
    # a session resumed from step 64 drops the rows past it, keeps 64's (not evaluated again)
    again = session(tmp_path, eval_config, [ZERO, ZERO], start_steps=64)
    assert [e.timesteps for e in again.evaluations] == [128]
    assert [int(r["timesteps"]) for r in read_rows(tmp_path / "evaluations.csv")] == [0, 64, 128]
    assert again.evaluations[0].speed_m_s == resumed.best.speed_m_s  # the same policy as step 0's
    assert read_best(tmp_path / "best").timesteps == 0  # as fast, not faster: the earlier stays


def test_a_resumed_training_run_continues_its_evaluations(evaluated_run, tmp_path):
    run = Path(shutil.copytree(evaluated_run, tmp_path / evaluated_run.name))
    before = read_best(run / "best")
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    train(config, resume=run)
    rows = read_rows(run / "evaluations.csv")
    assert [int(r["timesteps"]) for r in rows] == [0, 64, 128, 192]  # 128's row kept, not redone
    after = read_best(run / "best")
    picked = rule_pick(rows)
    assert after.timesteps == int(picked["timesteps"])
    assert after == before or after.speed_m_s > before.speed_m_s


def test_an_evaluation_record_round_trips_and_a_foreign_one_is_refused(tmp_path, eval_config):
    evaluation = session(tmp_path, eval_config, [ZERO]).evaluations[0]
    assert Evaluation.from_yaml(evaluation.to_yaml(), "x") == evaluation
    with pytest.raises(
        ValueError, match=r"best/evaluation.yaml is not an evaluation record: expected the keys"
    ):
        Evaluation.from_yaml("speed_m_s: 1.0\n", "best/evaluation.yaml")


def test_direct_mode_picks_by_falls_alone():
    rows = [
        {"gait": "trot", "generator": "none", "mean_speed_m_s": 0.3, "fell": 0.0, "entrained": 0.0,
         "legs_entrained": 0.0, "episode_reward": 10.0},
    ]  # fmt: skip
    direct = Evaluation.from_rows(0, rows)
    assert not direct.footfalls_scored and direct.qualifies and math.isnan(direct.gait_kept)
    assert set(direct.scalars()) == {"eval/speed_m_s", "eval/falls", "eval/return"}
    fell = Evaluation.from_rows(64, [rows[0] | {"fell": 1.0, "mean_speed_m_s": 0.9}])
    assert not fell.better_than(direct) and direct.better_than(None)


def test_a_multi_gait_run_evaluates_each_gait_and_logs_each(eval_config):
    config = with_overrides(eval_config, {"env": {"multi_gait": ["trot", "pace"], "time_limit_s": 1.0}})
    policy = CPGBaseline()
    evaluation = evaluate_policy(policy, config.env, [200], timesteps=0)
    assert evaluation.episodes == 2 and set(evaluation.per_gait) == {"trot", "pace"}
    assert {"eval/trot/speed_m_s", "eval/pace/gait_kept"} <= set(evaluation.scalars())
    assert agent_title(policy, "cpg") == "hand-tuned CPG (generator cpg)"


# --- bad settings ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("eval_section", "message"),
    [
        (
            {"seeds": [1]},
            r"eval.seeds \[1\] are training env seeds \(train.seed \+ i for i < env.n_envs: 0..31\)",
        ),
        ({"seeds": []}, r"eval.seeds must name at least one seed, got \[\]"),
        ({"every_steps": -1}, r"eval.every_steps must be >= 0 \(0: no evaluation\), got -1"),
        ({"seeds": [300, 300]}, r"eval.seeds must differ .*\[300\] repeat"),
        ({"seeds": [-1]}, r"eval.seeds must be in \[0, 2\*\*32\)"),
        ({"seeds": [200.5]}, r"eval.seeds"),
        ({"every": 10}, r"unknown key 'every'; valid keys are \['every_steps', 'seeds'\]"),
    ],
)
def test_bad_eval_settings_are_refused_naming_them(eval_section, message):
    with pytest.raises(ConfigError, match=message):
        resolve_config(DEFAULT_CONFIG, gait="trot", overrides={"eval": eval_section})


def test_no_evaluation_is_a_setting_of_its_own(tmp_path):
    config = tiny_config(tmp_path, eval={"every_steps": 0, "seeds": []})
    assert not config.eval.enabled
    with pytest.raises(ValueError, match=r"eval.every_steps is 0: this run does not evaluate"):
        EvalCallback(tmp_path, config, None)


def test_the_video_command_films_a_run_s_best_checkpoint_titled_by_it(evaluated_run, tmp_path):
    from test_video import fps_of, title_of

    from agents.analysis.video import main

    argv = ["--episode-s", "0.2", "--width", "64", "--height", "48", "--fps", "25", "--out", str(tmp_path)]
    assert main(["--run", str(evaluated_run / "best"), *argv]) == 0
    (clip,) = tmp_path.iterdir()
    assert clip.name == f"video_ppo_{evaluated_run.name}_best_trot.mp4"
    assert title_of(clip) == f"trained policy ppo:{evaluated_run.name}/best: trot, seed 0"
    assert fps_of(clip) == 25


def test_the_train_command_takes_the_eval_settings_and_refuses_bad_ones(capsys):
    command = importlib.import_module("agents.train")  # (the package's ``train`` is the function)

    args = command.parse_args(["--gait", "trot", "--eval-every-steps", "1000", "--eval-seeds", "300", "301"])
    assert command.overrides_from(args) == {"eval": {"every_steps": 1000, "seeds": [300, 301]}}
    assert command.main(["--gait", "trot", "--eval-seeds", "2"]) == 2  # before any run folder is made
    assert "eval.seeds [2] are training env seeds" in capsys.readouterr().err
