"""Residual PPO: config layering and errors, run folders, resume, reload, zero initial residual,
atomic checkpoints, damaged files, Ctrl-C and kills (real signals to real training processes), and
the same weights from either vec env.

Budgets are tiny (2 s episodes, 64-step rollouts, a few hundred env steps per run).
"""

import csv
import dataclasses
import hashlib
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from agents import callbacks, runs
from agents.config import (
    DEFAULT_CONFIG,
    Config,
    ConfigError,
    EnvConfig,
    load_config,
    pin_gait_settings,
    resolve_config,
    to_yaml,
    with_overrides,
)
from agents.residual_ppo import (
    GaitSampler,
    ResidualPolicyAgent,
    build_model,
    make_env,
    make_vec_env,
    normalize,
    train,
)
from agents.runs import (
    CheckpointLayoutError,
    CheckpointReadError,
    find_checkpoint,
    load_agent,
    load_checkpoint,
)
from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.env_config import CPGQuadConfig, RewardWeights
from cpg_env.core.gaits import gait_names
from cpg_env.core.mapping import load_mapping
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.rollout import rollout

REPO = Path(__file__).resolve().parent.parent
SHIPPED_CONFIG = DEFAULT_CONFIG
TINY = {
    "env": {"n_envs": 1, "time_limit_s": 2.0},
    "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 2},
    "train": {
        "total_timesteps": 128,
        "checkpoint_every_steps": 64,
        "log_every_steps": 64,
        "progress_bar": False,
        "tensorboard": False,
    },
}


def tiny_config(run_root: Path, **sections) -> Config:
    """The shipped trot config shrunk to a test budget, with ``sections`` overriding it further."""
    config = resolve_config(SHIPPED_CONFIG, gait="trot", overrides=TINY)
    return with_overrides(with_overrides(config, {"train": {"run_root": str(run_root)}}), sections)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def folder_hashes(folder: Path) -> dict[str, str]:
    return {p.name: sha256(p) for p in sorted(folder.iterdir())}


def steps_of(run: Path) -> int:
    """The env steps of a run's newest checkpoint, as loaded."""
    return load_agent(run).model.num_timesteps


def fixed_observations(config: Config, n: int = 20, seed: int = 7) -> np.ndarray:
    """Raw observations from a zero-action rollout (the inputs the agents are compared on)."""
    env = make_env(config.env)
    obs, _ = env.reset(seed=seed)
    observations = [obs]
    for _ in range(n - 1):
        obs, *_ = env.step(np.zeros(env.action_space.shape))
        observations.append(obs)
    env.close()
    return np.array(observations)


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory) -> Path:
    """One tiny training run (with TensorBoard on), shared by the read-only tests."""
    root = tmp_path_factory.mktemp("runs")
    return train(tiny_config(root, train={"tensorboard": True}), command="pytest tiny run")


# --- run folder and checkpoints --------------------------------------------------------------


def test_training_run_writes_checkpoint_config_command_and_revision(trained_run):
    assert re.fullmatch(r"CPGQuad-v0__ppo_residual_trot__0__\d{8}-\d{6}", trained_run.name)
    config = load_config(trained_run / "config.yaml")
    # the run pins the gait's tuned mapping and frequency, so a re-tuning cannot move its gait
    assert config == pin_gait_settings(tiny_config(trained_run.parent, train={"tensorboard": True}))
    tuned = load_mapping("trot")
    assert config.env.mapping == tuned.mapping and config.env.frequency_hz == tuned.frequency_hz
    assert (trained_run / "command.txt").read_text() == "pytest tiny run\n"
    revision = (trained_run / "git_revision.txt").read_text().strip()
    assert revision == "unknown" or re.fullmatch(r"[0-9a-f]{40}(-dirty)?", revision)

    ckpt = trained_run / "checkpoints"
    # one folder per checkpoint, nothing else
    assert sorted(p.name for p in ckpt.iterdir()) == ["step_000000064", "step_000000128"]
    for step in ("step_000000064", "step_000000128"):
        assert sorted(p.name for p in (ckpt / step).iterdir()) == ["model.zip", "vecnormalize.pkl"], step
    assert PPO.load(ckpt / "step_000000128" / "model.zip").num_timesteps == 128
    assert PPO.load(ckpt / "step_000000064" / "model.zip").num_timesteps == 64
    assert list((trained_run / "tensorboard").glob("events.out.tfevents.*"))

    with open(trained_run / "progress.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert tuple(rows[0]) == callbacks.PROGRESS_COLUMNS
    assert [int(r["timesteps"]) for r in rows] == [64, 128]
    assert float(rows[-1]["ep_length_mean"]) == 100.0  # a healthy 2 s episode is 100 control steps
    assert np.isfinite(float(rows[-1]["forward_speed_mean_m_s"]))
    assert float(rows[-1]["wall_time_s"]) > float(rows[0]["wall_time_s"]) > 0


def test_resume_continues_timestep_count_and_vecnormalize_stats(trained_run, tmp_path):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    before = load_agent(run)
    assert before.model.num_timesteps == 128

    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 256}})
    assert train(config, resume=run, command="pytest resume") == run

    after = load_agent(run)
    assert after.model.num_timesteps == before.model.num_timesteps + 128 == 256
    # the statistics carried on from the checkpoint instead of restarting from zero
    assert after.obs_normalizer.obs_rms.count >= before.obs_normalizer.obs_rms.count + 128
    assert (run / "command.txt").read_text().splitlines() == ["pytest tiny run", "pytest resume"]
    with open(run / "progress.csv", newline="") as file:
        timesteps = [int(r["timesteps"]) for r in csv.DictReader(file)]
    assert timesteps == [64, 128, 192, 256]
    assert runs.is_checkpoint(run / "checkpoints" / "step_000000256")


def test_resume_falls_back_to_the_newest_intact_checkpoint_and_says_so(trained_run, tmp_path, capsys):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    (run / "checkpoints" / "step_000000128" / "model.zip").write_bytes(b"not a zip")  # a corrupt newest
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    train(config, resume=run, command="pytest resume")
    out = capsys.readouterr().out
    assert (
        "resuming from step_000000064, the newest intact checkpoint; skipped step_000000128: unreadable"
        in out
    )
    assert steps_of(run) == 192  # 64 from the older checkpoint, then 128 more


def test_a_checkpoint_with_another_saves_files_is_never_loaded_or_resumed_from(trained_run, tmp_path, capsys):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    ckpt = run / "checkpoints"
    # a save cannot tear a checkpoint folder any more, but a hand-copied file can mismatch one
    shutil.copyfile(ckpt / "step_000000064" / "model.zip", ckpt / "step_000000128" / "model.zip")
    mismatch = r"step_000000128/model.zip holds a model of 64 steps, not 128"
    with pytest.raises(CheckpointReadError, match=mismatch):
        load_agent(ckpt / "step_000000128")  # evaluating it would pair the wrong statistics with the model
    # the run folder falls back to the older checkpoint, and says why
    assert load_agent(run).model.num_timesteps == 64
    assert re.search(
        r"loading step_000000064, the newest intact checkpoint; skipped step_000000128: unreadable \(.*"
        + mismatch,
        capsys.readouterr().err,
    )
    (ckpt / "step_000000128" / "model.zip").unlink()  # and one file alone is no checkpoint
    with pytest.raises(FileNotFoundError, match=r"step_000000128 has no model.zip"):
        load_checkpoint(ckpt / "step_000000128")
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    train(config, resume=run, command="pytest resume")
    assert (
        "from step_000000064, the newest intact checkpoint; skipped step_000000128: incomplete (no model.zip)"
        in capsys.readouterr().out
    )


def test_a_failed_resume_leaves_the_run_folder_as_it_was(trained_run, tmp_path):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    for path in (run / "checkpoints").glob("step_*/model.zip"):
        path.write_bytes(b"truncated")
    before = {name: (run / name).read_text() for name in ("config.yaml", "command.txt", "git_revision.txt")}
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    with pytest.raises(FileNotFoundError, match=r"no intact checkpoint in .* step_000000128: unreadable"):
        train(config, resume=run, command="pytest resume")
    assert {name: (run / name).read_text() for name in before} == before


KILLED_SAVE = """
import os, sys
from pathlib import Path
from agents.residual_ppo import make_vec_env
from agents.runs import checkpoint_config, find_checkpoint, load_checkpoint, save_checkpoint

run = Path(sys.argv[1])
checkpoint = find_checkpoint(run)
env_cfg = checkpoint_config(checkpoint).env
model, vec_normalize = load_checkpoint(checkpoint, make_venv=lambda: make_vec_env(env_cfg, seed=None))
model.num_timesteps = 192


def write_half_then_die(file, *args, **kwargs):
    file.write(b"PK half a zip archive")
    file.flush()
    os._exit(9)  # killed: no exception handler, no finally runs


model.save = write_half_then_die
save_checkpoint(model, vec_normalize, run / "checkpoints")
"""


def test_a_save_killed_midway_leaves_the_previous_checkpoint_and_the_next_run_cleans_up(
    trained_run, tmp_path, capsys
):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    ckpt = run / "checkpoints"
    before = folder_hashes(ckpt / "step_000000128")
    killed = subprocess.run([sys.executable, "-c", KILLED_SAVE, str(run)], cwd=REPO, capture_output=True)
    assert killed.returncode == 9, killed.stderr.decode()
    (temp,) = ckpt.glob(".*.tmp")  # the killed save's folder, never renamed into place
    assert temp.name.startswith(".step_000000192.") and temp.is_dir()
    assert sorted(p.name for p in ckpt.iterdir() if not p.name.startswith(".")) == [
        "step_000000064",
        "step_000000128",
    ]
    assert find_checkpoint(run) == ckpt / "step_000000128" and steps_of(run) == 128
    assert folder_hashes(ckpt / "step_000000128") == before

    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    train(config, resume=run, command="pytest resume")
    out = capsys.readouterr().out
    assert "removed 1 temporary checkpoint(s) a killed save left behind" in out
    assert "skipped" not in out  # the newest whole checkpoint is the newest one: nothing to skip
    assert not list(ckpt.glob(".*.tmp"))
    assert steps_of(run) == 192


KILLED_SAVES = """
import os, sys
from pathlib import Path
from agents.residual_ppo import make_vec_env
from agents.runs import checkpoint_config, find_checkpoint, load_checkpoint, save_checkpoint

run = Path(sys.argv[1])
checkpoint = find_checkpoint(run)
env_cfg = checkpoint_config(checkpoint).env
model, vec_normalize = load_checkpoint(checkpoint, make_venv=lambda: make_vec_env(env_cfg, seed=None))


def write_half_then_die(file, *args, **kwargs):
    file.write(b"PK half a zip archive")
    file.flush()
    os._exit(9)


model.save = write_half_then_die
for steps in (192, 256, 320):  # three saves, each in a child process killed halfway through it
    model.num_timesteps = steps
    pid = os.fork()
    if pid == 0:
        save_checkpoint(model, vec_normalize, run / "checkpoints")
    assert os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) == 9
"""


def test_a_save_removes_the_temporary_folders_that_earlier_killed_saves_left(trained_run, tmp_path):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    ckpt = run / "checkpoints"
    killed = subprocess.run([sys.executable, "-c", KILLED_SAVES, str(run)], cwd=REPO, capture_output=True)
    assert killed.returncode == 0, killed.stderr.decode()
    # each killed save removed the one before it: only the last one's folder is left, not three
    (temp,) = ckpt.glob(".*.tmp")
    assert (
        temp.name.startswith(".step_000000320.")
        and (temp / "model.zip").read_bytes() == b"PK half a zip archive"
    )
    for name in (".step_000000192.0badf00d.tmp", ".step_000000256.0badf00d.tmp"):
        shutil.copytree(temp, ckpt / name)  # as a version that let them pile up left them
    model = load_agent(run).model
    vec_normalize = VecNormalize.load(
        ckpt / "step_000000128" / "vecnormalize.pkl", make_vec_env(load_config(run / "config.yaml").env)
    )
    model.num_timesteps = 192
    saved = runs.save_checkpoint(model, vec_normalize, ckpt)
    vec_normalize.close()
    assert sorted(p.name for p in ckpt.iterdir()) == ["step_000000064", "step_000000128", "step_000000192"]
    assert saved == ckpt / "step_000000192" and steps_of(run) == 192


def damage(folder: Path, name: str) -> Path:
    """Truncate model.zip to half, or write garbage over vecnormalize.pkl's opening bytes; the file."""
    path = folder / name
    data = path.read_bytes()
    path.write_bytes(
        data[: len(data) // 2] if name == "model.zip" else data[:2] + b"\xde\xad\xbe\xef" * 16 + data[66:]
    )
    return path


@pytest.mark.parametrize("name", ["model.zip", "vecnormalize.pkl"])
def test_a_damaged_checkpoint_file_is_an_error_naming_it(trained_run, tmp_path, name):
    checkpoint = Path(
        shutil.copytree(trained_run / "checkpoints" / "step_000000128", tmp_path / "step_000000128")
    )
    damaged = damage(checkpoint, name)
    with pytest.raises(CheckpointReadError, match=rf"cannot load {re.escape(str(damaged))}: \w+"):
        load_agent(checkpoint)
    with pytest.raises(CheckpointReadError, match=re.escape(str(damaged))):
        load_checkpoint(checkpoint)


@pytest.mark.parametrize("name", ["model.zip", "vecnormalize.pkl"])
def test_a_run_whose_newest_checkpoint_is_damaged_loads_the_one_before_and_says_so(
    trained_run, tmp_path, capsys, name
):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    damaged = damage(run / "checkpoints" / "step_000000128", name)
    agent = load_agent(run)
    assert agent.model.num_timesteps == 64 and agent.config == load_config(run / "config.yaml")
    err = capsys.readouterr().err
    assert (
        f"[{run.name}] loading step_000000064, the newest intact checkpoint; skipped step_000000128: "
        f"unreadable (cannot load {damaged}: "
    ) in err
    damage(run / "checkpoints" / "step_000000064", name)
    with pytest.raises(
        FileNotFoundError, match=r"no intact checkpoint in .*step_000000128: .*step_000000064: "
    ):
        load_agent(run)


def test_a_run_folder_in_the_old_two_file_layout_is_a_clear_error(trained_run, tmp_path):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    ckpt = run / "checkpoints"
    for step in ("step_000000064", "step_000000128"):
        shutil.move(ckpt / step / "model.zip", ckpt / f"{step}.zip")
        shutil.move(ckpt / step / "vecnormalize.pkl", ckpt / f"{step}_vecnormalize.pkl")
        (ckpt / step).rmdir()
    shutil.copyfile(ckpt / "step_000000128.zip", ckpt / "latest.zip")
    for path in (run, ckpt, ckpt / "latest.zip"):
        with pytest.raises(
            CheckpointLayoutError, match=r"old two-file layout .* expected one folder per checkpoint"
        ):
            load_agent(path)
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    with pytest.raises(CheckpointLayoutError, match=re.escape(str(ckpt))):
        train(config, resume=run, command="pytest resume")


def test_resume_refuses_a_changed_env(trained_run, tmp_path):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    changed = with_overrides(load_config(run / "config.yaml"), {"env": {"max_offset_rad": 0.3}})
    with pytest.raises(ValueError, match=r"env\.max_offset_rad"):
        train(changed, resume=run)


def test_reloaded_agent_acts_exactly_as_the_model_before_saving(tmp_path):
    config = tiny_config(tmp_path)
    vec_normalize = normalize(make_vec_env(config.env, seed=3), config)
    model = build_model(config, vec_normalize, seed=3)
    model.learn(128)
    observations = fixed_observations(config)
    live = ResidualPolicyAgent(model, vec_normalize)
    expected, _ = live.predict(observations)
    # the normalisation matters: the policy sees other inputs than the raw observation
    assert not np.allclose(live.normalize_obs(observations), observations, atol=0.1)
    assert not np.array_equal(model.predict(observations, deterministic=True)[0], expected)

    saved = runs.save_checkpoint(model, vec_normalize, tmp_path / "checkpoints")
    assert saved == tmp_path / "checkpoints" / "step_000000128"
    reloaded = load_agent(saved)
    actions, _ = reloaded.predict(observations)
    np.testing.assert_array_equal(actions, expected)
    one_by_one = np.array([reloaded.predict(obs)[0] for obs in observations])
    np.testing.assert_allclose(one_by_one, expected, atol=1e-6)  # batched matmuls round differently

    env = make_env(config.env)
    (trace, extras), (live_trace, live_extras) = rollout(env, reloaded, 11), rollout(env, live, 11)
    assert extras.episode_reward == live_extras.episode_reward
    np.testing.assert_array_equal(trace.x_m, live_trace.x_m)
    vec_normalize.close()


def test_agent_loads_from_a_run_folder_with_its_config(trained_run):
    agent = load_agent(trained_run)
    assert agent.config == load_config(trained_run / "config.yaml")
    assert agent.obs_normalizer.training is False
    env = agent.make_env(gait="pace")
    trace, extras = rollout(env, agent, 0)
    assert len(trace.t_s) == 1 + 100 and np.all(np.isfinite(extras.x_velocity_m_s))
    assert set(extras.gait_per_sample) == {"pace"}
    ckpt = trained_run / "checkpoints"
    # a run folder, its checkpoints/ folder: the newest checkpoint; a checkpoint folder or its model: that one
    assert find_checkpoint(trained_run) == find_checkpoint(ckpt) == ckpt / "step_000000128"
    assert find_checkpoint(ckpt / "step_000000064") == find_checkpoint(ckpt / "step_000000064" / "model.zip")
    older = load_agent(ckpt / "step_000000064")
    assert older.model.num_timesteps == 64 and older.config == agent.config
    with pytest.raises(FileNotFoundError, match=r"no checkpoint at .*nowhere: expected a run folder"):
        load_agent(trained_run / "nowhere")


def test_failed_checkpoint_write_keeps_the_previous_latest(trained_run, tmp_path, monkeypatch):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    ckpt = run / "checkpoints"
    model = load_agent(run).model
    vec_normalize = VecNormalize.load(
        ckpt / "step_000000128" / "vecnormalize.pkl", make_vec_env(load_config(run / "config.yaml").env)
    )
    hashes = folder_hashes(ckpt / "step_000000128")

    def save_half_then_crash(file, *args, **kwargs):
        file.write(b"PK\x03\x04 half a zip archive")
        raise OSError("disk full")

    monkeypatch.setattr(model, "save", save_half_then_crash)
    with pytest.raises(OSError, match="disk full"):
        runs.save_checkpoint(model, vec_normalize, ckpt)  # the same step: it would replace the folder

    assert folder_hashes(ckpt / "step_000000128") == hashes
    assert not list(ckpt.glob(".*.tmp"))
    assert steps_of(run) == 128
    vec_normalize.close()


def test_keyboard_interrupt_writes_a_final_checkpoint(tmp_path, monkeypatch):
    def interrupt_after_96_steps(self):
        if self.num_timesteps >= 96:
            raise KeyboardInterrupt
        return True

    monkeypatch.setattr(callbacks.ProgressCallback, "_on_step", interrupt_after_96_steps)
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config(tmp_path, train={"total_timesteps": 1024}))
    (run,) = tmp_path.iterdir()
    assert steps_of(run) == 96
    assert runs.is_checkpoint(run / "checkpoints" / "step_000000096")


def _sigint_at(num_timesteps: int):
    """A ProgressCallback._on_step that presses Ctrl-C (a real SIGINT) once at ``num_timesteps``."""

    def on_step(self):
        if self.num_timesteps == num_timesteps:
            os.kill(os.getpid(), signal.SIGINT)
        return True

    return on_step


def test_ctrl_c_stops_at_the_next_step_and_saves_a_final_checkpoint(
    tmp_path, monkeypatch, capsys, ctrl_c_raises
):
    monkeypatch.setattr(callbacks.ProgressCallback, "_on_step", _sigint_at(96))
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config(tmp_path, train={"total_timesteps": 1024}))
    (run,) = tmp_path.iterdir()
    out = capsys.readouterr().out
    assert "Ctrl-C: stopping at the next env step to save a final checkpoint" in out
    assert f"interrupted at 96 steps; checkpoint step_000000096 saved. Resume with --resume {run}" in out
    assert steps_of(run) == 96  # the step the request landed on: no rollout step after it
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # Ctrl-C is given back


def test_a_run_started_with_ctrl_c_ignored_keeps_ignoring_it(tmp_path, monkeypatch):
    # a background job (nohup, `&`): its starter chose to ignore SIGINT, and training keeps that
    monkeypatch.setattr(callbacks.ProgressCallback, "_on_step", _sigint_at(96))
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        train(tiny_config(tmp_path, train={"total_timesteps": 256}))
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
    (run,) = tmp_path.iterdir()
    assert steps_of(run) == 256  # the SIGINT at step 96 stopped nothing


@pytest.mark.parametrize("moment", ["while writing", "while renaming"])
def test_a_second_ctrl_c_during_the_final_save_leaves_no_torn_checkpoint_and_says_so(
    tmp_path, monkeypatch, capsys, moment, ctrl_c_raises
):
    # The first Ctrl-C lands at step 96; the second comes inside the final save, either while its
    # files are written (the save is abandoned) or at its rename (which completes first).
    monkeypatch.setattr(callbacks.ProgressCallback, "_on_step", _sigint_at(96))
    real_save, real_replace = PPO.save, os.replace

    def save_then_ctrl_c(self, path, *args, **kwargs):
        real_save(self, path, *args, **kwargs)
        if self.num_timesteps == 96 and moment == "while writing":
            os.kill(os.getpid(), signal.SIGINT)

    def replace_with_ctrl_c(src, dst, *args, **kwargs):
        if Path(dst).name == "step_000000096":
            os.kill(os.getpid(), signal.SIGINT)  # held back until the rename is done
        return real_replace(src, dst, *args, **kwargs)

    monkeypatch.setattr(PPO, "save", save_then_ctrl_c)
    if moment == "while renaming":
        monkeypatch.setattr(os, "replace", replace_with_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config(tmp_path, train={"total_timesteps": 1024}))
    (run,) = tmp_path.iterdir()
    ckpt = run / "checkpoints"
    last = "step_000000064" if moment == "while writing" else "step_000000096"
    out = capsys.readouterr().out
    assert (
        f"interrupted again during the final save at 96 steps; the last whole checkpoint is {last}. "
        f"Resume with --resume {run}" in out
    )
    assert not list(ckpt.glob(".*.tmp")), "the abandoned save left its temporary folder"
    assert sorted(p.name for p in ckpt.iterdir()) == sorted({"step_000000064", last})
    assert find_checkpoint(run) == ckpt / last and steps_of(run) == int(last[5:])


class _CtrlCAtWrite:
    """A file that presses Ctrl-C (a real SIGINT to this process) at its ``nth`` write, which comes
    from inside torch's zip writer, before handing the bytes on."""

    def __init__(self, file, nth: int) -> None:
        self.file, self.nth, self.writes = file, nth, 0

    def write(self, data) -> int:
        self.writes += 1
        if self.writes == self.nth:
            os.kill(os.getpid(), signal.SIGINT)
        return self.file.write(data)

    def flush(self) -> None:
        self.file.flush()


@pytest.mark.parametrize("nth_write", [2, 12])
def test_a_ctrl_c_inside_torchs_zip_writer_abandons_the_save_with_keyboard_interrupt(
    trained_run, tmp_path, monkeypatch, ctrl_c_raises, nth_write
):
    # Raised inside torch.save, the KeyboardInterrupt became "inline_container.cc ... unexpected pos"
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    ckpt = run / "checkpoints"
    before = folder_hashes(ckpt / "step_000000128")
    model = load_agent(run).model
    vec_normalize = VecNormalize.load(
        ckpt / "step_000000128" / "vecnormalize.pkl", make_vec_env(load_config(run / "config.yaml").env)
    )
    model.num_timesteps = 192
    real_save = torch.save
    monkeypatch.setattr(
        torch, "save", lambda obj, f, *a, **kw: real_save(obj, _CtrlCAtWrite(f, nth_write), *a, **kw)
    )
    try:
        with pytest.raises(KeyboardInterrupt):
            runs.save_checkpoint(model, vec_normalize, ckpt)
    finally:
        vec_normalize.close()
    assert sorted(p.name for p in ckpt.iterdir()) == ["step_000000064", "step_000000128"]  # no temp either
    assert folder_hashes(ckpt / "step_000000128") == before


def _train_process(tmp_path: Path, args: list[str], log: Path) -> subprocess.Popen:
    """``python -m agents.train`` (on the tiny config unless it resumes), stdout appended to
    ``log``, with Ctrl-C as a terminal gives it: the default action, whatever this process
    started with (a pytest run in the background ignores it)."""
    if "--resume" not in args:
        tiny = write_yaml(tmp_path / "tiny.yaml", {"defaults": TINY})
        args = ["--config", str(tiny), "--run-root", str(tmp_path / "runs"), *args]
    with open(log, "a") as out:
        return subprocess.Popen(
            [sys.executable, "-m", "agents.train", *args],
            cwd=REPO,
            stdout=out,
            stderr=subprocess.PIPE,
            text=True,
            env=os.environ | {"PYTHONUNBUFFERED": "1"},
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )


def _wait_for(ready: Callable[[], bool], proc: subprocess.Popen, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready():
        if proc.poll() is not None:
            pytest.fail(f"the training process ended early (rc {proc.returncode}): {proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the training process did not get there in {timeout_s} s")
        time.sleep(0.005)


@pytest.mark.parametrize("gap_s", [0.0, 0.01, 0.05, 0.1, 0.3])
def test_a_second_ctrl_c_at_any_moment_exits_130_with_the_message_and_a_resumable_run(tmp_path, gap_s):
    # gaps that land the second Ctrl-C together with the first, in the final save, after it, in the exit
    log = tmp_path / "stdout.txt"
    proc = _train_process(tmp_path, ["--total-timesteps", "100000", "--no-progress-bar"], log)
    # training, with a first checkpoint to fall back on (saved as the second rollout starts)
    _wait_for(lambda: any(tmp_path.glob("runs/*/checkpoints/step_*")), proc)
    os.kill(proc.pid, signal.SIGINT)
    time.sleep(gap_s)
    os.kill(proc.pid, signal.SIGINT)  # (a process that already exited is a zombie until reaped: no error)
    _, err = proc.communicate(timeout=120)
    out = log.read_text()
    assert proc.returncode == 130, f"rc {proc.returncode}\n{out}\n{err}"
    assert "Traceback" not in err and "Exception ignored" not in err, err
    (run,) = (tmp_path / "runs").iterdir()
    resume = re.escape(f". Resume with --resume {run}\n")
    saved = re.findall(r"interrupted at \d+ steps; checkpoint (step_\d+) saved" + resume, out)
    abandoned = re.findall(
        r"interrupted again (?:during|before) the final save at \d+ steps; "
        r"the last whole checkpoint is (step_\d+)" + resume,
        out,
    )
    assert len(saved + abandoned) == 1, f"not one outcome, said once:\n{out}"
    ckpt = run / "checkpoints"
    named = ckpt / (saved + abandoned)[0]
    assert all(runs.is_checkpoint(path) for path in ckpt.iterdir()), sorted(
        ckpt.iterdir()
    )  # no temp, none torn
    assert find_checkpoint(run) == named
    steps = int(named.name.removeprefix("step_"))
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": steps + 64}})
    train(config, resume=run, command="pytest resume")
    assert steps_of(run) == steps + 64


def _progress_steps(run: Path) -> list[int]:
    """The timesteps of progress.csv's whole rows (a row being written has no end yet)."""
    path = run / "progress.csv"
    lines = path.read_text().splitlines(keepends=True)[1:] if path.exists() else []
    return [int(line.split(",")[0]) for line in lines if line.endswith("\n")]


def test_progress_csv_has_one_row_per_step_after_kills_and_resumes(tmp_path, capsys):
    # 64-step rollouts, a checkpoint every 128 steps: a kill after a row of an odd multiple of 64
    # loses that row's steps, which the resumed session logs again
    log = tmp_path / "stdout.txt"
    args = ["--total-timesteps", "100000", "--checkpoint-every-steps", "128", "--no-progress-bar"]
    first = _train_process(tmp_path, args, log)
    runs_dir = tmp_path / "runs"
    _wait_for(lambda: runs_dir.exists() and any(192 in _progress_steps(r) for r in runs_dir.iterdir()), first)
    first.send_signal(signal.SIGKILL)
    first.wait(timeout=60)
    (run,) = runs_dir.iterdir()
    second = _train_process(tmp_path, ["--resume", str(run), "--no-progress-bar"], log)
    _wait_for(lambda: 320 in _progress_steps(run), second)
    second.send_signal(signal.SIGKILL)
    second.wait(timeout=60)
    assert f"{run.name}] progress.csv: dropped" in log.read_text()  # the second session found the first's row

    newest = int(find_checkpoint(run).name.removeprefix("step_"))
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": newest + 128}})
    train(config, resume=run, command="pytest resume")
    assert _progress_steps(run) == list(range(64, newest + 128 + 1, 64))
    with open(run / "progress.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    walls = [float(r["wall_time_s"]) for r in rows]
    assert walls == sorted(walls)  # the wall clock continues from the kept rows


def test_the_same_seed_trains_the_same_weights_with_either_vec_env(tmp_path):
    # SB3's DummyVecEnv stores rewards as float32, its SubprocVecEnv kept the envs' float64: the
    # return statistics, and the weights with them, differed
    agents = {}
    for vec_env in ("dummy", "subproc"):
        config = tiny_config(tmp_path / vec_env, env={"n_envs": 2, "vec_env": vec_env}, ppo={"n_steps": 32})
        agents[vec_env] = load_agent(train(config, command="pytest"))
    dummy, subproc = agents["dummy"], agents["subproc"]
    weights = dummy.model.policy.state_dict()
    assert list(subproc.model.policy.state_dict()) == list(weights)
    for name, tensor in subproc.model.policy.state_dict().items():
        np.testing.assert_array_equal(tensor.numpy(), weights[name].numpy(), err_msg=name)
    for stats in ("obs_rms", "ret_rms"):
        for field in ("mean", "var", "count"):
            expected = getattr(getattr(dummy.obs_normalizer, stats), field)
            np.testing.assert_array_equal(getattr(getattr(subproc.obs_normalizer, stats), field), expected)


# --- the zero residual at initialisation -------------------------------------------------------


def test_initial_policy_is_the_hand_tuned_gait(tmp_path):
    config = tiny_config(tmp_path)
    vec_normalize = normalize(make_vec_env(config.env, seed=0), config)
    model = build_model(config, vec_normalize, seed=0)
    agent = ResidualPolicyAgent(model, vec_normalize)
    actions, _ = agent.predict(fixed_observations(config))
    assert np.abs(actions).max() < 0.05
    std = model.policy.log_std.exp().detach().numpy()
    np.testing.assert_allclose(std, np.exp(config.ppo.log_std_init), rtol=1e-6)

    env = make_env(config.env)
    (hand_tuned, zero), (first, acted) = rollout(env, ZeroResidual(), 5), rollout(env, agent, 5)
    assert len(hand_tuned.t_s) == len(first.t_s) == 1 + 100
    speed, first_speed = zero.x_velocity_m_s[1:].mean(), acted.x_velocity_m_s[1:].mean()
    assert abs(speed) > 0.01  # the trot does move
    assert first_speed == pytest.approx(speed, rel=0.03)
    vec_normalize.close()


def test_direct_mode_trains_on_four_hip_targets(tmp_path):
    overrides = TINY | {"env": TINY["env"] | {"action_mode": "direct"}}
    config = resolve_config(SHIPPED_CONFIG, gait="trot", overrides=overrides)
    config = with_overrides(config, {"train": {"total_timesteps": 64, "run_root": str(tmp_path)}})
    assert config.train.exp_name == "ppo_direct" and config.ppo.log_std_init == -0.5
    run = train(config)
    model = load_agent(run).model
    assert model.action_space.shape == (4,) and model.observation_space.shape == (36,)


# --- environments -----------------------------------------------------------------------------


def test_gait_sampler_draws_reproducibly_from_the_seed():
    gaits = ("trot", "pace", "bound")

    def drawn(seed):
        env = GaitSampler(CPGQuadEnv(time_limit_s=1.0), gaits)
        names = [env.reset(seed=seed)[1]["gait"]]
        names += [env.reset()[1]["gait"] for _ in range(11)]
        return names

    first = drawn(seed=4)
    assert first == drawn(seed=4)
    assert set(first) == set(gaits)
    assert first != drawn(seed=5)
    env = GaitSampler(CPGQuadEnv(time_limit_s=1.0), gaits)
    assert env.reset(seed=0, options={"gait": "walk_lateral"})[1]["gait"] == "walk_lateral"
    multi = EnvConfig(multi_gait=gaits, time_limit_s=1.0)
    assert isinstance(make_env(multi), GaitSampler)
    assert make_env(multi, gait="pace").reset(seed=0)[1]["gait"] == "pace"  # evaluation on one gait


@pytest.mark.parametrize("vec_env", ["dummy", "subproc"])
def test_env_i_is_seeded_with_seed_plus_i(vec_env):
    env_cfg = dataclasses.replace(EnvConfig(time_limit_s=1.0, reset_noise_scale=0.1), vec_env=vec_env)
    venv = make_vec_env(env_cfg, n_envs=2, seed=10)
    try:
        observations = venv.reset()
    finally:
        venv.close()
    for i in range(2):
        expected, _ = CPGQuadEnv(time_limit_s=1.0, reset_noise_scale=0.1).reset(seed=10 + i)
        np.testing.assert_array_equal(observations[i], expected)


# --- configuration ----------------------------------------------------------------------------


def write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"defaults": {}, "gaitz": {}}, "gaitz"),
        ({"defaults": {"algo": {}}}, "algo"),
        ({"defaults": {"ppo": {"lerning_rate": 1e-3}}}, "lerning_rate"),
        ({"defaults": {"env": {"reward_weights": {"forwrd": 1.0}}}}, "forwrd"),
        ({"gaits": {"trot": {"env": {"max_ofset_rad": 0.1}}}}, "max_ofset_rad"),
        ({"gaits": {"trto": {}}}, "trto"),
        ({"direct": {"train": {"total_steps": 10}}}, "total_steps"),
    ],
)
def test_unknown_config_key_is_named_with_the_valid_ones(tmp_path, data, key):
    path = write_yaml(tmp_path / "bad.yaml", data)
    with pytest.raises(ValueError, match=re.escape(repr(key))) as error:
        resolve_config(path, gait="trot")
    assert "valid" in str(error.value)


def test_unknown_override_key_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"'n_env'.*valid keys are \[.*'n_envs'"):
        resolve_config(SHIPPED_CONFIG, overrides={"env": {"n_env": 2}})


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"ppo": {"n_steps": "many"}}, r"ppo\.n_steps: expected an integer, got str 'many'"),
        ({"ppo": {"n_steps": 64.5}}, r"ppo\.n_steps: expected an integer"),
        ({"env": {"n_envs": True}}, r"env\.n_envs: expected an integer, got bool"),
        ({"ppo": {"net_arch": 64}}, r"ppo\.net_arch: expected a list"),
        ({"env": {"norm_obs": "yes please"}}, r"env\.norm_obs: expected true or false"),
        ({"env": {"action_mode": "torque"}}, r"env\.action_mode: must be one of \['residual', 'direct'\]"),
        ({"env": {"gait": "gallop"}}, r"unknown gait 'gallop'"),
        ({"ppo": {"batch_size": 4096}}, r"batch_size=4096 is larger than a rollout"),
    ],
)
def test_wrong_value_gives_a_clear_error(tmp_path, section, message):
    path = write_yaml(tmp_path / "bad.yaml", {"defaults": section})
    with pytest.raises(ValueError, match=message):
        resolve_config(path)


def test_layers_apply_defaults_then_gait_then_direct_then_overrides(tmp_path):
    path = tmp_path / "layers.yaml"
    path.write_text(
        "defaults: {ppo: {learning_rate: 3e-4, n_epochs: 3, ent_coef: 0.01}, train: {seed: 1}}\n"
        "gaits: {pace: {ppo: {n_epochs: 5, ent_coef: 0.02}}}\n"
        "direct: {ppo: {ent_coef: 0.03}, train: {exp_name: scratch}}\n"
    )
    assert resolve_config(path).ppo.learning_rate == 3e-4  # YAML 1.1 would read "3e-4" as a string
    assert resolve_config(path, gait="trot").ppo.n_epochs == 3
    pace = resolve_config(path, gait="pace")
    assert (pace.env.gait, pace.ppo.n_epochs, pace.ppo.ent_coef, pace.train.exp_name) == (
        "pace",
        5,
        0.02,
        "ppo_residual",
    )
    direct = resolve_config(
        path, gait="pace", overrides={"env": {"action_mode": "direct"}, "train": {"seed": 9}}
    )
    assert (direct.ppo.n_epochs, direct.ppo.ent_coef, direct.train.exp_name, direct.train.seed) == (
        5,
        0.03,
        "scratch",
        9,
    )
    multi = resolve_config(path, gait="pace", overrides={"env": {"multi_gait": ["trot", "pace"]}})
    assert multi.ppo.n_epochs == 3  # per-gait tuning does not apply to a policy shared by gaits
    assert multi.run_name("T") == "CPGQuad-v0__ppo_residual_multi-trot-pace__1__T"


@pytest.mark.parametrize("gait", gait_names())
def test_shipped_config_resolves_for_every_gait_and_mode(gait):
    for mode in ("residual", "direct"):
        config = resolve_config(SHIPPED_CONFIG, gait=gait, overrides={"env": {"action_mode": mode}})
        assert config.env.gait == gait and config.env.action_mode == mode


def test_resolved_config_round_trips_through_yaml(tmp_path):
    config = resolve_config(
        SHIPPED_CONFIG,
        gait="bound",
        overrides={"env": {"multi_gait": ["trot", "bound"], "target_speed": 0.4}},
    )
    to_yaml(config, tmp_path / "config.yaml")
    assert load_config(tmp_path / "config.yaml") == config
    # a run's resolved config.yaml is also a valid --config
    assert resolve_config(tmp_path / "config.yaml") == config


def test_a_run_config_reaches_every_env_setting_including_the_cpg_ones(tmp_path):
    # the settings the training config could not set before: g, r0, zero_lag, cpg_start, the ramp
    cpg = {"g": 2.5, "r0": 0.8, "zero_lag": "seed", "cpg_start": "cold", "switch_ramp_cycles": 1.5}
    path = write_yaml(tmp_path / "cpg.yaml", {"defaults": {"env": {**cpg, "reward_weights": {"yaw": 0.1}}}})
    config = resolve_config(path, gait="pace")
    env = make_env(config.env)
    try:
        settings = env.unwrapped.config
        assert settings == config.env.settings()
        assert {k: getattr(settings, k) for k in cpg} == cpg
        assert settings.reward_weights == RewardWeights(yaw=0.1) and settings.gait == "pace"
        assert env.unwrapped.generator.network.params.g == 2.5
    finally:
        env.close()
    # one set of defaults: a default run config is the env's default settings
    assert EnvConfig().settings() == CPGQuadConfig()
    with pytest.raises(ConfigError, match=r"env: zero_lag must be one of \('exact', 'seed'\), got 'sed'"):
        EnvConfig(zero_lag="sed")


# --- the command line -------------------------------------------------------------------------


def test_train_script_runs_and_reports_bad_keys(tmp_path, capsys, load_script):
    script = load_script("train")
    args = script.parse_args(
        ["--gait", "pace", "--multi-gait", "trot", "pace", "--action-mode", "direct", "--n-envs", "3"]
    )
    assert script.overrides_from(args) == {
        "env": {"multi_gait": ["trot", "pace"], "action_mode": "direct", "n_envs": 3}
    }

    tiny = write_yaml(tmp_path / "tiny.yaml", {"defaults": TINY})
    argv = [
        "--config",
        str(tiny),
        "--total-timesteps",
        "64",
        "--seed",
        "2",
        "--run-root",
        str(tmp_path / "runs"),
    ]
    assert script.main(argv) == 0
    (run,) = (tmp_path / "runs").iterdir()
    assert run.name.startswith("CPGQuad-v0__ppo_residual_trot__2__")
    assert script.main(["--resume", str(run), "--total-timesteps", "128", "--no-progress-bar"]) == 0
    assert steps_of(run) == 128

    bad = write_yaml(tmp_path / "bad.yaml", {"defaults": {"ppo": {"clip": 0.1}}})
    assert script.main(["--config", str(bad)]) == 2
    assert "unknown key 'clip'" in capsys.readouterr().err


def test_the_train_script_is_a_shim_of_agents_train(load_script):
    import agents.train

    script = load_script("train")
    for name in ("parse_args", "overrides_from", "main"):
        assert getattr(script, name) is getattr(agents.train, name)
    # the shipped config is the default, so that a wheel (no checkout, no configs/) trains too
    assert agents.train.parse_args(["--gait", "trot"]).config is None


def test_python_m_agents_train_trains_a_tiny_run_with_tensorboard_logs(tmp_path, monkeypatch):
    import agents.train
    from agents.train import main

    tiny = write_yaml(
        tmp_path / "tiny.yaml", {"defaults": TINY | {"train": TINY["train"] | {"tensorboard": True}}}
    )
    # as `python -m agents.train ...` runs: the module's own file is sys.argv[0]
    argv = [
        "--config",
        str(tiny),
        "--gait",
        "pace",
        "--total-timesteps",
        "64",
        "--run-root",
        str(tmp_path / "runs"),
    ]
    monkeypatch.setattr(sys, "argv", [agents.train.__file__, *argv])
    assert main() == 0
    (run,) = (tmp_path / "runs").iterdir()
    assert run.name.startswith("CPGQuad-v0__ppo_residual_pace__0__")
    assert steps_of(run) == 64 and load_config(run / "config.yaml").env.gait == "pace"
    assert list((run / "tensorboard").glob("events.out.tfevents.*"))
    assert (run / "command.txt").read_text().split()[1:3] == ["-m", "agents.train"]
    # a missing config file is exit code 2, which cpgquad-train passes on
    assert main(["--config", str(tmp_path / "missing.yaml")]) == 2
