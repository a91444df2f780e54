"""The Rerun recorder writes an .rrd whose entities and values match the rollout."""

from __future__ import annotations

import numpy as np
import pytest

from agents.analysis.baselines import CPGBaseline, SineBaseline
from cpg_env.lab.rollout import make_env, rollout
from cpg_env.viz.rerun_log import RerunRecorder, read_rrd


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """One second of CPG trot and of sine pace, logged to one file and read back."""
    path = tmp_path_factory.mktemp("rerun") / "episodes.rrd"
    episodes = {}
    with RerunRecorder(path) as recorder:
        for agent, gait in ((CPGBaseline(), "trot"), (SineBaseline(), "pace")):
            env = make_env(agent, {"gait": gait, "time_limit_s": 1.0})
            episodes[agent.name] = rollout(env, agent, seed=0, recorder=recorder)
            env.close()
    return path, read_rrd(path), episodes, recorder


def test_each_episode_gets_its_own_entity_tree(logged):
    _, entities, _, recorder = logged
    assert recorder.episodes == ["cpg/trot/seed0", "sine/pace/seed0"]
    for prefix in recorder.episodes:
        for part in (
            "world/torso", "world/torso/box", "world/torso/head", "world/pelvis", "world/legs",
            "world/feet", "world/floor", "world/floor/grid", "policy/action",
            "joints/hip_angle_rad", "joints/knee_angle_rad", "joints/hip_target_rad",
            "cpg/neurons", "contacts", "reward/terms", "reward/total", "body/roll_pitch_rad",
        ):  # fmt: skip
            assert f"/{prefix}/{part}" in entities, part


def test_values_are_logged_against_sim_time(logged):
    _, entities, episodes, _ = logged
    trace, extras = episodes["cpg"]
    hips = entities["/cpg/trot/seed0/joints/hip_target_rad"]
    np.testing.assert_allclose(hips["sim_time"], trace.t_s, atol=1e-9)
    np.testing.assert_allclose(np.array(hips["Scalars:scalars"]), extras.hip_targets_rad)
    contacts = np.array(entities["/cpg/trot/seed0/contacts"]["Scalars:scalars"])
    np.testing.assert_array_equal(contacts.astype(bool), trace.contacts)
    # Rewards start at the first step; the terms add up to the reward.
    terms = np.array(entities["/cpg/trot/seed0/reward/terms"]["Scalars:scalars"])
    total = np.array(entities["/cpg/trot/seed0/reward/total"]["Scalars:scalars"])[:, 0]
    assert terms.shape == (len(trace.t_s) - 1, 7)
    np.testing.assert_allclose(terms.sum(axis=1), total, atol=1e-9)
    assert total.sum() == pytest.approx(extras.episode_reward)


def test_torso_pose_and_feet_follow_the_robot(logged):
    _, entities, episodes, _ = logged
    trace, _ = episodes["cpg"]
    torso = entities["/cpg/trot/seed0/world/torso"]
    translation = np.array(torso["Transform3D:translation"])[:, 0]
    np.testing.assert_allclose(translation[:, 0], trace.x_m, atol=1e-5)  # stored as float32
    quaternion = np.array(torso["Transform3D:quaternion"])[:, 0]
    np.testing.assert_allclose(np.linalg.norm(quaternion, axis=1), 1.0, atol=1e-5)
    feet = np.array(entities["/cpg/trot/seed0/world/feet"]["Points3D:positions"])
    assert feet.shape == (len(trace.t_s), 4, 3)
    legs = entities["/cpg/trot/seed0/world/legs"]["LineStrips3D:strips"]
    assert len(legs[0]) == 4 and len(legs[0][0]) == 3  # 4 legs of hip, knee, foot


def test_neuron_series_are_the_generators_state(logged):
    _, entities, _, _ = logged
    cpg = entities["/cpg/trot/seed0/cpg/neurons"]
    assert cpg["SeriesLines:names"][0] == [f"y{n}" for n in range(14)]
    assert np.array(cpg["Scalars:scalars"]).shape[1] == 14
    sine = entities["/sine/pace/seed0/cpg/neurons"]
    assert sine["SeriesLines:names"][0] == ["LF", "LH", "RH", "RF"]


def test_recorder_needs_exactly_one_destination(tmp_path):
    with pytest.raises(ValueError, match="exactly one"):
        RerunRecorder()
