"""Training logs: each reward term, the fall rate and the gait verdict reach TensorBoard and progress.csv."""

from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_training import tiny_config

from agents.callbacks import EPISODE_SCALARS, PROGRESS_COLUMNS, REWARD_SCALARS, truncate_progress
from agents.episode_stats import ENTRAINED_KEY, FELL_KEY, REWARD_SUM_KEYS, EpisodeStats
from agents.residual_ppo import train
from cpg_env.core.env import CPGQuadEnv
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.evaluation import score_episode
from cpg_env.lab.rollout import default_warmup_s, make_env, rollout

# 1 s episodes (50 steps) over 4 rollouts of 64 steps: several finished episodes per log
LOGS = {"env": {"time_limit_s": 1.0}, "train": {"total_timesteps": 256, "tensorboard": True}}


@pytest.fixture(scope="module")
def logged_run(tmp_path_factory) -> Path:
    return train(tiny_config(tmp_path_factory.mktemp("runs"), **LOGS), command="pytest logs")


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def tensorboard_scalars(run: Path) -> dict[str, list[float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = (run / "tensorboard").glob("events.out.tfevents.*")
    accumulator = EventAccumulator(str(events))
    accumulator.Reload()
    return {tag: [e.value for e in accumulator.Scalars(tag)] for tag in accumulator.Tags()["scalars"]}


def test_every_reward_term_fall_rate_and_verdict_are_in_progress_csv(logged_run):
    rows = read_rows(logged_run / "progress.csv")
    assert tuple(rows[0]) == PROGRESS_COLUMNS
    assert [int(r["timesteps"]) for r in rows] == [64, 128, 192, 256]
    assert list(REWARD_SCALARS) == [
        "reward/forward", "reward/healthy", "reward/energy", "reward/action",
        "reward/drift", "reward/yaw", "reward/gait",
    ]  # fmt: skip
    for row in rows:
        values = {key: float(row[key]) for key in EPISODE_SCALARS}
        assert all(math.isfinite(v) for v in values.values()), values
        # the terms' per-episode sums add up to the episode return (Monitor rounds it to 1e-6)
        terms = sum(values[key] for key in REWARD_SCALARS)
        assert terms == pytest.approx(values["reward/total"], abs=1e-5)
        assert values["reward/total"] == pytest.approx(float(row["ep_reward_mean"]))
        assert 0.0 <= values["rollout/fall_rate"] <= 1.0
        assert 0.0 <= values["rollout/entrained_rate"] <= 1.0
    assert float(rows[-1]["reward/healthy"]) > 0  # the healthy bonus is paid on every step


def test_the_same_scalars_reach_tensorboard(logged_run):
    scalars = tensorboard_scalars(logged_run)
    csv_last = read_rows(logged_run / "progress.csv")[-1]
    for key in (*EPISODE_SCALARS, "rollout/ep_forward_speed_mean_m_s", "rollout/ep_rew_mean"):
        assert key in scalars, (key, sorted(scalars))
        assert len(scalars[key]) == 4 and np.all(np.isfinite(scalars[key])), key
    for key in EPISODE_SCALARS:  # TensorBoard stores float32
        assert scalars[key][-1] == pytest.approx(float(csv_last[key]), rel=1e-6, abs=1e-6), key
    terms = sum(scalars[key][-1] for key in REWARD_SCALARS)
    assert terms == pytest.approx(scalars["rollout/ep_rew_mean"][-1], rel=1e-5)


def test_a_resumed_run_keeps_an_older_progress_csv_s_columns(logged_run, tmp_path):
    run = Path(shutil.copytree(logged_run, tmp_path / logged_run.name))
    old_columns = PROGRESS_COLUMNS[: PROGRESS_COLUMNS.index("env_steps_per_s") + 1]
    rows = read_rows(run / "progress.csv")
    with open(run / "progress.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=old_columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    resumed_config = tiny_config(
        tmp_path, env=LOGS["env"], train={"total_timesteps": 320, "tensorboard": False}
    )
    train(resumed_config, resume=run)
    resumed = read_rows(run / "progress.csv")
    assert tuple(resumed[0]) == old_columns
    assert [int(r["timesteps"]) for r in resumed] == [64, 128, 192, 256, 320]
    assert float(resumed[-1]["ep_length_mean"]) == 50.0


class _LastInfo:
    """A rollout recorder that keeps the last step's info."""

    def begin_episode(self, env, observation, info, label):
        self.info = None

    def record_step(self, env, observation, action, reward, info):
        self.info = info

    def end_episode(self, env):
        pass


class _Constant:
    """A residual held at one value: it drags the feet off the table."""

    name = "constant"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.ones(8), None


@pytest.mark.parametrize(("agent", "entrained"), [(ZeroResidual(), 1.0), (_Constant(), 0.0)])
def test_episode_stats_give_score_episodes_verdict_and_the_return(agent, entrained):
    env = EpisodeStats(make_env(agent, {"gait": "trot", "time_limit_s": 4.0}))
    last = _LastInfo()
    trace, extras = rollout(env, agent, seed=0, recorder=last)
    row = score_episode(trace, extras, env.unwrapped.robot.total_mass_kg, warmup_s=default_warmup_s(4.0))
    env.close()
    assert last.info[ENTRAINED_KEY] == row["entrained"] == entrained
    assert last.info[FELL_KEY] == row["fell"] == 0.0
    assert sum(last.info[key] for key in REWARD_SUM_KEYS) == pytest.approx(extras.episode_reward, abs=1e-9)


def test_direct_mode_has_no_verdict():
    env = EpisodeStats(CPGQuadEnv(action_mode="direct", time_limit_s=0.5))
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        if terminated or truncated:
            break
    env.close()
    assert math.isnan(info[ENTRAINED_KEY])


def test_truncating_progress_csv_drops_rows_past_the_checkpoint_and_a_torn_last_row(logged_run, tmp_path):
    path = tmp_path / "progress.csv"
    shutil.copyfile(logged_run / "progress.csv", path)
    lines = path.read_text().splitlines(keepends=True)
    assert [line.split(",")[0] for line in lines[1:]] == ["64", "128", "192", "256"]
    path.write_text("".join(lines) + "3")  # killed while writing the next row: "320,..." cut after "3"
    assert truncate_progress(path, 128) == 3
    assert path.read_text() == "".join(lines[:3])
    assert truncate_progress(path, 128) == 0  # nothing more to drop: the file is left as it is
    assert [int(r["timesteps"]) for r in read_rows(path)] == [64, 128]
    assert not list(tmp_path.glob(".*.tmp"))
