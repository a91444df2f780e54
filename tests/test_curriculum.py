"""The terrain curriculum and robust residual training: the ground each episode gets, how the
level moves, a robust run's start from the flat policy, and a tiny robust run that trains,
installs and loads as the ``robust`` variant."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import PPO

import cpg_env
from agents.config import DEFAULT_CONFIG, ConfigError, load_config, resolve_config
from agents.curriculum import HARDEST, TerrainCurriculum, TerrainCurriculumCallback, check_level
from agents.envs import make_vec_env
from agents.pretrained import (
    PRETRAINED_DIR,
    PretrainedNotFoundError,
    as_agent,
    install_pretrained,
    load_pretrained,
)
from agents.residual_ppo import build_model, normalize, train
from agents.runs import load_checkpoint
from agents.train import overrides_from, parse_args
from agents.warm_start import init_checkpoint, warm_start
from cpg_env.core.env_config import WORLD_SETTINGS
from cpg_env.lab.rollout import make_env as make_agent_env


def curriculum_env(level: float) -> TerrainCurriculum:
    return TerrainCurriculum(cpg_env.make(terrain={"kind": "flat"}, time_limit_s=0.2), level=level)


def drawn_ground(env: TerrainCurriculum, seed: int, episodes: int) -> list[dict]:
    grounds = []
    for k in range(episodes):
        _, info = env.reset(seed=seed if k == 0 else None)
        grounds.append({key: value for key, value in info.items() if key.startswith("terrain")})
    return grounds


def test_level_zero_draws_only_level_ground():
    for ground in drawn_ground(curriculum_env(0.0), seed=1, episodes=6):
        assert ground["terrain_slope_deg"] == 0.0
        assert ground["terrain_roughness_m"] == 0.0 or ground["terrain"] != "rough"
        assert ground["terrain_step_height_m"] == 0.0 or ground["terrain"] != "steps"


def test_the_ground_stays_within_the_level_times_the_hardest_and_uses_every_kind():
    level = 0.5
    grounds = drawn_ground(curriculum_env(level), seed=2, episodes=24)
    assert {g["terrain"] for g in grounds} == set(HARDEST)
    for g in grounds:
        if g["terrain"] == "slope":
            assert abs(g["terrain_slope_deg"]) <= level * HARDEST["slope"]["slope_deg"] + 1e-12
        if g["terrain"] == "rough":
            assert 0.0 <= g["terrain_roughness_m"] <= level * HARDEST["rough"]["roughness_m"] + 1e-12
        if g["terrain"] == "steps":
            assert 0.0 <= g["terrain_step_height_m"] <= level * HARDEST["steps"]["step_height_m"] + 1e-12
    slopes = [g["terrain_slope_deg"] for g in grounds if g["terrain"] == "slope"]
    assert min(slopes) < 0.0 < max(slopes)  # uphill and downhill


def test_the_same_seed_draws_the_same_ground_and_another_seed_other_ground():
    first = drawn_ground(curriculum_env(1.0), seed=3, episodes=5)
    again = drawn_ground(curriculum_env(1.0), seed=3, episodes=5)
    other = drawn_ground(curriculum_env(1.0), seed=4, episodes=5)
    assert first == again
    assert first != other


def kick_sizes(level: float, seed: int) -> list[float]:
    pushes = {"interval_s": 0.1, "size_m_s": [0.0, 2.0], "first_s": 0.0}
    env = TerrainCurriculum(
        cpg_env.make(terrain={"kind": "flat"}, pushes=pushes, time_limit_s=1.0), level=level
    )
    env.reset(seed=seed)
    sizes = []
    for _ in range(50):
        _, _, terminated, truncated, info = env.step(np.zeros(8))
        if np.any(info["push_dv"]):
            sizes.append(float(np.hypot(*info["push_dv"])))
        if terminated or truncated:
            break
    return sizes


def test_the_kicks_grow_with_the_level_within_the_envs_range():
    low, high = kick_sizes(0.25, seed=7), kick_sizes(1.0, seed=7)
    assert len(low) >= 5 and len(high) >= 5
    assert max(low) <= 0.25 * 2.0 + 1e-12
    assert max(high) > 0.5 and max(high) <= 2.0 + 1e-12
    assert kick_sizes(0.0, seed=7) == []  # level 0: every kick drawn is of size 0, so none lands


def test_a_terrain_option_given_by_the_caller_wins_over_the_draw():
    env = curriculum_env(1.0)
    _, info = env.reset(seed=0, options={"terrain": {"kind": "slope", "slope_deg": 3.0}})
    assert (info["terrain"], info["terrain_slope_deg"]) == ("slope", 3.0)


def test_the_curriculum_refuses_an_env_without_terrain_and_a_level_outside_zero_to_one():
    with pytest.raises(ValueError, match="needs an env made with terrain"):
        TerrainCurriculum(cpg_env.make())
    for bad in (-0.1, 1.5, float("nan"), True, "high"):
        with pytest.raises(ValueError, match="a curriculum level must be a number in \\[0, 1\\]"):
            check_level(bad)
    with pytest.raises(ValueError, match="level step must lie in \\(0, 1\\]"):
        TerrainCurriculumCallback(step=0.0)


def test_the_robust_variant_layers_pushes_a_body_and_the_curriculum_on_the_gaits_config():
    flat = resolve_config(DEFAULT_CONFIG, gait="trot")
    robust = resolve_config(DEFAULT_CONFIG, gait="trot", overrides={"train": {"variant": "robust"}})
    assert flat.env.pushes is None and flat.env.body is None and not flat.env.terrain_curriculum
    assert robust.env.pushes.size_m_s == (0.0, 2.0)
    assert robust.env.body.mass_scale == (0.7, 1.3) and robust.env.body.latency_s == (0.0, 0.02)
    assert robust.env.terrain.kind == "flat" and robust.env.terrain_curriculum
    assert robust.train.exp_name == "ppo_robust" and robust.train.init_from == "pretrained"
    assert robust.env.frequency_hz == flat.env.frequency_hz  # the gait's own tuned settings, kept
    with pytest.raises(ConfigError, match=r"env\.terrain_curriculum needs env\.terrain"):
        resolve_config(DEFAULT_CONFIG, gait="trot", overrides={"env": {"terrain_curriculum": True}})


@pytest.fixture(scope="module")
def robust_run(tmp_path_factory):
    overrides = {
        "env": {"n_envs": 4, "time_limit_s": 0.5},  # episodes of 25 steps: several end in 256 steps
        "ppo": {"n_steps": 64, "batch_size": 128, "n_epochs": 1},
        "eval": {"every_steps": 0},
        "train": {
            "variant": "robust",
            "init_from": None,  # a fresh policy: the start from the flat one is tested below
            "total_timesteps": 512,
            "checkpoint_every_steps": 256,
            "log_every_steps": 256,
            "progress_bar": False,
            "tensorboard": False,
            "run_root": str(tmp_path_factory.mktemp("runs")),
        },
    }
    return train(resolve_config(DEFAULT_CONFIG, gait="trot", overrides=overrides), command="pytest robust")


@pytest.mark.parametrize("vec_env", ["dummy", "native"])
def test_the_callback_raises_each_envs_level_after_episodes_that_run_to_their_time_limit(vec_env):
    config = resolve_config(
        DEFAULT_CONFIG,
        gait="trot",
        overrides={
            "train": {"variant": "robust", "init_from": None},
            "env": {"n_envs": 2, "vec_env": vec_env, "time_limit_s": 0.3},
            "ppo": {"batch_size": 64},
        },
    )
    venv = make_vec_env(config.env, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    callback = TerrainCurriculumCallback(step=0.1)
    model.learn(64, callback=callback)
    # 15-step episodes that the standing robot sees out: each ended by its time limit, so each
    # env climbed a step per episode, and its wrapper draws from the new level
    assert np.all(callback.levels > 0.0)
    np.testing.assert_allclose(venv.get_attr("level"), callback.levels)
    venv.close()


def test_a_tiny_robust_run_trains_installs_and_loads_as_the_robust_variant(tmp_path, robust_run):
    dest = tmp_path / "pretrained"
    folder = install_pretrained(robust_run, dest=dest, variant="robust")
    assert folder == dest / "robust" / "trot"
    policy = load_pretrained("trot", root=dest, variant="robust")
    assert policy.config.train.variant == "robust" and policy.config.env.pushes is not None
    env = policy.make_env()
    obs, info = env.reset(seed=5)
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (8,) and np.all(np.isfinite(action))
    assert "push_dv" in info and "body" in info  # the policy's env is the one it trained in
    env.close()
    with pytest.raises(PretrainedNotFoundError, match="no flat pretrained policy"):
        load_pretrained("trot", root=dest)


def test_an_evaluation_agent_of_a_robust_policy_runs_in_the_evaluations_world_not_its_training_one(
    tmp_path, robust_run
):
    install_pretrained(robust_run, dest=tmp_path, variant="robust")
    agent = as_agent(load_pretrained("trot", root=tmp_path, variant="robust"), "robust")
    assert not set(WORLD_SETTINGS) & set(agent.env_kwargs)
    assert agent.env_kwargs["frequency_hz"] == robust_run_config(robust_run).env.frequency_hz
    assert load_config(robust_run / "config.yaml").env.pushes is not None  # it trained kicked
    env = make_agent_env(agent, {"gait": "trot"})
    config = env.unwrapped.config
    assert config.pushes is None and config.body is None and config.terrain is None
    _, info = env.reset(seed=0)
    assert "push_dv" not in info and "body" not in info
    env.close()
    kicked = make_agent_env(
        agent, {"gait": "trot", "pushes": {"kicks": [{"time_s": 0.5, "dv_xy_m_s": [0.0, 1.0]}]}}
    )
    assert kicked.unwrapped.config.pushes.kicks[0].time_s == 0.5 and kicked.unwrapped.config.body is None
    kicked.close()


def robust_run_config(run):
    return load_config(run / "config.yaml")


def robust_config(**train_section) -> object:
    overrides = {"env": {"n_envs": 4}, "train": {"variant": "robust", **train_section}}
    return resolve_config(DEFAULT_CONFIG, gait="trot", overrides=overrides)


def test_a_robust_run_starts_from_the_flat_policy_acting_exactly_as_it_does():
    config = robust_config()
    assert init_checkpoint(config) == PRETRAINED_DIR / "trot"
    source, source_normalize = load_checkpoint(PRETRAINED_DIR / "trot")
    venv = normalize(make_vec_env(config.env, seed=0), config)
    model = build_model(config, venv, seed=0)
    obs = venv.reset()
    fresh_action, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(fresh_action, 0.0)  # a fresh residual policy starts at the CPG
    warm_start(model, venv, PRETRAINED_DIR / "trot")
    np.testing.assert_array_equal(venv.obs_rms.mean, source_normalize.obs_rms.mean)
    np.testing.assert_array_equal(venv.obs_rms.var, source_normalize.obs_rms.var)
    raw = venv.get_original_obs()
    ours, _ = model.predict(venv.normalize_obs(raw), deterministic=True)
    theirs, _ = source.predict(source_normalize.normalize_obs(raw), deterministic=True)
    np.testing.assert_array_equal(ours, theirs)
    assert np.abs(ours).max() > 0.05  # the flat policy's residual, not the fresh one's zero
    assert model.num_timesteps == 0
    venv.close()


def test_init_from_refuses_a_gait_without_a_flat_policy_a_direct_run_and_a_missing_folder(tmp_path):
    bound = resolve_config(DEFAULT_CONFIG, gait="bound", overrides={"train": {"variant": "robust"}})
    with pytest.raises(
        ConfigError, match=r"no flat pretrained policy for gait 'bound'.*gaits that have one: .*trot"
    ):
        init_checkpoint(bound)
    direct = resolve_config(
        DEFAULT_CONFIG,
        gait="trot",
        overrides={"env": {"action_mode": "direct"}, "train": {"variant": "robust"}},
    )
    with pytest.raises(ConfigError, match=r"action_mode='direct'.*--init-from none"):
        init_checkpoint(direct)
    missing = robust_config(init_from=str(tmp_path / "nope"))
    with pytest.raises(ConfigError, match=r"train.init_from='.*nope': no checkpoint at"):
        init_checkpoint(missing)
    with pytest.raises(ConfigError, match=r"train.init_from must be a run or checkpoint folder"):
        robust_config(init_from=" ")
    assert init_checkpoint(robust_config(init_from=None)) is None


def test_init_from_refuses_a_policy_of_another_network_shape():
    config = resolve_config(
        DEFAULT_CONFIG, gait="trot", overrides={"env": {"n_envs": 4}, "ppo": {"net_arch": [32, 32]}}
    )
    venv = normalize(make_vec_env(config.env, seed=0), config)
    model = build_model(config, venv, seed=0)
    with pytest.raises(ConfigError, match=r"policy network differs .*\(64, 54\).*\(32, 54\)"):
        warm_start(model, venv, PRETRAINED_DIR / "trot")
    venv.close()


def test_the_command_line_sets_or_clears_init_from():
    assert overrides_from(parse_args(["--init-from", "none"]))["train"]["init_from"] is None
    assert overrides_from(parse_args(["--init-from", "pretrained"]))["train"]["init_from"] == "pretrained"
    assert "train" not in overrides_from(parse_args([]))
