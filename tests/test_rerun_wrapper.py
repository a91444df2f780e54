"""cpg_env.viz.wrappers.RerunLogger: each episode of a user's own loop is in the .rrd, read back."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import cpg_env  # noqa: F401  (registers CPGQuad-v0)
from cpg_env.viz.rerun_log import action_names, read_rrd
from cpg_env.viz.wrappers import RerunLogger


def random_actions(env: gym.Env, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.3, 0.3, (n, *env.action_space.shape))


def rotate_z(xyzw) -> np.ndarray:
    """The unit z axis turned by a quaternion (x, y, z, w)."""
    x, y, z, w = xyzw
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """A 0.5 s episode run to its end, then 5 steps of a second one that close() ends."""
    path = tmp_path_factory.mktemp("wrapper") / "loop.rrd"
    env = RerunLogger(gym.make("CPGQuad-v0", gait="trot", time_limit_s=0.5), path)
    actions = random_actions(env, 30)
    steps = [[], []]
    obs, info = env.reset(seed=3)
    first_reset_info = info
    for action in actions[:25]:
        obs, reward, terminated, truncated, info = env.step(action)
        steps[0].append(info)
    assert truncated and not terminated
    env.reset()
    for action in actions[25:]:
        _, _, _, _, info = env.step(action)
        steps[1].append(info)
    env.close()
    return path, read_rrd(path), actions, steps, first_reset_info, env


def test_each_reset_starts_an_episode_prefix(logged):
    _, entities, _, _, _, env = logged
    assert env.episode_labels == ["episode_0000", "episode_0001"] and env.episodes == 2
    for prefix in env.episode_labels:
        for part in (
            "world/torso", "world/torso/box", "world/torso/head", "world/pelvis", "world/floor",
            "world/floor/grid", "world/legs", "world/feet", "joints/hip_target_rad",
            "policy/action", "reward/terms", "reward/total", "cpg/neurons", "contacts",
        ):  # fmt: skip
            assert f"/{prefix}/{part}" in entities, (prefix, part)


def test_the_actions_logged_are_the_actions_stepped(logged):
    _, entities, actions, steps, _, _ = logged
    first = entities["/episode_0000/policy/action"]
    np.testing.assert_array_equal(np.array(first["Scalars:scalars"]), actions[:25])
    np.testing.assert_allclose(first["sim_time"], [info["t_s"] for info in steps[0]], atol=1e-9)
    assert entities["/episode_0000/policy/action"]["SeriesLines:names"][0] == action_names(8)
    assert action_names(8)[:2] == ["offset_LF", "offset_LH"] and action_names(8)[4] == "scale_LF"
    second = np.array(entities["/episode_0001/policy/action"]["Scalars:scalars"])
    np.testing.assert_array_equal(second, actions[25:])  # the episode close() ended


def test_hip_targets_and_rewards_follow_the_steps(logged):
    _, entities, _, steps, reset_info, _ = logged
    hips = np.array(entities["/episode_0000/joints/hip_target_rad"]["Scalars:scalars"])
    expected = [reset_info["hip_targets"]] + [info["hip_targets"] for info in steps[0]]
    np.testing.assert_allclose(hips, expected)
    terms = entities["/episode_0000/reward/terms"]
    column = terms["SeriesLines:names"][0].index("gait")
    gait = np.array(terms["Scalars:scalars"])[:, column]
    np.testing.assert_allclose(gait, [info["reward_gait"] for info in steps[0]])


def test_the_floor_is_at_z0_under_the_path_and_the_head_is_on_the_torso(logged):
    _, entities, _, _, _, _ = logged
    floor = entities["/episode_0000/world/floor"]
    (centre,), (half,) = floor["Boxes3D:centers"][0], floor["Boxes3D:half_sizes"][0]
    assert centre[2] + half[2] == pytest.approx(0.0, abs=1e-6)  # its top face is the ground
    torso_x = np.array(entities["/episode_0000/world/torso"]["Transform3D:translation"])[:, 0, 0]
    assert centre[0] - half[0] < torso_x.min() and torso_x.max() < centre[0] + half[0]
    assert len(entities["/episode_0000/world/floor/grid"]["LineStrips3D:strips"][0]) > 4
    head = entities["/episode_0000/world/torso/head"]
    (radius,), (length,) = head["Capsules3D:radii"][0], head["Capsules3D:lengths"][0]
    assert radius == pytest.approx(0.05) and length == pytest.approx(np.hypot(0.12, 0.08), rel=1e-6)
    (start,), (quaternion,) = head["Capsules3D:translations"][0], head["Capsules3D:quaternions"][0]
    end = np.asarray(start) + length * rotate_z(quaternion)
    # the capsule runs between the geom's fromto ends (in the torso's frame), one way or the other
    ends = sorted([tuple(np.round(start, 5)), tuple(np.round(end, 5))])
    np.testing.assert_allclose(ends, [(0.14, 0.0, 0.04), (0.26, 0.0, 0.12)], atol=1e-5)


def test_sub_envs_of_a_vector_env_each_log_their_episodes(tmp_path):
    paths = [tmp_path / f"env{i}.rrd" for i in range(2)]
    envs = gym.vector.SyncVectorEnv(
        [lambda p=p: RerunLogger(gym.make("CPGQuad-v0", time_limit_s=0.2), p) for p in paths]
    )
    actions = random_actions(envs, 12)
    envs.reset(seed=0)
    for action in actions:  # 10 steps to the time limit, a reset step, one step of episode 1
        envs.step(action)
    envs.close()
    for i, path in enumerate(paths):
        entities = read_rrd(path)
        logged = np.array(entities["/episode_0000/policy/action"]["Scalars:scalars"])
        np.testing.assert_allclose(logged, actions[:10, i], rtol=1e-6)  # the vector env's float32
        later = np.array(entities["/episode_0001/policy/action"]["Scalars:scalars"])
        np.testing.assert_allclose(later, actions[11:, i], rtol=1e-6)


def test_a_direct_mode_env_logs_without_a_generator(tmp_path):
    env = RerunLogger(gym.make("CPGQuad-v0", action_mode="direct", time_limit_s=0.1), tmp_path / "direct.rrd")
    env.reset(seed=0)
    actions = random_actions(env, 5)
    for action in actions:
        env.step(action)
    env.close()
    entities = read_rrd(tmp_path / "direct.rrd")
    logged = entities["/episode_0000/policy/action"]
    assert logged["SeriesLines:names"][0] == ["LF", "LH", "RH", "RF"]
    np.testing.assert_array_equal(np.array(logged["Scalars:scalars"]), actions)
    assert (
        "/episode_0000/cpg/neurons" not in entities
        or "Scalars:scalars" not in entities["/episode_0000/cpg/neurons"]
    )
