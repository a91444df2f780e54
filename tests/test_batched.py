"""The env's parts in batched form against the plain parts they stand for, bit for bit."""

import mujoco
import numpy as np
import pytest

from cpg_env.core.batched import CPGBatch, GhostDogBatch
from cpg_env.core.cpg import CPG
from cpg_env.core.robot import GhostDog, load_model

STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)


def networks() -> list[CPG]:
    """Networks of several gaits and settings, one started cold."""
    made = [
        CPG("trot", frequency_hz=1.0),
        CPG("pace", frequency_hz=2.3, g=2.0, r0=0.7),
        CPG("pronk", frequency_hz=1.7, zero_lag="seed"),
        CPG("walk_lateral", frequency_hz=0.6),
    ]
    made[3].reset("cold")
    return made


def test_cpg_batch_advances_each_network_as_its_own_advance_does():
    plain, batch = networks(), CPGBatch(4, 0.02, 10)
    for row, network in enumerate(networks()):
        batch.load(row, network)
    for _ in range(60):
        legs = batch.advance()
        for row, network in enumerate(plain):
            assert legs[row].tobytes() == network.advance(0.02, 10).tobytes()
        assert batch.oscillator_phases() == [network.oscillator_phase for network in plain]


def robots(n: int) -> list[GhostDog]:
    """n GhostDogs standing, each with other joint noise (from its own seed)."""
    dogs = []
    for seed in range(n):
        model = load_model()
        dog = GhostDog(model, mujoco.MjData(model))
        dog.reset_to_stand()
        dog.data.qpos[7:] += np.random.default_rng(seed).uniform(-0.05, 0.05, model.nq - 7)
        mujoco.mj_forward(model, dog.data)
        dogs.append(dog)
    return dogs


@pytest.mark.parametrize("nthread", [1, 2])
def test_ghostdog_batch_steps_each_robot_as_its_own_fast_step_does(nthread):
    plain, batched = robots(3), robots(3)
    batch = GhostDogBatch(batched, n_substeps=10, nthread=nthread)
    for i in range(3):
        batch.load(i)
    rng = np.random.default_rng(0)
    for step in range(40):
        targets = rng.uniform(-2.0, 2.0, (3, 10, 4))  # beyond the hip range too: they act as clipped
        if step == 20:  # MuJoCo warns for robot 1: its step runs again on its own MjData
            batch.qvel[1] = 1e30
            plain[1].data.qvel[:] = 1e30
        energy = batch.step_hip_targets(targets)
        assert batch.last_step_warned.tolist() == [False, step == 20, False]
        x, y, height, upright, heading = batch.torso_pose()
        gravity_velocity = batch.gravity_and_velocity_in_body()
        for i, dog in enumerate(plain):
            assert energy[i] == dog.step_hip_targets(targets[i]) and dog.last_step_warned == (
                i == 1 and step == 20
            )
            state = np.empty(batch.state.shape[1])
            mujoco.mj_getState(dog.model, dog.data, state, STATE)
            assert state.tobytes() == batch.state[i].tobytes()
            assert (x[i], y[i], height[i], upright[i], heading[i]) == dog.torso_pose()
            assert tuple(gravity_velocity[i]) == dog.gravity_and_velocity_in_body()
            assert np.array_equal(batch.foot_contacts()[i], dog.foot_contacts())
            assert batch.body_touches_floor()[i] == dog.body_touches_floor()
