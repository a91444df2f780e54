"""Residual PPO: config layering and errors, run folders, resume, reload, zero initial residual, atomic checkpoints.

Budgets are tiny (2 s episodes, 64-step rollouts, a few hundred env steps per run).
"""

import csv
import dataclasses
import hashlib
import inspect
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from agents import callbacks
from agents.config import (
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
    checkpoint_paths,
    load_policy,
    make_env,
    make_vec_env,
    normalize,
    run_episode,
    train,
)
from cpg_env.env import CPGQuadEnv
from cpg_env.gaits import gait_names
from cpg_env.mapping import load_mapping

REPO = Path(__file__).resolve().parent.parent
SHIPPED_CONFIG = REPO / "configs" / "ppo_residual.yaml"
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
    for name in ("latest.zip", "latest_vecnormalize.pkl", "step_000000064.zip", "step_000000128.zip"):
        assert (ckpt / name).is_file(), name
    assert PPO.load(ckpt / "latest.zip").num_timesteps == 128
    assert PPO.load(ckpt / "step_000000064.zip").num_timesteps == 64
    assert not list(ckpt.glob(".*.tmp")), "temporary files left behind"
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
    before, stats_before = load_policy(run)
    assert before.num_timesteps == 128

    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 256}})
    assert train(config, resume=run, command="pytest resume") == run

    after, stats_after = load_policy(run)
    assert after.num_timesteps == before.num_timesteps + 128 == 256
    # the statistics carried on from the checkpoint instead of restarting from zero
    assert stats_after.obs_rms.count >= stats_before.obs_rms.count + 128
    assert (run / "command.txt").read_text().splitlines() == ["pytest tiny run", "pytest resume"]
    with open(run / "progress.csv", newline="") as file:
        timesteps = [int(r["timesteps"]) for r in csv.DictReader(file)]
    assert timesteps == [64, 128, 192, 256]
    assert (run / "checkpoints" / "step_000000256.zip").is_file()


def test_resume_falls_back_to_the_newest_intact_checkpoint_and_says_so(trained_run, tmp_path, capsys):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    (run / "checkpoints" / "latest.zip").write_bytes(b"not a zip")  # a corrupt latest
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    train(config, resume=run, command="pytest resume")
    out = capsys.readouterr().out
    assert "resuming from step_000000128.zip, the newest intact checkpoint; skipped latest: unreadable" in out
    assert load_policy(run)[0].num_timesteps == 192  # 128 from the step checkpoint, then 64 more


def test_a_torn_checkpoint_pair_is_never_resumed_from(trained_run, tmp_path, capsys):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    ckpt = run / "checkpoints"
    # a kill between the two renames of a save: the statistics of one save beside another's model
    shutil.copyfile(ckpt / "step_000000064_vecnormalize.pkl", ckpt / "latest_vecnormalize.pkl")
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    with pytest.raises(
        ValueError,
        match=r"latest.zip \(128 steps\) and latest_vecnormalize.pkl \(64 steps\) are from different saves",
    ):
        load_policy(run)  # evaluating it would pair the wrong statistics with the model
    train(config, resume=run, command="pytest resume")
    assert "skipped latest: model and statistics from different saves" in capsys.readouterr().out


def test_a_failed_resume_leaves_the_run_folder_as_it_was(trained_run, tmp_path):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    for path in (run / "checkpoints").glob("*.zip"):
        path.write_bytes(b"truncated")
    before = {name: (run / name).read_text() for name in ("config.yaml", "command.txt", "git_revision.txt")}
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    with pytest.raises(FileNotFoundError, match=r"no intact checkpoint to resume from .* latest: unreadable"):
        train(config, resume=run, command="pytest resume")
    assert {name: (run / name).read_text() for name in before} == before


def test_the_next_run_removes_temporary_files_a_killed_save_left(trained_run, tmp_path, capsys):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    for name in (".latest.zip.abc.tmp", ".latest_vecnormalize.pkl.def.tmp"):
        (run / "checkpoints" / name).write_bytes(b"half")
    config = with_overrides(load_config(run / "config.yaml"), {"train": {"total_timesteps": 192}})
    train(config, resume=run, command="pytest resume")
    assert "removed 2 temporary file(s) a killed save left behind" in capsys.readouterr().out
    assert not list((run / "checkpoints").glob(".*.tmp"))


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

    callbacks.save_checkpoint(model, vec_normalize, tmp_path / "checkpoints", ("latest",))
    reloaded = ResidualPolicyAgent.load(tmp_path / "checkpoints" / "latest.zip")
    actions, _ = reloaded.predict(observations)
    np.testing.assert_array_equal(actions, expected)
    one_by_one = np.array([reloaded.predict(obs)[0] for obs in observations])
    np.testing.assert_allclose(one_by_one, expected, atol=1e-6)  # batched matmuls round differently

    env = make_env(config.env)
    assert run_episode(env, reloaded, seed=11) == run_episode(env, live, seed=11)
    vec_normalize.close()


def test_agent_loads_from_a_run_folder_with_its_config(trained_run):
    agent = ResidualPolicyAgent.load(trained_run)
    assert agent.config == load_config(trained_run / "config.yaml")
    assert agent.obs_normalizer.training is False
    env = agent.make_env(gait="pace")
    summary = run_episode(env, agent, seed=0)
    assert summary.steps == 100 and np.isfinite(summary.mean_x_velocity_m_s)
    zip_path, vecnorm_path = checkpoint_paths(trained_run)
    assert zip_path == trained_run / "checkpoints" / "latest.zip"
    assert checkpoint_paths(trained_run / "checkpoints" / "step_000000064") == (
        trained_run / "checkpoints" / "step_000000064.zip",
        trained_run / "checkpoints" / "step_000000064_vecnormalize.pkl",
    )


def test_failed_checkpoint_write_keeps_the_previous_latest(trained_run, tmp_path, monkeypatch):
    run = Path(shutil.copytree(trained_run, tmp_path / trained_run.name))
    ckpt = run / "checkpoints"
    model, _ = load_policy(run)
    vec_normalize = VecNormalize.load(
        ckpt / "latest_vecnormalize.pkl", make_vec_env(load_config(run / "config.yaml").env)
    )
    hashes = {name: sha256(ckpt / name) for name in ("latest.zip", "latest_vecnormalize.pkl")}

    def save_half_then_crash(file, *args, **kwargs):
        file.write(b"PK\x03\x04 half a zip archive")
        raise OSError("disk full")

    monkeypatch.setattr(model, "save", save_half_then_crash)
    with pytest.raises(OSError, match="disk full"):
        callbacks.save_checkpoint(model, vec_normalize, ckpt, ("latest",))

    assert {name: sha256(ckpt / name) for name in hashes} == hashes
    assert not list(ckpt.glob(".*.tmp"))
    assert PPO.load(ckpt / "latest.zip").num_timesteps == 128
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
    assert PPO.load(run / "checkpoints" / "latest.zip").num_timesteps == 96
    assert (run / "checkpoints" / "step_000000096_vecnormalize.pkl").is_file()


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
    hand_tuned = run_episode(env, None, seed=5)
    first = run_episode(env, agent, seed=5)
    assert hand_tuned.steps == first.steps == 100
    assert abs(hand_tuned.mean_x_velocity_m_s) > 0.01  # the trot does move
    assert first.mean_x_velocity_m_s == pytest.approx(hand_tuned.mean_x_velocity_m_s, rel=0.03)
    vec_normalize.close()


def test_direct_mode_trains_on_four_hip_targets(tmp_path):
    overrides = TINY | {"env": TINY["env"] | {"action_mode": "direct"}}
    config = resolve_config(SHIPPED_CONFIG, gait="trot", overrides=overrides)
    config = with_overrides(config, {"train": {"total_timesteps": 64, "run_root": str(tmp_path)}})
    assert config.train.exp_name == "ppo_direct" and config.ppo.log_std_init == -0.5
    run = train(config)
    model, _ = load_policy(run)
    assert model.action_space.shape == (4,) and model.observation_space.shape == (50,)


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


def test_env_config_defaults_match_the_env_constructor():
    signature = inspect.signature(CPGQuadEnv.__init__).parameters
    for name, value in EnvConfig().env_kwargs().items():
        default = signature[name].default
        if default is None and dataclasses.is_dataclass(value):
            default = type(value)()  # the env builds its default dataclass from None
        assert value == default, name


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
    assert PPO.load(run / "checkpoints" / "latest.zip").num_timesteps == 128

    bad = write_yaml(tmp_path / "bad.yaml", {"defaults": {"ppo": {"clip": 0.1}}})
    assert script.main(["--config", str(bad)]) == 2
    assert "unknown key 'clip'" in capsys.readouterr().err
