"""agents/config.py's checks that test_training.py does not cover: the env id, and configs built in
Python rather than read from a file."""

import math

import numpy as np
import pytest
from gymnasium.envs.registration import register, registry

import cpg_env
from agents.config import Config, ConfigError, EnvConfig, PPOConfig, TrainConfig, resolve_config


def test_an_env_id_typo_is_refused_naming_the_registered_ids():
    with pytest.raises(
        ConfigError,
        match=r"env\.env_id 'CPGQuad-v1' is not a registered CPGQuad id; valid ids are \['CPGQuad-v0', 'cpg_env:CPGQuad-v0'",
    ):
        EnvConfig(env_id="CPGQuad-v1")


def test_an_env_id_typo_in_a_config_file_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "config.yaml"
    path.write_text("defaults:\n  env:\n    env_id: CPGquad-v0\n")
    with pytest.raises(
        ConfigError, match=r"config\.yaml.*env_id 'CPGquad-v0' is not a registered CPGQuad id"
    ):
        resolve_config(path, "trot")


def test_an_id_registered_for_the_env_is_accepted_and_another_envs_is_not():
    if "CPGQuadLong-v0" not in registry:
        register(id="CPGQuadLong-v0", entry_point=cpg_env.ENTRY_POINT, max_episode_steps=2000)
    assert EnvConfig(env_id="CPGQuadLong-v0").env_id == "CPGQuadLong-v0"
    assert EnvConfig(env_id="cpg_env:CPGQuad-v0").env_id == "cpg_env:CPGQuad-v0"
    with pytest.raises(ConfigError, match=r"env\.env_id 'Ant-v5' is not a registered CPGQuad id"):
        EnvConfig(env_id="Ant-v5")


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: EnvConfig(n_envs="4"), r"env\.n_envs: expected an integer, got str '4'"),
        (lambda: EnvConfig(n_envs=True), r"env\.n_envs: expected an integer, got bool True"),
        (lambda: EnvConfig(multi_gait="trot"), r"env\.multi_gait: expected a list, got str 'trot'"),
        (
            lambda: EnvConfig(vec_env="fork"),
            r"env\.vec_env: must be one of \['auto', 'dummy', 'subproc', 'native'\], got 'fork'",
        ),
        (lambda: PPOConfig(learning_rate="3e-4"), r"ppo\.learning_rate: expected a number, got str '3e-4'"),
        (lambda: PPOConfig(net_arch=("64",)), r"ppo\.net_arch\[0\]: expected an integer, got str '64'"),
        (lambda: PPOConfig(ent_coef=math.nan), r"ppo\.ent_coef: expected a finite number, got nan"),
        (lambda: PPOConfig(target_kl=-1.0), r"ppo\.target_kl must be > 0 or null, got -1\.0"),
        (lambda: PPOConfig(max_grad_norm=0.0), r"ppo\.max_grad_norm must be > 0, got 0\.0"),
        (
            lambda: TrainConfig(total_timesteps=1.5),
            r"train\.total_timesteps: expected an integer, got float 1\.5",
        ),
        (lambda: TrainConfig(seed=-1), r"train\.seed must be in \[0, 2\*\*32\) \(numpy's seeds\), got -1"),
        (
            lambda: TrainConfig(progress_bar="yes"),
            r"train\.progress_bar: expected true or false, got str 'yes'",
        ),
        (
            lambda: Config(train=TrainConfig(seed=2**32 - 2)),
            r"train\.seed \+ env\.n_envs - 1 = 4294967297 must be < 2\*\*32",
        ),
    ],
)
def test_a_config_built_in_python_is_checked_as_a_file_would_be(build, message):
    with pytest.raises(ConfigError, match=message):
        build()


def test_numpy_numbers_are_taken_where_config_numbers_go():
    train = TrainConfig(seed=np.int64(3), total_timesteps=np.int32(100))
    assert (train.seed, train.total_timesteps) == (3, 100) and type(train.seed) is int
    assert type(PPOConfig(learning_rate=np.float32(0.5)).learning_rate) is float


def test_pushes_and_body_round_trip_through_a_run_configs_yaml():
    import yaml

    env = {
        "pushes": {"kicks": [{"time_s": 4, "dv_xy_m_s": [0, 1]}]},
        "body": {
            "mass_scale": [0.8, 1.2], "com_offset_m": [0, [0, 0.01], 0], "latency_s": 0.02,
            "observation_noise": {"torso_height": 0.01},
        },
    }  # fmt: skip
    config = Config.from_dict({"env": env})
    assert config.env.body.com_offset_m == ((0.0, 0.0), (0.0, 0.01), (0.0, 0.0))
    assert Config.from_dict(yaml.safe_load(yaml.safe_dump(config.to_dict()))) == config
    with pytest.raises(
        ConfigError, match=r"env.body.observation_noise: expected float \| dict\[str, float\]"
    ):
        Config.from_dict({"env": {"body": {"observation_noise": {"torso_height": "loud"}}}})
