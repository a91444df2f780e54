"""The terrain curriculum and robust residual training: the ground each episode gets, how the
level moves, and a tiny robust run that trains, installs and loads as the ``robust`` variant."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import PPO

import cpg_env
from agents.config import DEFAULT_CONFIG, ConfigError, resolve_config
from agents.curriculum import HARDEST, TerrainCurriculum, TerrainCurriculumCallback, check_level
from agents.envs import make_vec_env
from agents.pretrained import PretrainedNotFoundError, install_pretrained, load_pretrained
from agents.residual_ppo import train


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
    assert robust.env.pushes.size_m_s == (0.0, 1.0)
    assert robust.env.body.mass_scale == (0.7, 1.3) and robust.env.body.latency_s == (0.0, 0.02)
    assert robust.env.terrain.kind == "flat" and robust.env.terrain_curriculum
    assert robust.train.exp_name == "ppo_robust"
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
            "train": {"variant": "robust"},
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
