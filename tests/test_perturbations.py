"""Pushes and the wrong body (cpg_env/core/perturbations.py), checked against the physics."""

import math

import mujoco
import numpy as np
import pytest

import cpg_env
from cpg_env.core.body import BodySettings, HipLatency
from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.env_config import CPGQuadConfig
from cpg_env.core.observation import OBSERVATION_SLICES
from cpg_env.core.perturbations import Kick, PushSettings
from cpg_env.core.robot import load_model

EVERY_BODY_CHANGE = {
    "mass_scale": [0.7, 1.3],
    "com_offset_m": [[-0.03, 0.03], [-0.02, 0.02], 0.01],
    "friction_scale": [0.3, 0.6],
    "knee_stiffness_scale": [0.5, 1.5],
    "knee_damping_scale": [0.5, 2.0],
    "hip_gain_scale": [0.6, 0.9],
    "latency_s": [0.01, 0.03],
}


def zero_steps(env, n: int) -> tuple[np.ndarray, list[dict]]:
    """Observations (reset's included: pass it in) and infos of ``n`` zero-action steps."""
    observations, infos = [], []
    for _ in range(n):
        obs, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        observations.append(obs)
        infos.append(info)
        assert not (terminated or truncated)
    return np.array(observations), infos


def robot_momentum_xy(env) -> np.ndarray:
    """The robot's world xy linear momentum: total mass times its centre of mass's velocity."""
    base = env.unwrapped
    mujoco.mj_forward(base.model, base.data)
    mujoco.mj_subtreeVel(base.model, base.data)
    torso = base.model.body("torso").id
    return base.model.body_subtreemass[torso] * base.data.subtree_linvel[torso, :2]


def in_the_air(env, seed: int, height_m: float = 1.0):
    """``env`` reset with ``seed``, then put ``height_m`` higher: with no contacts only gravity (in
    z) and the robot's own joints act on it, and a uniform velocity change moves nothing but its
    momentum, so a kicked robot's momentum stays its unkicked twin's plus the impulses given."""
    env.reset(seed=seed)
    base = env.unwrapped
    qpos, qvel = base.data.qpos.copy(), base.data.qvel.copy()
    qpos[2] += height_m
    base.set_state(qpos, qvel)
    return env


# --- pushes -----------------------------------------------------------------------------------


@pytest.mark.parametrize("body", [None, {"mass_scale": 1.3}], ids=["own_mass", "mass_x1.3"])
def test_a_kick_changes_the_robots_momentum_by_the_asked_impulse(body):
    dv = np.array([0.3, -0.8])
    kicked = in_the_air(
        cpg_env.make(pushes={"kicks": [{"time_s": 0.02, "dv_xy_m_s": dv.tolist()}]}, body=body), 0
    )
    twin = in_the_air(cpg_env.make(body=body), 0)
    total_mass = kicked.unwrapped.robot.total_mass_kg
    assert total_mass == pytest.approx(11.24 * (1.3 if body else 1.0), rel=1e-12)
    infos = []
    for _ in range(2):
        infos.append(kicked.step(np.zeros(8))[-1])
        twin.step(np.zeros(8))
        if len(infos) == 1:  # no kick due yet: the twins move alike
            np.testing.assert_array_equal(robot_momentum_xy(kicked), robot_momentum_xy(twin))
    impulse = robot_momentum_xy(kicked) - robot_momentum_xy(twin)
    np.testing.assert_allclose(impulse, total_mass * dv, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(infos[0]["push_dv"], [0.0, 0.0])
    np.testing.assert_array_equal(infos[1]["push_dv"], dv)
    np.testing.assert_allclose(infos[1]["push_impulse_ns"], total_mass * dv, rtol=1e-15)


def test_random_kicks_have_the_asked_sizes_and_times_and_change_the_momentum_by_their_impulses():
    settings = {"interval_s": [0.1, 0.3], "size_m_s": [0.4, 0.9], "first_s": 0.1}
    kicked = in_the_air(cpg_env.make(pushes=settings), 3, height_m=20.0)  # 1.5 s of fall: clear of the floor
    twin = in_the_air(cpg_env.make(), 3, height_m=20.0)
    given, kick_times, directions = np.zeros(2), [], []
    for _ in range(75):
        info = kicked.step(np.zeros(8))[-1]
        twin.step(np.zeros(8))
        given += info["push_impulse_ns"]
        np.testing.assert_allclose(
            robot_momentum_xy(kicked) - robot_momentum_xy(twin), given, rtol=1e-9, atol=1e-9
        )
        size = float(np.hypot(*info["push_dv"]))
        if size:
            assert 0.4 <= size <= 0.9
            kick_times.append(info["t_s"] - kicked.unwrapped.dt)  # the step's start
            directions.append(math.atan2(info["push_dv"][1], info["push_dv"][0]))
    assert kick_times[0] == pytest.approx(0.1)
    gaps = np.diff(kick_times)
    # drawn gaps in [0.1, 0.3] s, each kick at the first control step (0.02 s) at or after its time
    assert len(kick_times) >= 5 and np.all(gaps >= 0.1 - 0.02) and np.all(gaps <= 0.3 + 0.02)
    assert np.ptp(directions) > 1.0  # random directions, not one


def test_kicks_come_at_the_first_control_step_that_starts_at_or_after_their_time():
    env = cpg_env.make(
        pushes={"kicks": [{"time_s": 0.05, "dv_xy_m_s": [1, 0]}, {"time_s": 0.06, "dv_xy_m_s": [0, 1]}]}
    )
    env.reset(seed=0)
    _, infos = zero_steps(env, 5)
    # steps start at 0, 0.02, 0.04, 0.06 (both kicks due: summed), 0.08
    assert [info["push_dv"].tolist() for info in infos] == [[0, 0], [0, 0], [0, 0], [1, 1], [0, 0]]


# --- the wrong body ---------------------------------------------------------------------------


def model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array of the model, and its stat, by name."""
    arrays = {n: getattr(model, n).copy() for n in dir(model) if isinstance(getattr(model, n), np.ndarray)}
    stat = {
        f"stat.{n}": np.copy(getattr(model.stat, n))
        for n in ("center", "extent", "meaninertia", "meanmass", "meansize")
    }
    return arrays | stat


def test_a_drawn_body_is_in_the_model_during_the_episode_and_undone_at_the_next_reset():
    env = cpg_env.make()
    base = env.unwrapped
    nominal = load_model("ghostdog.xml")
    _, info = env.reset(seed=7, options={"body": EVERY_BODY_CHANGE})
    drawn, model = info["body"], base.model
    assert 0.7 <= drawn["mass_scale"] <= 1.3 and 0.3 <= drawn["friction_scale"] <= 0.6
    np.testing.assert_allclose(model.body_mass, nominal.body_mass * drawn["mass_scale"], rtol=1e-15)
    assert base.robot.total_mass_kg == pytest.approx(11.24 * drawn["mass_scale"], rel=1e-12)
    assert drawn["total_mass_kg"] == base.robot.total_mass_kg
    torso = model.body("torso").id
    offset = [drawn[f"com_offset_{axis}_m"] for axis in "xyz"]
    assert drawn["com_offset_z_m"] == 0.01
    np.testing.assert_allclose(model.body_ipos[torso], nominal.body_ipos[torso] + offset, rtol=1e-15)
    knees = [model.joint(f"{leg}_knee") for leg in ("LF", "LH", "RH", "RF")]
    for knee in knees:
        assert model.jnt_stiffness[knee.id] == pytest.approx(25.0 * drawn["knee_stiffness_scale"], rel=1e-15)
        assert model.dof_damping[knee.dofadr[0]] == pytest.approx(
            0.1 * drawn["knee_damping_scale"], rel=1e-15
        )
    hips = base.robot.hip_actuator_ids
    kp, kv = 100.0 * drawn["hip_gain_scale"], 2.0 * drawn["hip_gain_scale"]
    np.testing.assert_allclose(model.actuator_gainprm[hips, 0], kp, rtol=1e-15)
    np.testing.assert_allclose(model.actuator_biasprm[hips, 1:3], [[-kp, -kv]] * 4, rtol=1e-15)
    # the contacts MuJoCo makes use the feet's scaled friction (not the floor's larger 1.0)
    zero_steps(env, 10)
    feet = {model.geom(f"{leg}_foot").id for leg in ("LF", "LH", "RH", "RF")}
    contacts = [c for c in base.data.contact[: base.data.ncon] if feet & {c.geom1, c.geom2}]
    assert contacts
    for contact in contacts:
        assert contact.friction[0] == pytest.approx(1.2 * drawn["friction_scale"], rel=1e-12)

    _, info = env.reset(seed=8)
    assert "body" not in info
    after = model_arrays(base.model)
    for name, value in model_arrays(nominal).items():
        assert np.array_equal(after[name], value, equal_nan=True), name


def test_a_plain_reset_after_perturbed_episodes_is_bit_identical_to_a_fresh_env_over_200_steps():
    fresh = cpg_env.make()
    obs0, _ = fresh.reset(seed=11)
    expected, _ = zero_steps(fresh, 200)
    used = cpg_env.make()
    used.reset(
        seed=1,
        options={
            "body": EVERY_BODY_CHANGE | {"observation_noise": 0.1},
            "pushes": {"interval_s": 0.5, "size_m_s": 1.0},
        },
    )
    zero_steps(used, 30)
    obs, info = used.reset(seed=11, options={"body": None, "pushes": None})
    assert "body" not in info and "push_dv" not in info
    observations, infos = zero_steps(used, 200)
    assert obs.tobytes() == obs0.tobytes() and observations.tobytes() == expected.tobytes()
    assert all("push_dv" not in i and "body" not in i for i in infos)


def test_a_body_at_the_models_own_values_is_bit_identical_to_no_body():
    own = {
        "mass_scale": 1.0, "com_offset_m": 0.0, "friction_scale": 1.0, "knee_stiffness_scale": 1.0,
        "knee_damping_scale": 1.0, "hip_gain_scale": 1.0, "latency_s": 0.0, "observation_noise": 0.0,
    }  # fmt: skip
    plain, same = cpg_env.make(), cpg_env.make(body=own)
    assert plain.reset(seed=2)[0].tobytes() == same.reset(seed=2)[0].tobytes()
    assert zero_steps(plain, 200)[0].tobytes() == zero_steps(same, 200)[0].tobytes()


@pytest.mark.parametrize("latency_s, n_substeps", [(0.006, 3), (0.02, 10), (0.04, 20)])
def test_the_hip_servos_get_the_commanded_targets_the_asked_number_of_substeps_late(latency_s, n_substeps):
    env = cpg_env.make(body={"latency_s": latency_s})
    base = env.unwrapped
    _, info = env.reset(seed=0)
    assert info["body"]["latency_s"] == pytest.approx(latency_s, rel=1e-12)
    commanded = []
    drive_targets = base.drive.hip_targets

    def recording(*args):  # the drive's own targets, kept as it hands them to the env
        targets = drive_targets(*args)
        commanded.append(targets.copy())
        return targets

    base.drive.hip_targets = recording
    held = base.data.ctrl[base.robot.hip_actuator_ids].copy()
    servo = []
    for _ in range(30):
        env.step(np.zeros(8))
        servo.append(base.data.ctrl[base.robot.hip_actuator_ids].copy())
    stream = np.concatenate([np.tile(held, (n_substeps, 1)), *commanded])  # what was asked, in order
    per_step = base.frame_skip
    for step, ctrl in enumerate(servo):
        last_substep = (step + 1) * per_step - 1
        np.testing.assert_array_equal(ctrl, stream[last_substep])  # n_substeps earlier than asked
    assert not any(np.array_equal(ctrl, asked[-1]) for ctrl, asked in zip(servo, commanded, strict=True))


def test_a_latency_buffer_hands_on_rows_in_order_across_calls_of_any_length():
    latency = HipLatency(3, np.zeros(4))
    rows = np.arange(1, 41, dtype=float).reshape(10, 4)
    out = np.concatenate([latency(rows[:2]), latency(rows[2:7]), latency(rows[7:])])
    np.testing.assert_array_equal(out, np.concatenate([np.zeros((3, 4)), rows[:7]]))


def test_observation_noise_has_the_asked_std_on_the_asked_part_only():
    std = 0.05
    plain = cpg_env.make()
    noisy = cpg_env.make(body={"observation_noise": {"torso_angular_velocity": std}})
    clean = [plain.reset(seed=4)[0], *zero_steps(plain, 300)[0]]
    dirty = [noisy.reset(seed=4)[0], *zero_steps(noisy, 300)[0]]
    difference = np.array(dirty, dtype=float) - np.array(clean, dtype=float)
    rows = OBSERVATION_SLICES["torso_angular_velocity"]
    others = np.ones(difference.shape[1], dtype=bool)
    others[rows] = False
    assert np.all(difference[:, others] == 0.0)  # the noise moves no physics and no other row
    assert np.std(difference[:, rows]) == pytest.approx(std, rel=0.1)
    assert abs(np.mean(difference[:, rows])) < 0.01


def test_noise_on_the_gait_encoding_does_not_build_up_over_an_episode():
    # the encoding's rows change only at gait switches; noise must not ride on from step to step
    std = 0.1
    plain = cpg_env.make()
    noisy = cpg_env.make(body={"observation_noise": {"gait_encoding": std}})
    clean = np.array([plain.reset(seed=4)[0], *zero_steps(plain, 400)[0]], dtype=float)
    dirty = np.array([noisy.reset(seed=4)[0], *zero_steps(noisy, 400)[0]], dtype=float)
    rows = OBSERVATION_SLICES["gait_encoding"]
    late = dirty[300:, rows] - clean[300:, rows]
    assert np.std(late) == pytest.approx(std, rel=0.15)  # one step's noise, not 300 steps' sum
    assert abs(np.mean(late)) < 0.02


def test_one_observation_noise_std_covers_the_sensed_rows_and_not_the_rhythms():
    plain, noisy = cpg_env.make(), cpg_env.make(body={"observation_noise": 0.01})
    difference = noisy.reset(seed=0)[0] - plain.reset(seed=0)[0]
    assert np.all(difference[:32] != 0.0) and np.all(difference[32:] == 0.0)


# --- seeds ------------------------------------------------------------------------------------


def perturbed_episode(seed: int) -> tuple[dict, list, np.ndarray]:
    env = cpg_env.make(
        pushes={"interval_s": [0.2, 0.4], "size_m_s": [0.2, 0.5]},
        body=EVERY_BODY_CHANGE | {"observation_noise": 0.01},
    )
    _, info = env.reset(seed=seed)
    observations, infos = zero_steps(env, 60)
    return info["body"], [i["push_dv"].tolist() for i in infos], observations


def test_the_same_seed_gives_the_same_perturbations_and_another_seed_others():
    body, kicks, observations = perturbed_episode(5)
    same_body, same_kicks, same_observations = perturbed_episode(5)
    other_body, other_kicks, _ = perturbed_episode(6)
    assert body == same_body and kicks == same_kicks
    assert observations.tobytes() == same_observations.tobytes()
    assert any(v != 0.0 for kick in kicks for v in kick)
    assert all(body[name] != other_body[name] for name in body if name != "com_offset_z_m")
    assert kicks != other_kicks


def test_fixed_values_and_absent_settings_draw_nothing_so_the_episodes_draws_stay_where_they_were():
    plain = cpg_env.make()
    plain.reset(seed=9)
    fixed = cpg_env.make(  # fixed values and a schedule: no draws
        body={"latency_s": 0.02, "mass_scale": 1.2}, pushes={"kicks": [{"time_s": 0, "dv_xy_m_s": [0, 1]}]}
    )
    fixed.reset(seed=9)
    assert plain.unwrapped.np_random.random() == fixed.unwrapped.np_random.random()


# --- settings ---------------------------------------------------------------------------------


def test_plain_mappings_give_the_same_settings_as_the_classes():
    config = CPGQuadConfig(
        pushes={"kicks": [{"time_s": 4, "dv_xy_m_s": [0, 1]}]},
        body={"mass_scale": [0.8, 1.2], "latency_s": 0.02},
    )
    assert config.pushes == PushSettings(kicks=(Kick(4.0, (0.0, 1.0)),))
    assert config.body == BodySettings(mass_scale=(0.8, 1.2), latency_s=(0.02, 0.02))


@pytest.mark.parametrize(
    "settings, match",
    [
        ({"body": {"mass_scale": -0.5}}, r"BodySettings.mass_scale .* in \(0, inf\), got -0.5"),
        ({"body": {"mass_scale": [1.3, 0.7]}}, r"mass_scale .*low <= high, got \[1.3, 0.7\]: low 1.3 > high 0.7"),
        ({"body": {"friction_scale": math.nan}}, r"BodySettings.friction_scale must be .*, got nan"),
        ({"body": {"latency_s": [-0.01, 0.02]}}, r"BodySettings.latency_s .* in \[0, inf\), got \[-0.01, 0.02\]"),
        ({"body": {"knee_damping_scale": "soft"}}, r"knee_damping_scale must be a number or a \(low, high\) pair"),
        ({"body": {"com_offset_m": [[0, 0.1], [0.1, 0]]}}, r"com_offset_m must be .*, got \[\[0, 0.1\], \[0.1, 0\]\]"),
        ({"body": {"com_offset_m": [0.0, [0.2, 0.1], 0.0]}}, r"com_offset_m\[y\] .*low 0.2 > high 0.1"),
        ({"body": {"mass": 1.2}}, r"body( option)?: unknown keys \['mass'\]; valid keys are \['mass_scale'"),
        ({"body": {"observation_noise": -0.1}}, r"observation_noise must be a finite std >= 0, got -0.1"),
        ({"body": {"observation_noise": {"joint_angles": 0.1}}}, r"unknown observation parts \['joint_angles'\]; valid parts are \['gravity_in_torso'"),
        ({"body": "heavy"}, r"body( option)? must be a BodySettings, a mapping of its fields or None, got 'heavy'"),
        ({"pushes": {"interval_s": 0.0, "size_m_s": 1.0}}, r"PushSettings.interval_s .* in \(0, inf\), got 0.0"),
        ({"pushes": {"interval_s": 3.0, "size_m_s": [-1.0, 1.0]}}, r"PushSettings.size_m_s .* in \[0, inf\)"),
        ({"pushes": {"interval_s": 3.0}}, r"needs kicks, or both interval_s and size_m_s .* size_m_s=None"),
        ({"pushes": {}}, r"PushSettings needs kicks"),
        ({"pushes": {"kicks": [{"time_s": 1, "dv_xy_m_s": [0, 1]}], "size_m_s": 1.0}}, r"either a schedule .* not both"),
        ({"pushes": {"kicks": [{"time_s": -1, "dv_xy_m_s": [0, 1]}]}}, r"Kick.time_s must be a finite time >= 0 in s, got -1"),
        ({"pushes": {"kicks": [{"time_s": 1, "dv_xy_m_s": [0, math.inf]}]}}, r"Kick.dv_xy_m_s must be a pair .*, got inf"),
        ({"pushes": {"kicks": [{"time_s": 1, "dv_xy_m_s": [0, 1, 2]}]}}, r"Kick.dv_xy_m_s must be a pair .*, got \[0, 1, 2\]"),
        ({"pushes": {"kicks": [{"time_s": 2, "dv_xy_m_s": [0, 1]}, {"time_s": 1, "dv_xy_m_s": [1, 0]}]}}, r"times must increase, got 1.0 after 2.0"),
        ({"pushes": {"kicks": [{"at": 2, "dv_xy_m_s": [0, 1]}]}}, r"kicks entry: unknown keys \['at'\]; valid keys are \['time_s', 'dv_xy_m_s'\]"),
        ({"pushes": {"interval_s": 1.0, "size_m_s": 1.0, "first_s": -2}}, r"PushSettings.first_s must be .*, got -2"),
    ],
)  # fmt: skip
def test_bad_perturbation_settings_are_refused_naming_the_value_and_the_valid_range(settings, match):
    with pytest.raises(ValueError, match=match):
        CPGQuadConfig(**settings)
    # the same as reset options, before anything of the episode is drawn or changed
    env = cpg_env.make()
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=settings)


def test_observation_noise_on_a_part_the_env_does_not_observe_is_refused_at_reset():
    env = CPGQuadEnv(action_mode="direct", body={"observation_noise": {"leg_outputs": 0.1}})
    with pytest.raises(
        ValueError, match=r"names parts \['leg_outputs'\] this env does not observe; its parts are"
    ):
        env.reset(seed=0)


def test_a_pickled_perturbed_env_continues_as_the_original():
    import pickle

    env = cpg_env.make(pushes={"interval_s": [0.1, 0.2], "size_m_s": 0.3})
    env.reset(seed=12, options={"body": EVERY_BODY_CHANGE | {"observation_noise": 0.01}})
    zero_steps(env, 20)
    clone = pickle.loads(pickle.dumps(env))
    original, copied = zero_steps(env, 40), zero_steps(clone, 40)
    assert original[0].tobytes() == copied[0].tobytes()
    assert [i["push_dv"].tolist() for i in original[1]] == [i["push_dv"].tolist() for i in copied[1]]
    # and the clone's next reset undoes the body in its own model
    clone.reset(seed=0)
    assert np.array_equal(clone.unwrapped.model.body_mass, load_model("ghostdog.xml").body_mass)
