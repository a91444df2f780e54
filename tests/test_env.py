"""CPGQuad-v0: the Gymnasium contract, the residual's bit-for-bit zero, rewards, and real walking."""

import math
import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import cpg_env
import cpg_env.core.mujoco_conventions as mujoco_conventions
from cpg_env.core.env import OBSERVATION_SLICES, CPGQuadEnv, HealthLimits
from cpg_env.core.gaits import phase_vector, resolve_gait
from cpg_env.core.generators import CPGGenerator, SineGenerator
from cpg_env.core.mapping import HipMapping
from cpg_env.core.observation import gait_encoding
from cpg_env.lab.metrics import LEGS


def rollout(env, actions=None, n_steps=100, seed=0, options=None):
    """Observations, rewards and infos of a rollout (zero actions unless given)."""
    obs, info = env.reset(seed=seed, options=options)
    observations, rewards, infos = [obs], [], [info]
    for step in range(n_steps):
        action = np.zeros(env.action_space.shape) if actions is None else actions[step]
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), infos


def test_registered_under_both_ids():
    for env_id in (cpg_env.ENV_ID, "cpg_env:CPGQuad-v0"):
        env = gym.make(env_id)
        assert isinstance(env.unwrapped, CPGQuadEnv)
        env.close()


def test_gymnasium_and_sb3_env_checkers_pass():
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    # with the render check: headless, the env advertises only the modes it can serve
    gym_check_env(gym.make("CPGQuad-v0", time_limit_s=1.0).unwrapped)
    sb3_check_env(CPGQuadEnv(time_limit_s=1.0), warn=True)
    gym_check_env(gym.make("CPGQuad-v0", action_mode="direct", time_limit_s=1.0).unwrapped)


def test_spaces_and_observation_layout():
    env = CPGQuadEnv(gait="bound", mapping=HipMapping())  # no hind delay: the commanded gait is the table
    obs, info = env.reset(seed=3)
    assert env.action_space.shape == (8,) and env.observation_space.shape == (54,)
    assert obs.dtype == np.float32 and obs.shape == (54,)
    np.testing.assert_allclose(obs[0:3], [0, 0, -1], atol=0.05)  # gravity points down in the torso frame
    np.testing.assert_allclose(obs[10:12], [1, 0], atol=0.05)  # heading along +x
    phases = 2 * np.pi * phase_vector("bound")
    np.testing.assert_allclose(
        obs[38:46], np.column_stack([np.cos(phases), np.sin(phases)]).ravel(), atol=1e-6
    )
    np.testing.assert_array_equal(obs[46:], 0.0)
    assert info["gait"] == "bound" and info["gait_table"] == {"LF": 0.0, "LH": 0.5, "RH": 0.5, "RF": 0.0}
    direct = CPGQuadEnv(action_mode="direct")
    assert direct.action_space.shape == (4,) and direct.reset(seed=0)[0].shape == (36,)


def test_direct_mode_runs_no_generator_and_observes_only_the_body():
    env = CPGQuadEnv(action_mode="direct", gait="pace")
    obs, info = env.reset(seed=0)
    assert env.generator is None and env.generator_kind is None and env.mapping is None
    assert list(env.observation_structure)[-2:] == ["foot_contacts", "previous_action"]
    # the gait only labels the episode; there is no frequency, phase or mapping to report
    assert info["gait"] == "pace" and "oscillator_phase" not in info and "mapping" not in info
    action = np.array([0.3, -0.2, 0.1, 0.4])
    obs, _, _, _, info = env.step(action)
    np.testing.assert_array_equal(obs[32:], action.astype(np.float32))
    np.testing.assert_allclose(info["hip_targets"], action * np.pi / 2)
    for options, named in (
        ({"frequency_hz": 2.0}, "frequency_hz"),
        ({"schedule": [{"time_s": 1, "gait": "trot"}]}, "schedule"),
    ):
        with pytest.raises(
            ValueError, match=rf"\['{named}'\] set the rhythm generator.*action_mode='direct'"
        ):
            env.reset(seed=0, options=options)
    assert env.reset(seed=0, options={"gait": "trot"})[1]["gait"] == "trot"


@pytest.mark.parametrize("action_mode", ["residual", "direct"])
def test_observation_structure_covers_the_observation_in_the_documented_rows(action_mode):
    env = CPGQuadEnv(action_mode=action_mode)
    obs, _ = env.reset(seed=0)
    assert sum(env.observation_structure.values()) == obs.shape[0] == env.observation_space.shape[0]
    rows = env.observation_slices
    assert list(rows) == list(env.observation_structure)
    assert rows["foot_contacts"] == slice(28, 32)
    np.testing.assert_array_equal(obs[rows["foot_contacts"]], env.robot.foot_contacts().astype(np.float32))
    if action_mode == "direct":
        assert rows["previous_action"] == slice(32, 36)
        return
    assert rows["oscillator_phase_cos_sin"] == slice(32, 34)
    assert rows["gait_encoding"] == slice(38, 46) and rows["previous_action"].start == 46
    phase = env.generator.oscillator_phase
    np.testing.assert_allclose(
        obs[rows["oscillator_phase_cos_sin"]], [np.cos(phase), np.sin(phase)], atol=1e-6
    )


@pytest.mark.parametrize("r0", [1.0, 0.9])
def test_every_observation_row_is_what_its_accessor_reads(r0):
    # the observation is gathered in one go from a buffer; check each row against the named
    # accessor it stands for, mid-gait, with a residual and a non-unit r0
    env = CPGQuadEnv(gait="trot", r0=r0)
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = rng.uniform(-1.5, 1.5, 8)  # beyond the box too: the observation has the clipped one
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
    robot, generator = env.robot, env.generator
    heading, phase = robot.heading(), generator.oscillator_phase
    rotation = env.data.xmat[env.model.body("torso").id].reshape(3, 3)  # a numpy oracle for R^T g, R^T v
    expected = np.concatenate([
        rotation.T @ [0, 0, -1], rotation.T @ robot.world_linear_velocity(), robot.body_angular_velocity(),
        [robot.body_height(), np.cos(heading), np.sin(heading)],
        robot.joint_angles(), robot.joint_velocities(), robot.foot_contacts(),
        [np.cos(phase), np.sin(phase)], generator.leg_outputs / r0,
    ])  # fmt: skip
    assert np.abs(robot.body_linear_velocity()).max() > 0.05  # a moving torso: the rotation shows
    np.testing.assert_allclose(obs[:38], expected, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(obs[46:], np.clip(action, -1, 1).astype(np.float32))


def test_zero_action_is_the_open_loop_gait_bit_for_bit():
    """A zero residual rollout equals driving the hips from the generator with no agent at all."""
    # no fall ends the episode early: the comparison runs all 60 steps whatever the tuned gait does
    env = CPGQuadEnv(gait="transverse_gallop", frequency_hz=1.4, terminate_when_unhealthy=False)
    _, _, infos = rollout(env, n_steps=60, seed=5)
    assert len(infos) == 61
    x_env = [info["x_position"] for info in infos]

    # the same physics, driven straight from a fresh CPG through the mapping, no residual code
    ref = CPGQuadEnv(gait="transverse_gallop", frequency_hz=1.4)
    ref.reset(seed=5)
    mapping = ref.mapping
    # the chains run the table less the hind legs' footfall delay (HipMapping.commanded)
    commanded = mapping.commanded(resolve_gait("transverse_gallop"))
    generator = CPGGenerator(commanded, 1.4, ref.config.g, ref.config.r0)
    generator.reset(commanded, 1.4)
    x_ref = [float(ref.robot.body_position()[0])]
    for _ in range(60):
        legs = generator.advance(ref.dt, ref.frame_skip)
        for targets in mapping.offsets() + mapping.scales() * legs:
            ref.robot.set_hip_targets(targets)
            mujoco.mj_step(ref.model, ref.data)
        x_ref.append(float(ref.robot.body_position()[0]))
    assert x_env == x_ref


def test_settled_cpg_gives_the_sine_generators_hip_targets():
    mapping = HipMapping()
    for gait in ("trot", "rotary_gallop", "walk_lateral", "pronk"):
        cpg, sine = CPGGenerator(gait, 1.3, 5.0, 0.9), SineGenerator(gait, 1.3, 0.9)
        cpg.reset(gait, 1.3), sine.reset(gait, 1.3)
        for _ in range(200):
            a = mapping.offsets() + mapping.scales() * cpg.advance(0.02, 10)
            b = mapping.offsets() + mapping.scales() * sine.advance(0.02, 10)
            assert np.abs(a - b).max() < 1e-9


def test_residual_shifts_offsets_and_scales_as_documented():
    env = CPGQuadEnv(max_offset_rad=0.1, max_scale_frac=0.2)
    env.reset(seed=0)
    action = np.array([1.0, -1.0, 0.5, 0.0, 1.0, -1.0, 0.0, 0.5])
    offsets, scales = env.drive.residual(action)
    np.testing.assert_allclose(offsets - env.mapping.offsets(), [0.1, -0.1, 0.05, 0.0])
    np.testing.assert_allclose(scales / env.mapping.scales(), [1.2, 0.8, 1.0, 1.1])


def test_the_drives_fast_residual_is_bit_identical_to_the_pure_formula():
    env = CPGQuadEnv(gait="walk_lateral", max_offset_rad=0.13, max_scale_frac=0.37)
    env.reset(seed=0)
    rng = np.random.default_rng(3)
    for action in [*rng.uniform(-1, 1, (200, 8)), np.zeros(8), np.ones(8), -np.ones(8)]:
        fast = env.drive.residual(action)
        pure = env.mapping.with_residual(action, 0.13, 0.37)
        assert fast[0].tobytes() == pure[0].tobytes() and fast[1].tobytes() == pure[1].tobytes()


def test_a_pickled_env_keeps_its_fast_residual_writing_its_own_buffer():
    env = CPGQuadEnv()
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    action = np.full(8, 0.5)
    offsets, scales = clone.drive.residual(action)
    expected = env.mapping.with_residual(action, env.config.max_offset_rad, env.config.max_scale_frac)
    assert offsets.tobytes() == expected[0].tobytes() and scales.tobytes() == expected[1].tobytes()
    # the rows are views of one buffer: the next call rewrites them
    clone.drive.residual(np.zeros(8))
    assert offsets.tobytes() == env.mapping.offsets().tobytes()


def test_reward_terms_sum_to_reward():
    env = CPGQuadEnv(gait="trot")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (50, 8))
    _, rewards, infos = rollout(env, actions, n_steps=50, seed=1)
    for reward, info in zip(rewards, infos[1:], strict=True):
        terms = [value for key, value in info.items() if key.startswith("reward_")]
        assert len(terms) == 7
        assert reward == sum(terms)
        assert info["reward_energy"] <= 0 and info["reward_action"] < 0 and info["reward_healthy"] > 0


def test_target_speed_switches_forward_term_to_tracking():
    env = CPGQuadEnv(target_speed=0.3)
    _, _, infos = rollout(env, n_steps=20)
    for info in infos[1:]:
        expected = 2.0 * np.exp(-(((info["x_velocity"] - 0.3) / 0.25) ** 2))
        assert info["reward_forward"] == pytest.approx(expected)


def test_same_seed_same_trajectory_and_noise_differs_across_seeds():
    env = CPGQuadEnv(gait="pace", reset_noise_scale=0.05)
    actions = np.random.default_rng(1).uniform(-1, 1, (40, 8))
    a, ra, _ = rollout(env, actions, 40, seed=7)
    b, rb, _ = rollout(CPGQuadEnv(gait="pace", reset_noise_scale=0.05), actions, 40, seed=7)
    c, _, _ = rollout(env, actions, 40, seed=8)
    assert np.array_equal(a, b) and np.array_equal(ra, rb)
    assert not np.array_equal(a[0], c[0])


def test_observations_do_not_share_memory():
    env = CPGQuadEnv()
    obs0, _ = env.reset(seed=0)
    obs1, *_ = env.step(np.zeros(8))
    assert not np.shares_memory(obs0, obs1)
    obs1_copy = obs1.copy()
    env.step(np.zeros(8))
    assert np.array_equal(obs1, obs1_copy)


def test_reset_options_choose_gait_and_frequency_for_the_episode():
    env = CPGQuadEnv(gait="trot")
    _, info = env.reset(seed=0, options={"gait": "pace", "frequency_hz": 1.5})
    assert info["gait"] == "pace" and info["frequency_hz"] == 1.5
    table = {"LF": 0.0, "LH": 0.3, "RH": 0.6, "RF": 0.9}
    _, info = env.reset(seed=0, options={"gait": table})
    assert info["gait_table"] == pytest.approx(table)
    _, info = env.reset(seed=0)
    assert info["gait"] == "trot"


def test_hind_delay_commands_the_hind_legs_earlier_and_keeps_the_table_as_the_target():
    delayed = HipMapping(hind_delay_cycles=0.2)
    env = CPGQuadEnv(gait="trot", mapping=delayed)
    obs, info = env.reset(seed=0)
    commanded = np.array([0.0, 0.3, 0.8, 0.5])  # LH 0.5 - 0.2, RH 0.0 - 0.2 wrapped
    np.testing.assert_allclose(env.generator.gait.phases, commanded, atol=1e-12)
    assert info["gait_table"] == {"LF": 0.0, "LH": 0.5, "RH": 0.0, "RF": 0.5}
    angles = 2 * np.pi * commanded
    np.testing.assert_allclose(
        obs[38:46], np.column_stack([np.cos(angles), np.sin(angles)]).ravel(), atol=1e-6
    )
    # the hips follow the commanded phases (the settled CPG: leg i = r0 cos(phase - 2 pi phase_i))
    _, _, infos = rollout(env, n_steps=60)
    for info in infos[1:]:
        expected = delayed.offsets() + delayed.scales() * np.cos(info["oscillator_phase"] - angles)
        np.testing.assert_allclose(info["hip_targets"], expected, atol=1e-6)
    table_angles = 2 * np.pi * phase_vector("trot")
    hind_off_table = delayed.offsets() + delayed.scales() * np.cos(
        infos[30]["oscillator_phase"] - table_angles
    )
    assert np.abs(infos[30]["hip_targets"] - hind_off_table)[[1, 2]].min() > 0.05


def test_the_steering_trim_leans_the_left_hips_forward_and_the_right_ones_back():
    plain, trimmed = (
        HipMapping(0.1, 0.5, -0.2, 0.4),
        HipMapping(0.1, 0.5, -0.2, 0.4, left_right_offset_rad=0.05),
    )
    _, _, a = rollout(CPGQuadEnv(gait="trot", mapping=plain), n_steps=40)
    _, _, b = rollout(CPGQuadEnv(gait="trot", mapping=trimmed), n_steps=40)
    for x, y in zip(a[1:], b[1:], strict=True):
        # LEGS order LF LH RH RF: the rhythm is the same, only the left/right offsets part
        np.testing.assert_allclose(
            y["hip_targets"] - x["hip_targets"], [0.05, 0.05, -0.05, -0.05], atol=1e-12
        )
    assert HipMapping.from_config(trimmed.to_config()) == trimmed
    assert "left_right" not in plain.to_config()  # an untrimmed entry reads as before
    with pytest.raises(ValueError, match=r"unknown keys \['left_rihgt'\].*left_right"):
        HipMapping.from_config(plain.to_config() | {"left_rihgt": {"offset_rad": 0.05}})


def test_every_leg_can_have_its_own_offset_and_scale():
    offsets = {"LF": 0.3, "LH": -0.1, "RH": -0.35, "RF": 0.05}
    scales = {"LF": 0.6, "LH": 0.2, "RH": 0.45, "RF": 0.3}
    mapping = HipMapping.from_legs(offsets, scales, hind_delay_cycles=-0.1)
    assert mapping.per_leg and mapping.hind_delay_cycles == -0.1
    np.testing.assert_allclose(mapping.offsets(), [offsets[leg] for leg in LEGS], atol=1e-12)
    np.testing.assert_allclose(mapping.scales(), [scales[leg] for leg in LEGS], atol=1e-12)
    # the env drives each hip with its own pair: hip_i = offset_i + scale_i * y_i
    env = CPGQuadEnv(gait="trot", mapping=mapping)
    _, _, infos = rollout(env, n_steps=30)
    angles = 2 * np.pi * phase_vector(mapping.commanded(resolve_gait("trot")))
    for info in infos[1:]:
        expected = mapping.offsets() + mapping.scales() * np.cos(info["oscillator_phase"] - angles)
        np.testing.assert_allclose(info["hip_targets"], expected, atol=1e-6)
    # written only where they are not 0, and read back exactly
    config = mapping.to_config()
    assert set(config) == {"front", "hind", "left_right", "diagonal"}
    assert HipMapping.from_config(config) == mapping
    assert set(HipMapping(0.1, 0.5, -0.2, 0.4, diagonal_scale_frac=0.2).to_config()) == {
        "front",
        "hind",
        "diagonal",
    }


@pytest.mark.parametrize(
    ("build", "named"),
    [
        (
            lambda: HipMapping(left_right_scale_frac=1.0),
            r"left_right_scale_frac must lie in \(-1, 1\), got 1\.0",
        ),
        (lambda: HipMapping(diagonal_scale_frac=-1.5), r"diagonal_scale_frac must lie in \(-1, 1\)"),
        (lambda: HipMapping(diagonal_offset_rad=math.nan), "diagonal_offset_rad must be a finite number"),
        (
            lambda: HipMapping.from_legs({"LF": 0, "LH": 0, "RH": 0}, dict.fromkeys(LEGS, 0.5)),
            r"LF.*LH.*RH.*RF",
        ),
        (
            lambda: HipMapping.from_legs(
                dict.fromkeys(LEGS, 0.0), dict(zip(LEGS, (0.5, 0.5, -0.1, 0.5), strict=True))
            ),
            "> 0",
        ),
        (
            lambda: HipMapping.from_config({**HipMapping().to_config(), "diagonal": {"scale": 0.2}}),
            r"diagonal has unknown keys \['scale'\]; valid keys are \['offset_rad', 'scale_frac'\]",
        ),
        (
            lambda: HipMapping.from_config({**HipMapping().to_config(), "left_right": 0.1}),
            "left_right must be a mapping",
        ),
    ],
)
def test_bad_per_leg_trims_raise_naming_the_value(build, named):
    with pytest.raises(ValueError, match=named):
        build()


def test_a_schedule_switch_commands_the_new_gait_less_the_hind_delay():
    env = CPGQuadEnv(gait="trot", mapping=HipMapping(hind_delay_cycles=-0.1), terminate_when_unhealthy=False)
    _, _, infos = rollout(env, n_steps=80, options={"schedule": [{"time_s": 1.0, "gait": "pace"}]})
    assert infos[70]["gait"] == "pace" and infos[70]["gait_table"] == {
        "LF": 0.0,
        "LH": 0.0,
        "RH": 0.5,
        "RF": 0.5,
    }
    np.testing.assert_allclose(env.generator.gait.phases, [0.0, 0.1, 0.6, 0.5], atol=1e-12)


@pytest.mark.parametrize("delay", [0.5, -0.5, 0.7, float("nan")])
def test_a_hind_delay_outside_half_a_cycle_is_refused_naming_it(delay):
    with pytest.raises(ValueError, match="hind_delay_cycles"):
        HipMapping(hind_delay_cycles=delay)


def test_schedule_switches_gait_mid_episode_and_cpg_targets_stay_continuous():
    schedule = [{"time_s": 1.0, "gait": "pace"}, {"time_s": 2.0, "frequency_hz": 1.5}]
    largest_step = {}
    for generator in ("cpg", "sine"):
        # the pre-tuning shared set at 1.85 Hz (no hind delay): a fixed mapping, not the tuned file's
        mapping = HipMapping(0.019, 0.5115, 0.5931, 0.2958)
        env = CPGQuadEnv(
            gait="trot",
            frequency_hz=1.85,
            mapping=mapping,
            generator=generator,
            terminate_when_unhealthy=False,
        )
        _, _, infos = rollout(env, n_steps=150, options={"schedule": schedule})
        assert (
            infos[40]["gait"] == "trot" and infos[60]["gait"] == "pace" and infos[120]["frequency_hz"] == 1.5
        )
        targets = np.array([info["hip_targets"] for info in infos[1:]])
        jumps = np.abs(np.diff(targets, axis=0)).max(axis=1)
        largest_step[generator] = jumps[45:55].max(), jumps[10:40].max()
    (cpg_switch, cpg_steady), (sine_switch, _) = largest_step["cpg"], largest_step["sine"]
    # the CPG's neurons glide to the new lags no faster than the gait itself moves; the table jumps
    assert cpg_switch < 1.1 * cpg_steady
    assert sine_switch > 3.0 * cpg_switch


def test_cold_cpg_start_is_the_seeds_and_grows_at_rate_g():
    env = CPGQuadEnv(gait="trot", cpg_start="cold", g=5.0, reset_noise_scale=0.0)
    env.reset(seed=0)
    np.testing.assert_allclose(env.generator.neurons, [0.1] + [0.0] * 13, atol=1e-15)
    for _ in range(25):  # 0.5 s: r = r0 - (r0 - 0.1) exp(-g t)
        env.step(np.zeros(8))
    assert np.hypot(*env.generator.neurons[:2]) == pytest.approx(1.0 - 0.9 * np.exp(-2.5), rel=1e-9)
    with pytest.raises(ValueError, match=r"cpg_start.*settled.*cold.*'warm'"):
        CPGQuadEnv(cpg_start="warm")
    with pytest.raises(ValueError, match="cpg_start='cold' needs generator='cpg'"):
        CPGQuadEnv(generator="sine", cpg_start="cold")


def test_bad_inputs_raise_naming_the_value():
    env = CPGQuadEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array([np.nan] + [0.0] * 7))
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array([np.inf] + [0.0] * 7))
    with pytest.raises(ValueError, match=r"action must have shape \(8,\)"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match=r"unknown reset options \['gaits'\]; valid options are"):
        env.reset(options={"gaits": "trot"})
    with pytest.raises(ValueError, match=r"unknown gait 'trott'; valid gaits are \[.*'trot'"):
        env.reset(options={"gait": "trott"})
    with pytest.raises(
        ValueError,
        match=r"generator must be one of \('cpg', 'sine', 'cpg_reset', 'cpg_feedback', 'cpg_leg_feedback'\), got 'cosine'",
    ):
        CPGQuadEnv(generator="cosine")
    with pytest.raises(ValueError, match=r"action_mode must be one of \('residual', 'direct'\), got 'delta'"):
        CPGQuadEnv(action_mode="delta")
    with pytest.raises(ValueError, match="frequency_hz must be a positive finite number, got -1"):
        CPGQuadEnv(frequency_hz=-1)
    with pytest.raises(ValueError, match=r"control_dt=0.0155 must be a whole multiple"):
        CPGQuadEnv(control_dt=0.0155)
    with pytest.raises(
        ValueError, match=r"render_mode must be one of \('rgb_array', 'depth_array'.*got 'ascii'"
    ):
        CPGQuadEnv(render_mode="ascii")


def test_out_of_range_actions_are_clipped():
    a, _, _ = rollout(CPGQuadEnv(), np.full((20, 8), 5.0), 20)
    b, _, _ = rollout(CPGQuadEnv(), np.full((20, 8), 1.0), 20)
    np.testing.assert_array_equal(a, b)


def test_the_gait_encoding_rows_follow_a_schedules_gait_switch():
    # the encoding (of the phases the CPG is commanded) is held between gait switches, not
    # rewritten every step: a switch must move it, and a new episode bring its own back
    env = CPGQuadEnv(gait="trot")
    obs, _ = env.reset(seed=0, options={"schedule": [{"time_s": 0.1, "gait": "pace"}]})
    rows = OBSERVATION_SLICES["gait_encoding"]
    trot = gait_encoding(env.generator.gait).astype(np.float32)
    np.testing.assert_array_equal(obs[rows], trot)
    for _ in range(10):
        obs, *_ = env.step(np.zeros(8))
    assert env.generator.gait.name == "pace"
    pace = gait_encoding(env.generator.gait).astype(np.float32)
    assert not np.array_equal(trot, pace)
    np.testing.assert_array_equal(obs[rows], pace)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[rows], trot)


def test_env_pickles_and_continues_identically():
    env = CPGQuadEnv(gait="bound")
    env.reset(seed=2)
    for _ in range(10):
        env.step(np.zeros(8))
    clone = pickle.loads(pickle.dumps(env))
    a = env.step(np.full(8, 0.3))[0]
    b = clone.step(np.full(8, 0.3))[0]
    np.testing.assert_array_equal(a, b)


def test_runs_under_gymnasium_async_vector_env_and_sb3_subproc():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    envs = gym.make_vec("CPGQuad-v0", num_envs=2, vectorization_mode="async", time_limit_s=0.5)
    obs, _ = envs.reset(seed=0)
    for _ in range(5):
        obs, *_ = envs.step(np.zeros((2, 8)))
    assert obs.shape == (2, 54) and np.all(np.isfinite(obs))
    envs.close()
    # Subprocesses start fresh: the "module:id" form imports cpg_env there so the id is registered.
    vec = make_vec_env(
        "cpg_env:CPGQuad-v0", n_envs=2, vec_env_cls=SubprocVecEnv, env_kwargs={"time_limit_s": 0.5}
    )
    vec.reset()
    obs, rewards, dones, infos = vec.step(np.zeros((2, 8)))
    assert obs.shape == (2, 54) and "reward_forward" in infos[0]
    vec.close()


def test_rgb_array_render_headless():
    env = CPGQuadEnv(render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8 and frame.std() > 1.0
    env.close()


def test_human_render_without_display_is_refused_at_construction(monkeypatch):
    monkeypatch.setattr(mujoco_conventions, "HAS_DISPLAY", False)
    with pytest.raises(ValueError, match=r"render_mode='human' needs a display.*'rgb_array', 'depth_array'"):
        CPGQuadEnv(render_mode="human")


def test_fall_terminates_with_a_reason():
    env = CPGQuadEnv(health_limits=HealthLimits(min_upright=0.5, min_body_height_m=10.0))
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(8))
    assert terminated and info["termination_reason"] == "body_height" and info["reward_healthy"] == 0.0


@pytest.mark.parametrize("field", ["qpos", "qvel", "qacc_warmstart"])
def test_non_finite_physics_ends_the_episode_without_nan_observations(field):
    env = CPGQuadEnv()
    env.reset(seed=0)
    getattr(env.data, field)[:] = np.nan
    obs, reward, terminated, _, info = env.step(np.zeros(8))
    assert terminated and info["termination_reason"] == "non_finite"
    assert np.all(np.isfinite(obs)) and reward == 0.0
    # the physics was put back to standing: stepping on would report a fresh robot as this episode
    with pytest.raises(RuntimeError, match=r"non-finite physics state .* call reset\(\)"):
        env.step(np.zeros(8))
    env.reset(seed=1)
    assert not env.step(np.zeros(8))[2]


def test_mujoco_warnings_are_logged_not_written_into_the_working_directory(tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    env = CPGQuadEnv()
    env.reset(seed=0)
    env.data.qvel[:] = 1e30
    with caplog.at_level("WARNING", logger="cpg_env.mujoco"):
        assert env.step(np.zeros(8))[4]["termination_reason"] == "non_finite"
    assert any("MuJoCo: Nan, Inf or huge value in QVEL" in r.getMessage() for r in caplog.records)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_hostile_inputs_get_errors_that_name_the_value():
    with pytest.raises(
        ValueError, match=r"reset options must be a mapping .* got 'trot'; valid keys are \['gait'"
    ):
        CPGQuadEnv().reset(options="trot")
    with pytest.raises(ValueError, match=r"frequency_hz must be at most 10 Hz, got 1e\+50"):
        CPGQuadEnv(frequency_hz=1e50)
    with pytest.raises(ValueError, match=r"frequency_hz must be at most 10 Hz, got 1e\+21"):
        CPGQuadEnv().reset(options={"frequency_hz": 1e21})
    with pytest.raises(ValueError, match=r"schedule entry \{'time_s': 5\} switches nothing"):
        CPGQuadEnv().reset(options={"schedule": [{"time_s": 5}]})
    with pytest.raises(ValueError, match="frequency_hz must be at most 10 Hz"):
        CPGQuadEnv().reset(options={"schedule": [{"time_s": 5, "frequency_hz": 1e40}]})
    with pytest.raises(ValueError, match="spine_target_rad must be a finite angle in rad, got nan"):
        CPGQuadEnv(spine_target_rad=float("nan"))
    CPGQuadEnv(frequency_hz=10.0).reset(seed=0)  # the bound itself is allowed


def test_malformed_yaml_names_the_file(tmp_path):
    from agents.config import ConfigError, read_yaml
    from cpg_env.core.mapping import load_mapping

    bad = tmp_path / "broken.yaml"
    bad.write_text("shared: [front_offset_rad: 0.1\n")
    with pytest.raises(ValueError, match=r"mapping file .*broken.yaml is not valid YAML"):
        load_mapping(None, path=bad)
    with pytest.raises(ConfigError, match=r"config file .*broken.yaml is not valid YAML"):
        read_yaml(bad)


def test_step_before_reset_says_call_reset_first():
    with pytest.raises(RuntimeError, match=r"step\(\) before reset\(\): call reset\(\) first"):
        CPGQuadEnv().step(np.zeros(8))


def test_a_failed_reset_leaves_step_refused_until_a_good_one():
    env = CPGQuadEnv()
    with pytest.raises(ValueError, match="schedule must be a list"):
        env.reset(seed=0, options={"schedule": "trot"})
    with pytest.raises(RuntimeError, match=r"the last reset\(\) raised an error; call reset\(\) again"):
        env.step(np.zeros(8))
    env.reset(seed=0)
    env.step(np.zeros(8))


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (
            np.zeros(8) + 0.5j,
            r"action must be real numbers \(a float or int array of shape \(8,\)\), got dtype complex128",
        ),
        ("abc", r"action must be real numbers .*got dtype <U3: 'abc'"),
        (["0.1"] * 8, r"action must be real numbers .*got dtype <U3"),
        (np.ones(8, bool), r"action must be real numbers .*got dtype bool"),
        ([None] * 8, r"action must be real numbers .*got dtype object"),
        ([0.0, [1.0]] + [0.0] * 6, r"action must be real numbers .*inhomogeneous"),
    ],
)
def test_a_complex_boolean_or_non_numeric_action_is_refused_naming_the_dtype(action, message):
    env = CPGQuadEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_float32_int_and_list_actions_act_as_their_float64_values():
    reference, _, _ = rollout(CPGQuadEnv(), np.full((5, 8), 0.5), 5)
    for actions in (np.full((5, 8), 0.5, np.float32), [[0.5] * 8] * 5):
        observations, _, _ = rollout(CPGQuadEnv(), actions, 5)
        np.testing.assert_array_equal(observations, reference)
    ones, _, _ = rollout(CPGQuadEnv(), np.ones((5, 8), int), 5)
    np.testing.assert_array_equal(ones, rollout(CPGQuadEnv(), np.ones((5, 8)), 5)[0])


@pytest.mark.parametrize(
    ("schedule", "message"),
    [
        ({"time_s": 1.0, "gait": "pace"}, r"schedule must be a list of mappings .*got dict \{'time_s': 1\.0"),
        ("pace", r"schedule must be a list of mappings .*got str 'pace'"),
        (5, r"schedule must be a list of mappings .*got int 5"),
        ([{"time_s": "abc", "gait": "pace"}], r"time_s must be a number of seconds, got str 'abc'"),
        ([{"time_s": True, "gait": "pace"}], r"time_s must be a number of seconds, got bool True"),
        (
            [{"time_s": 1.0, "gait": {"LF": 0, "LH": True, "RH": 0, "RF": 0.5}}],
            r"phase of LH must be a number of cycles, got bool True",
        ),
    ],
)
def test_a_schedule_that_is_not_a_list_of_switches_is_refused_naming_it(schedule, message):
    with pytest.raises(ValueError, match=message):
        CPGQuadEnv().reset(seed=0, options={"schedule": schedule})


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"frequency_hz": "2"}, r"frequency_hz must be a positive finite number, got str '2'"),
        ({"frequency_hz": True}, r"frequency_hz must be a positive finite number, got bool True"),
        ({"gait": 3}, r"a gait must be a name \(one of \[.*'trot'.*\]\) or a mapping .*got 3"),
    ],
)
def test_hostile_reset_options_are_refused_naming_them(options, message):
    with pytest.raises(ValueError, match=message):
        CPGQuadEnv().reset(seed=0, options=options)


def test_set_state_refuses_complex_or_non_numeric_states():
    env = CPGQuadEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"qpos must be an array of real numbers, got dtype complex128"):
        env.set_state(env.init_qpos + 0j, env.init_qvel)
    with pytest.raises(ValueError, match=r"qvel must be an array of real numbers, got dtype <U1"):
        env.set_state(env.init_qpos, ["0"] * env.model.nv)


def test_target_speed_given_as_a_word_is_refused_naming_it():
    with pytest.raises(
        ValueError, match=r"target_speed must be a finite speed in m/s or None, got str 'fast'"
    ):
        gym.make("CPGQuad-v0", target_speed="fast")


# --- acceptance on the real physics ----------------------------------------------------------


def run_open_loop(env, seconds=20.0):
    obs, info = env.reset(seed=0)
    x0 = info["x_position"]
    for _ in range(round(seconds / env.dt)):
        obs, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        if terminated:
            return False, info["x_position"] - x0
        if truncated:
            break
    return True, info["x_position"] - x0


def test_zero_amplitude_stands_for_20_seconds():
    mapping = HipMapping(front_offset_rad=0.0, front_scale_rad=0.0, hind_offset_rad=0.0, hind_scale_rad=0.0)
    survived, dx = run_open_loop(CPGQuadEnv(mapping=mapping))
    assert survived and abs(dx) < 0.05


@pytest.mark.parametrize("generator", ["cpg", "sine"])
def test_trot_with_default_mapping_walks_forward_for_20_seconds(generator):
    mapping = HipMapping()  # the GhostDog controller's front 0.5/+0.1, hind 0.8/-0.2
    survived, dx = run_open_loop(
        CPGQuadEnv(gait="trot", frequency_hz=1.0, mapping=mapping, generator=generator)
    )
    assert survived and dx > 1.0


def test_body_floor_touch_sensors_agree_with_the_contact_list():
    env = CPGQuadEnv(
        gait="canter",
        frequency_hz=1.0,
        mapping=HipMapping(),
        terminate_when_unhealthy=False,
        time_limit_s=6.0,
    )
    env.reset(seed=0)
    sensor, contacts = [], []
    for _ in range(300):
        env.step(np.zeros(8))
        sensor.append(env.robot.body_touches_floor())
        contacts.append(env.robot.body_touches_floor_by_contacts())
    assert sensor == contacts and any(contacts)  # the canter falls onto its body, so both cases occur
