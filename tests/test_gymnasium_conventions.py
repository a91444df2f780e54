"""CPGQuad-v0 against what code written for Gymnasium's MuJoCo envs expects of an env."""

import shutil

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

import cpg_env
from cpg_env.env import CPGQuadEnv
from cpg_env.robot import ASSETS_DIR, DEFAULT_XML


def test_registration_has_a_time_limit_that_truncates_where_the_env_does():
    env = gym.make("CPGQuad-v0")
    assert env.spec.max_episode_steps == 1000
    wrapped = gym.wrappers.TimeAwareObservation(env)  # refused an env without max_episode_steps
    obs, _ = wrapped.reset(seed=0)
    assert obs.shape == (55,)
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, info = wrapped.step(np.zeros(8))
        assert not terminated
        steps += 1
    assert steps == 1000 and info["t_s"] == pytest.approx(20.0)


def test_make_matches_the_time_limit_to_the_settings_and_render_fps_follows_dt():
    env = cpg_env.make(time_limit_s=2.0, control_dt=0.04)
    assert env.spec.max_episode_steps == 50
    base = env.unwrapped
    assert base.dt == 0.04 and base.frame_skip == 20 and base.metadata["render_fps"] == 25
    assert gym.make("CPGQuad-v0").unwrapped.metadata["render_fps"] == 50
    assert CPGQuadEnv.metadata["render_fps"] == 50  # the class's own is left alone


def test_init_state_state_vector_and_set_state():
    env = CPGQuadEnv(reset_noise_scale=0.0)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.data.qpos, env.init_qpos)
    np.testing.assert_array_equal(env.data.qvel, env.init_qvel)
    for _ in range(20):
        env.step(np.zeros(8))
    saved = env.state_vector()
    assert saved.shape == (env.model.nq + env.model.nv,)
    env.set_state(env.init_qpos, env.init_qvel)
    np.testing.assert_array_equal(env.state_vector(), np.concatenate([env.init_qpos, env.init_qvel]))
    nq = env.model.nq
    env.set_state(saved[:nq], saved[nq:])
    np.testing.assert_array_equal(env.state_vector(), saved)
    with pytest.raises(ValueError, match=rf"qpos of shape \({nq},\).*got \(3,\)"):
        env.set_state(np.zeros(3), saved[nq:])
    with pytest.raises(ValueError, match="finite"):
        env.set_state(np.full(nq, np.nan), saved[nq:])


def test_cameras_are_checked_at_construction_and_every_mode_renders():
    with pytest.raises(
        ValueError, match=r"camera_name 'trak' is not in the model; its cameras are \['track'"
    ):
        CPGQuadEnv(render_mode="rgb_array", camera_name="trak")
    with pytest.raises(ValueError, match=r"camera_id must be -1 \(free camera\) or in 0\.\."):
        CPGQuadEnv(camera_id=7)
    with pytest.raises(ValueError, match=r"default_camera_config: unknown keys \['zoom'\]"):
        CPGQuadEnv(camera_id=-1, default_camera_config={"zoom": 2})
    tracked = CPGQuadEnv(render_mode="rgb_array", width=64, height=48)
    assert tracked.camera_name == "track" and tracked.camera_id == 0
    tracked.reset(seed=0)
    frame = tracked.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    free = CPGQuadEnv(
        render_mode="rgb_array", width=64, height=48, camera_id=-1, default_camera_config={"distance": 3.0}
    )
    free.reset(seed=0)
    assert not np.array_equal(free.render(), frame)  # another viewpoint
    depth = CPGQuadEnv(render_mode="depth_array", width=64, height=48)
    depth.reset(seed=0)
    image = depth.render()
    assert image.shape == (48, 64) and image.dtype == np.float32
    assert 0.05 < float(image.min()) < float(image.max())  # metres from the camera, the floor farther
    for env in (tracked, free, depth):
        env.close()


def test_xml_file_is_looked_up_in_the_working_directory_first_then_in_the_assets(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(ASSETS_DIR / DEFAULT_XML, tmp_path / "my_dog.xml")
    assert CPGQuadEnv(xml_file="my_dog.xml").model.nq == CPGQuadEnv().model.nq
    CPGQuadEnv(xml_file=DEFAULT_XML)  # not here: the packaged one
    with pytest.raises(
        FileNotFoundError, match=r"MJCF file no_dog\.xml not found, neither as .*no_dog\.xml nor in"
    ):
        CPGQuadEnv(xml_file="no_dog.xml")


def test_env_spec_round_trips_through_json_and_makes_the_same_env():
    env = gym.make("CPGQuad-v0", gait="pace", reward_weights={"energy": 0.01, "gait": 0.5}, time_limit_s=1.0)
    text = env.spec.to_json()
    spec = EnvSpec.from_json(text)
    assert spec == env.spec and spec.max_episode_steps == 1000
    again = gym.make(spec)
    assert again.unwrapped.config == env.unwrapped.config
    assert again.unwrapped.config.reward_weights.energy == 0.01
    for e in (env, again):
        e.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(10):
        action = rng.uniform(-1, 1, 8)
        a, b = env.step(action), again.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
