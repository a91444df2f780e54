"""The GhostDog model and its accessors, checked on the real physics."""

from __future__ import annotations

import math
import pickle
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from cpg_env.core.robot import (
    ASSETS_DIR,
    DEFAULT_XML,
    FRONT_LEGS,
    GHOSTDOG_FREQUENCY_HZ,
    HIND_LEGS,
    HIP_RANGE_RAD,
    KNEE_REST_RAD,
    LEG_LENGTH_M,
    LEGS,
    GhostDog,
    ghostdog_hip_targets,
    load_model,
    resolve_xml,
)

CONTROL_TIMESTEP_S = 0.02
WALK_DURATION_S = 20.0
TROT_FREQUENCY_HZ = 1.0
TROT_PHASES = {"LF": 0.0, "LH": 0.5, "RH": 0.0, "RF": 0.5}


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


@pytest.fixture
def robot(model: mujoco.MjModel) -> GhostDog:
    dog = GhostDog(model, mujoco.MjData(model))
    dog.reset_to_stand()
    return dog


@dataclass
class Rollout:
    """What a controller run did: displacement and the worst moments along the way."""

    displacement_m: np.ndarray
    duration_s: float
    min_upright: float
    min_height_m: float
    max_height_m: float
    body_touched_floor: bool
    finite: bool
    mean_power_w: float

    @property
    def forward_speed_m_s(self) -> float:
        return float(self.displacement_m[0] / self.duration_s)


def run_controller(robot: GhostDog, hip_targets: Callable[[float], np.ndarray], duration_s: float) -> Rollout:
    """Run open-loop hip targets with raw mj_step, recomputing them at every physics substep."""
    model, data = robot.model, robot.data
    n_substeps = round(CONTROL_TIMESTEP_S / model.opt.timestep)
    start = robot.body_position()
    min_up, min_z, max_z, touched, energy_j = 1.0, math.inf, -math.inf, False, 0.0
    for _ in range(round(duration_s / CONTROL_TIMESTEP_S)):
        for _ in range(n_substeps):
            robot.set_hip_targets(hip_targets(data.time))
            mujoco.mj_step(model, data)
            energy_j += robot.mechanical_power() * model.opt.timestep
        # Health is read once per control step, as the env does.
        min_up = min(min_up, robot.torso_upright())
        z = robot.body_height()
        min_z, max_z = min(min_z, z), max(max_z, z)
        touched = touched or robot.body_touches_floor()
        if not robot.state_is_finite():
            break
    return Rollout(
        displacement_m=robot.body_position() - start,
        duration_s=duration_s,
        min_upright=min_up,
        min_height_m=min_z,
        max_height_m=max_z,
        body_touched_floor=touched,
        finite=robot.state_is_finite(),
        mean_power_w=energy_j / duration_s,
    )


def trot_hip_targets(time_s: float) -> np.ndarray:
    """A 1 Hz trot with GhostDog's front/hind amplitudes and offsets."""
    phases = np.array([TROT_PHASES[leg] for leg in LEGS])
    scale = np.where([leg.endswith("F") for leg in LEGS], 0.5, 0.8)
    offset = np.where([leg.endswith("F") for leg in LEGS], 0.1, -0.2)
    return offset + scale * np.sin(2 * math.pi * (TROT_FREQUENCY_HZ * time_s - phases))


# Model structure.


def test_every_element_is_named(model: mujoco.MjModel) -> None:
    kinds = {
        "body": (mujoco.mjtObj.mjOBJ_BODY, model.nbody),
        "joint": (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        "geom": (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom),
        "site": (mujoco.mjtObj.mjOBJ_SITE, model.nsite),
        "actuator": (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        "sensor": (mujoco.mjtObj.mjOBJ_SENSOR, model.nsensor),
    }
    unnamed = [
        f"{kind} {i}"
        for kind, (obj, count) in kinds.items()
        for i in range(count)
        if not (kind == "body" and i == 0) and not mujoco.mj_id2name(model, obj, i)
    ]
    assert unnamed == []


def test_leg_elements_follow_leg_codes(model: mujoco.MjModel) -> None:
    for leg in LEGS:
        for obj, name in [
            (mujoco.mjtObj.mjOBJ_BODY, f"{leg}_femur"),
            (mujoco.mjtObj.mjOBJ_BODY, f"{leg}_tibia"),
            (mujoco.mjtObj.mjOBJ_JOINT, f"{leg}_hip"),
            (mujoco.mjtObj.mjOBJ_JOINT, f"{leg}_knee"),
            (mujoco.mjtObj.mjOBJ_ACTUATOR, f"{leg}_hip"),
            (mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot"),
            (mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot"),
            (mujoco.mjtObj.mjOBJ_SENSOR, f"{leg}_foot_touch"),
        ]:
            assert mujoco.mj_name2id(model, obj, name) >= 0, name
    # Nothing leg-like outside the four codes.
    for i in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i)
        if "_" in name:
            assert name.split("_")[0] in LEGS, name
    assert [LEGS[i] for i in FRONT_LEGS] == ["LF", "RF"]
    assert [LEGS[i] for i in HIND_LEGS] == ["LH", "RH"]


def test_knees_are_passive_springs_and_hips_are_servos(model: mujoco.MjModel) -> None:
    actuated = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in model.actuator_trnid[:, 0]}
    assert actuated == {f"{leg}_hip" for leg in LEGS} | {"spine"}
    for leg in LEGS:
        knee = model.joint(f"{leg}_knee")
        assert knee.stiffness[0] == pytest.approx(25.0)
        assert knee.damping[0] == pytest.approx(0.1)
        assert model.qpos_spring[knee.qposadr[0]] == pytest.approx(KNEE_REST_RAD)
        hip = model.actuator(f"{leg}_hip")
        np.testing.assert_allclose(hip.ctrlrange, HIP_RANGE_RAD, atol=1e-6)
        np.testing.assert_allclose(hip.forcerange, (-100, 100))
    assert model.opt.timestep <= 0.002


def test_total_mass_is_about_11_kg(robot: GhostDog) -> None:
    assert robot.total_mass_kg == pytest.approx(11.0, abs=0.5)


def test_front_body_is_4_2_kg_plus_a_1_4_kg_head(model: mujoco.MjModel) -> None:
    spec = mujoco.MjSpec.from_file(str(resolve_xml(DEFAULT_XML)))
    box = spec.geom("torso")
    box_mass_kg = box.density * np.prod(2 * np.asarray(box.size))
    assert box_mass_kg == pytest.approx(4.2, abs=0.01)
    assert spec.geom("head").mass == pytest.approx(1.4)
    assert model.body("torso").mass[0] == pytest.approx(5.6, abs=0.01)
    assert model.body("pelvis").mass[0] == pytest.approx(4.0, abs=0.01)


def test_leg_length_matches_the_stand_pose(robot: GhostDog) -> None:
    hip_z = robot.data.xpos[robot.model.body("LF_femur").id, 2]
    foot_bottom_z = robot.foot_positions()[:, 2] - robot.model.geom("LF_foot").size[0]
    np.testing.assert_allclose(hip_z - foot_bottom_z, LEG_LENGTH_M, atol=1e-3)
    # The stand keyframe puts the feet on the floor, not in it or above it.
    np.testing.assert_allclose(foot_bottom_z, 0.0, atol=1e-3)
    np.testing.assert_allclose(robot.knee_angles(), KNEE_REST_RAD)
    np.testing.assert_allclose(robot.hip_angles(), 0.0)


def test_resolve_xml_names_the_missing_file_and_what_is_there() -> None:
    assert resolve_xml(DEFAULT_XML) == ASSETS_DIR / DEFAULT_XML
    with pytest.raises(FileNotFoundError, match=r"no_such_robot\.xml.*ghostdog\.xml"):
        resolve_xml("no_such_robot.xml")


# Accessors.


def test_standing_torso_frame_accessors(robot: GhostDog) -> None:
    assert robot.torso_upright() == pytest.approx(1.0)
    np.testing.assert_allclose(robot.gravity_in_body(), [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(robot.roll_pitch_yaw(), 0.0, atol=1e-12)
    assert robot.body_height() == pytest.approx(robot.body_position()[2])
    assert robot.foot_contacts().tolist() == [True] * 4
    assert not robot.body_touches_floor()
    assert robot.state_is_finite()


def test_velocities_rotate_into_the_torso_frame(robot: GhostDog) -> None:
    data = robot.data
    yaw_rad = math.pi / 2
    data.qpos[2] += 1.0  # in the air, so nothing pushes back
    data.qpos[3:7] = [math.cos(yaw_rad / 2), 0, 0, math.sin(yaw_rad / 2)]
    data.qvel[:3] = [1.0, 0.0, 0.0]
    data.qvel[3:6] = [0.0, 0.0, 0.5]
    mujoco.mj_forward(robot.model, data)
    np.testing.assert_allclose(robot.roll_pitch_yaw(), [0, 0, yaw_rad], atol=1e-9)
    np.testing.assert_allclose(robot.world_linear_velocity(), [1, 0, 0], atol=1e-9)
    # Facing +y, a world +x velocity is to the torso's right (-y).
    np.testing.assert_allclose(robot.body_linear_velocity(), [0, -1, 0], atol=1e-9)
    np.testing.assert_allclose(robot.body_angular_velocity(), [0, 0, 0.5], atol=1e-9)


def test_pitched_torso_reports_pitch_and_tilted_gravity(robot: GhostDog) -> None:
    pitch_rad = 0.3  # nose down
    robot.data.qpos[3:7] = [math.cos(pitch_rad / 2), 0, math.sin(pitch_rad / 2), 0]
    mujoco.mj_forward(robot.model, robot.data)
    np.testing.assert_allclose(robot.roll_pitch_yaw(), [0, pitch_rad, 0], atol=1e-9)
    np.testing.assert_allclose(
        robot.gravity_in_body(), [math.sin(pitch_rad), 0, -math.cos(pitch_rad)], atol=1e-9
    )
    assert robot.torso_upright() == pytest.approx(math.cos(pitch_rad))


def test_hip_targets_are_clipped_and_spine_target_survives_reset(robot: GhostDog) -> None:
    robot.set_hip_targets(np.array([3.0, -3.0, 0.2, 0.0]))
    hips = [robot.model.actuator(f"{leg}_hip").id for leg in LEGS]
    np.testing.assert_allclose(robot.data.ctrl[hips], [math.pi / 2, -math.pi / 2, 0.2, 0.0])
    robot.set_spine_target(0.3)
    robot.reset_to_stand()
    assert robot.data.ctrl[robot.model.actuator("spine").id] == pytest.approx(0.3)
    np.testing.assert_allclose(robot.data.ctrl[hips], 0.0)


def _physics_state(robot: GhostDog) -> list[np.ndarray]:
    d = robot.data
    return [
        np.array([d.time]), d.qpos.copy(), d.qvel.copy(), d.qacc.copy(), d.qacc_warmstart.copy(),
        d.ctrl.copy(), d.sensordata.copy(), d.xpos.copy(), d.xmat.copy(), d.warning.number.copy(),
    ]  # fmt: skip


@pytest.mark.parametrize("upset", [None, "nan_velocity", "huge_position"])
def test_step_hip_targets_equals_the_python_mj_step_loop_bit_for_bit(model: mujoco.MjModel, upset) -> None:
    # step_hip_targets runs the substeps in C (mujoco.rollout); the plain loop is the reference,
    # also after MuJoCo warns and resets a diverged state (which rollout stops at, and hands back).
    fast, slow = (GhostDog(model, mujoco.MjData(model)) for _ in range(2))
    for dog in (fast, slow):
        dog.reset_to_stand()
        dog.set_spine_target(0.1)
    rng = np.random.default_rng(0)
    for step in range(60):
        if upset is not None and step == 30:
            for dog in (fast, slow):
                if upset == "nan_velocity":
                    dog.data.qvel[:] = np.nan
                else:
                    dog.data.qpos[9] = 1e11
        targets = rng.uniform(-2.0, 2.0, (10, 4))  # beyond the hip range too: both clip
        energy_fast, energy_slow = fast.step_hip_targets(targets), slow.step_hip_targets_loop(targets)
        assert energy_fast == energy_slow
        for a, b in zip(_physics_state(fast), _physics_state(slow), strict=True):
            np.testing.assert_array_equal(a, b)
    if upset is not None:
        assert fast.data.warning.number.any()


@pytest.mark.parametrize("model_clamps", [True, False])
def test_out_of_range_hip_targets_act_as_clipped(model_clamps: bool) -> None:
    # The shipped hips have a ctrlrange inside HIP_RANGE_RAD, so MuJoCo's own clamp does the
    # clipping; a model without one gets its targets clipped by step_hip_targets instead.
    model = load_model()
    hips = [model.actuator(f"{leg}_hip").id for leg in LEGS]
    if not model_clamps:
        model.actuator_ctrllimited[hips] = 0
    wild, tame = (GhostDog(model, mujoco.MjData(model)) for _ in range(2))
    assert wild._model_clamps_hips is model_clamps
    for dog in (wild, tame):
        dog.reset_to_stand()
    rng = np.random.default_rng(1)
    for _ in range(20):
        targets = rng.uniform(-3.0, 3.0, (10, 4))
        energy_wild = wild.step_hip_targets(targets)
        energy_tame = tame.step_hip_targets(np.clip(targets, *HIP_RANGE_RAD))
        assert energy_wild == energy_tame
        np.testing.assert_array_equal(wild.data.qpos, tame.data.qpos)
        np.testing.assert_array_equal(wild.data.qvel, tame.data.qvel)
        np.testing.assert_array_equal(wild.data.actuator_force, tame.data.actuator_force)
    # data.ctrl keeps the raw targets only where MuJoCo clamps them itself
    assert bool(np.any(np.abs(wild.data.ctrl[hips]) > math.pi / 2)) is model_clamps


def test_robot_unpickles_with_views_into_its_own_data(robot: GhostDog) -> None:
    robot.step_hip_targets(np.full((10, 4), 0.3))
    clone, twin = (pickle.loads(pickle.dumps(robot)) for _ in range(2))
    targets = np.full((10, 4), -0.2)
    assert clone.step_hip_targets(targets) == twin.step_hip_targets_loop(targets)
    np.testing.assert_array_equal(clone.data.qpos, twin.data.qpos)
    # the accessors read the clone's data, not copies taken at pickling
    assert clone.body_height() == clone.data.xpos[clone.model.body("torso").id, 2] != robot.body_height()
    np.testing.assert_array_equal(clone.joint_angles(), twin.joint_angles())


def test_upside_down_body_touches_floor(robot: GhostDog) -> None:
    robot.data.qpos[2] = 0.06
    robot.data.qpos[3:7] = [0, 1, 0, 0]  # rolled over
    mujoco.mj_forward(robot.model, robot.data)
    assert robot.body_touches_floor()
    assert robot.torso_upright() == pytest.approx(-1.0)


def _hold_in_air(robot: GhostDog, lift_m: float, hip_targets: np.ndarray, duration_s: float) -> None:
    """Pin the torso lift_m above its stand pose while the legs move under their servos."""
    data = robot.data
    data.qpos[2] += lift_m
    pinned = data.qpos[:7].copy()
    robot.set_hip_targets(hip_targets)
    for _ in range(round(duration_s / robot.model.opt.timestep)):
        mujoco.mj_step(robot.model, data)
        data.qpos[:7], data.qvel[:6] = pinned, 0.0
    mujoco.mj_forward(robot.model, data)


def test_positive_hip_target_swings_that_foot_forward(robot: GhostDog) -> None:
    hips = np.array([robot.data.xpos[robot.model.body(f"{leg}_femur").id] for leg in LEGS])
    before = robot.foot_positions()[:, 0] - hips[:, 0]
    for leg in range(4):
        robot.reset_to_stand()
        targets = np.zeros(4)
        targets[leg] = 0.4
        _hold_in_air(robot, 0.2, targets, duration_s=0.5)
        moved_m = robot.foot_positions()[:, 0] - hips[:, 0] - before
        assert robot.hip_angles()[leg] == pytest.approx(0.4, abs=0.05)
        assert moved_m[leg] > 0.05, LEGS[leg]
        np.testing.assert_allclose(np.delete(moved_m, leg), 0.0, atol=0.01)


def test_foot_in_the_air_reads_no_contact(robot: GhostDog) -> None:
    assert robot.foot_contacts().all()
    _hold_in_air(robot, 0.15, np.zeros(4), duration_s=0.2)
    assert robot.foot_contacts().tolist() == [False] * 4
    # Pinned low enough to load the feet, each foot swung off the floor reads no contact alone.
    robot.reset_to_stand()
    _hold_in_air(robot, -0.01, np.array([0.0, 0.0, 0.0, 1.2]), duration_s=0.3)
    assert robot.foot_contacts().tolist() == [True, True, True, False]


# Behaviour over 20 s.


def test_stands_for_20_s_with_hips_held(robot: GhostDog) -> None:
    run = run_controller(robot, lambda t: np.zeros(4), WALK_DURATION_S)
    assert run.finite
    assert run.min_upright > 0.99
    # The knees sag a little under the weight, then hold.
    assert LEG_LENGTH_M < run.min_height_m <= run.max_height_m < LEG_LENGTH_M + 0.045
    assert not run.body_touched_floor
    assert np.abs(run.displacement_m[:2]).max() < 0.01
    assert robot.foot_contacts().all()


def test_ghostdog_bound_walks_forward_for_20_s(robot: GhostDog) -> None:
    assert GHOSTDOG_FREQUENCY_HZ == 1.7
    run = run_controller(robot, ghostdog_hip_targets, WALK_DURATION_S)
    assert run.finite
    assert run.min_upright > 0.5
    assert not run.body_touched_floor
    assert run.forward_speed_m_s > 0.25  # measured 0.41 m/s
    # Left and right move together, so it should hardly turn.
    assert abs(run.displacement_m[1]) < 0.5
    assert run.mean_power_w > 1.0


def test_trot_at_1_hz_walks_forward_for_20_s(robot: GhostDog) -> None:
    run = run_controller(robot, trot_hip_targets, WALK_DURATION_S)
    assert run.finite
    assert run.min_upright > 0.5
    assert not run.body_touched_floor
    assert run.forward_speed_m_s > 0.06  # measured 0.12 m/s
