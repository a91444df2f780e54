"""The native vector env: env i bit-identical to the single env, Gymnasium's vector conventions, its
errors, and residual PPO on it through the SB3 adapter (agents/native_vec_env.py)."""

import csv
import dataclasses
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space
from test_training import tiny_config

import cpg_env  # noqa: F401  (registers CPGQuad-v0)
from agents.config import EnvConfig
from agents.native_vec_env import NativeVecEnv
from agents.residual_ppo import GaitSampler, make_vec_env, train
from agents.runs import load_agent, step_checkpoints
from cpg_env.core.env import REWARD_NAMES, CPGQuadEnv
from cpg_env.core.vector_env import CPGQuadVectorEnv, info_row

RESIDUAL_SETTINGS = [
    {"gait": "trot", "time_limit_s": 1.0},  # truncates every 50 steps
    {"gait": "pace", "reward_weights": {"gait": 0.5, "drift": 0.0}, "target_speed": 0.5},  # every term kind
    {"gait": "bound", "generator": "sine", "time_limit_s": 0.7},
    {"gait": "walk_lateral", "generator": "cpg_reset", "health_limits": {"min_upright": 0.97}},  # falls
]
DIRECT_SETTINGS = [
    {"action_mode": "direct", "gait": "trot", "time_limit_s": 1.0},
    {"action_mode": "direct", "gait": "pace", "health_limits": {"min_upright": 0.97}},
]


def assert_bit_identical(a, b, where="") -> None:
    """Same types, keys, shapes, dtypes and bytes (so -0.0 is not 0.0, and NaN is NaN), recursively."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, tuple | list):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_bit_identical(x, y, f"{where}[{k}]")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys differ by {sorted(set(a) ^ set(b))}"
        for key in a:
            assert_bit_identical(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, np.ndarray):
        assert (a.shape, a.dtype) == (b.shape, b.dtype), (
            f"{where}: {a.shape} {a.dtype} vs {b.shape} {b.dtype}"
        )
        if a.dtype == object:
            for k, (x, y) in enumerate(zip(a, b, strict=True)):
                assert_bit_identical(x, y, f"{where}[{k}]")
        else:
            assert a.tobytes() == b.tobytes(), f"{where}: {a} vs {b}"
    elif isinstance(a, float):
        assert (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b)), (
            where
        )
    else:
        assert a == b, f"{where}: {a!r} vs {b!r}"


def native_and_sync(settings, mode, **vector_kwargs):
    """The native vector env and a SyncVectorEnv of gym.make envs, with the same settings per env."""
    native = CPGQuadVectorEnv(configs=settings, max_episode_steps=1000, autoreset_mode=mode, **vector_kwargs)
    sync = SyncVectorEnv([lambda s=s: gym.make("CPGQuad-v0", **s) for s in settings], autoreset_mode=mode)
    return native, sync


def run_side_by_side(native, sync, n_steps, n_actions, seed=5, options=None, infos=None) -> int:
    """Step both with the same random actions (some out of range), asserting every result bit-identical;
    return how many episodes ended (each step's infos appended to ``infos`` if given)."""
    reset_options = None if options is None else dict(options)
    assert_bit_identical(
        native.reset(seed=seed, options=options), sync.reset(seed=seed, options=reset_options)
    )
    rng = np.random.default_rng(seed)
    ends = 0
    for step in range(n_steps):
        actions = rng.uniform(-1.2, 1.2, (native.num_envs, n_actions)).astype(np.float32)
        result = native.step(actions)
        assert_bit_identical(result, sync.step(actions), f"step {step}")
        if infos is not None:
            infos.append(result[4])
        ended = result[2] | result[3]
        ends += int(ended.sum())
        if native.autoreset_mode == AutoresetMode.DISABLED and ended.any():
            options = {"reset_mask": ended}
            assert_bit_identical(
                native.reset(options=options), sync.reset(options=dict(options)), "masked reset"
            )
    return ends


# --- bit-identity with the single env -------------------------------------------------------


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_env_i_is_bit_identical_to_the_single_env_through_autoresets(mode):
    native, sync = native_and_sync(RESIDUAL_SETTINGS, mode)
    assert run_side_by_side(native, sync, 300, 8) >= 10  # truncations and falls, in several envs


@pytest.mark.parametrize("num_threads", [1, 2])
def test_direct_mode_is_bit_identical_at_any_thread_count(num_threads):
    native, sync = native_and_sync(DIRECT_SETTINGS, AutoresetMode.NEXT_STEP, num_threads=num_threads)
    assert native.num_threads == num_threads
    assert run_side_by_side(native, sync, 300, 4, seed=11) >= 6


@pytest.mark.parametrize("field", ["qpos", "qvel", "qacc_warmstart"])
def test_a_non_finite_robot_ends_as_in_the_single_env_and_the_others_carry_on(field):
    native, sync = native_and_sync(RESIDUAL_SETTINGS[:3], AutoresetMode.NEXT_STEP)
    assert_bit_identical(native.reset(seed=1), sync.reset(seed=1))
    rng = np.random.default_rng(0)
    for step in range(5):
        if step == 2:  # MuJoCo warns, the step runs again on the robot's own MjData, and it diverged
            native._physics._batch.bind(field)[1] = np.nan
            getattr(sync.envs[1].unwrapped.data, field)[:] = np.nan
        actions = rng.uniform(-1, 1, (3, 8))
        result = native.step(actions)
        assert_bit_identical(result, sync.step(actions), f"step {step}")
        if step == 2:
            obs, rewards, terminated, _, info = result
            assert list(info["termination_reason"]) == [None, "non_finite", None]
            assert terminated.tolist() == [False, True, False] and rewards[1] == 0.0
            assert np.all(np.isfinite(obs)) and not info["_x_velocity"][1]


def test_reset_options_and_seeds_per_env_are_the_single_envs():
    native, sync = native_and_sync(RESIDUAL_SETTINGS[:2], AutoresetMode.NEXT_STEP)
    options = {"gait": "walk_diagonal", "frequency_hz": 1.3}
    assert_bit_identical(native.reset(seed=[7, 8], options=options), sync.reset(seed=[7, 8], options=options))
    assert_bit_identical(native.reset(seed=[9, None]), sync.reset(seed=[9, None]))  # None: env 1 carries on
    assert native.reset(seed=[7, 3])[1]["gait"].tolist() == ["trot", "pace"]
    assert native.np_random_seed == (7, 3)


# --- perturbations and terrain, per env -------------------------------------------------------

RANDOM_PUSHES = {"interval_s": [0.2, 0.5], "size_m_s": [0.3, 1.2], "first_s": 0.1}
RANDOM_BODY = {
    "mass_scale": [0.7, 1.3],
    "com_offset_m": [-0.01, 0.01],
    "friction_scale": [0.4, 1.5],
    "hip_gain_scale": [0.8, 1.2],
    "latency_s": [0.004, 0.03],
    "observation_noise": 0.05,
}
PERTURBED_SETTINGS = [
    {"gait": "trot", "pushes": RANDOM_PUSHES, "time_limit_s": 1.5},
    {"gait": "pace", "time_limit_s": 1.0},  # unperturbed, between perturbed ones
    {"gait": "bound", "body": RANDOM_BODY, "time_limit_s": 1.2},
    {"gait": "trot", "generator": "sine", "pushes": RANDOM_PUSHES, "body": RANDOM_BODY, "time_limit_s": 0.9},
    {"gait": "walk_lateral", "generator": "cpg_reset", "body": {"latency_s": 0.02}},
]


def kicks_given(infos) -> int:
    return sum(int(np.any(info["push_dv"][info["_push_dv"]] != 0.0, axis=1).sum()) for info in infos)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_pushes_and_a_random_body_run_bit_identically_to_the_single_env_beside_unperturbed_envs(mode):
    native, sync = native_and_sync(PERTURBED_SETTINGS, mode)
    infos = []
    assert run_side_by_side(native, sync, 300, 8, seed=3, infos=infos) >= 15  # bodies and kicks redrawn
    assert kicks_given(infos) >= 20  # the kicks moved the batch's robots as they moved the single envs
    assert not any(info["_push_dv"][1] or info.get("_body", np.zeros(5, bool))[1] for info in infos)
    masses = {round(float(m), 6) for info in infos for m in info["body"]["total_mass_kg"][[2, 3]]}
    assert len(masses) >= 4  # each episode's body, in the model each robot ran on


def test_direct_mode_runs_perturbations_bit_identically():
    settings = [{**s, "action_mode": "direct"} for s in DIRECT_SETTINGS]
    settings[0] |= {"pushes": RANDOM_PUSHES, "body": RANDOM_BODY}
    native, sync = native_and_sync(settings, AutoresetMode.NEXT_STEP, num_threads=2)
    assert run_side_by_side(native, sync, 300, 4, seed=4) >= 5


def test_perturbations_as_reset_options_hold_for_that_episode_only():
    settings = [{"gait": "trot", "time_limit_s": 1.0}, {"gait": "pace", "time_limit_s": 0.6}]
    native, sync = native_and_sync(settings, AutoresetMode.NEXT_STEP)
    options = {"pushes": RANDOM_PUSHES, "body": RANDOM_BODY}
    infos = []
    assert run_side_by_side(native, sync, 300, 8, seed=6, options=options, infos=infos) >= 6
    assert infos[0]["_body"].all() and kicks_given(infos[:25]) >= 2
    assert "body" not in infos[-1] and "push_dv" not in infos[-1]  # the autoresets' episodes have none


TERRAIN_SETTINGS = [
    {"gait": "trot", "terrain": {"kind": "rough", "roughness_m": 0.03}, "time_limit_s": 1.5},
    {"gait": "pace", "terrain": {"kind": "flat"}, "time_limit_s": 1.0},  # level ground, nothing else
    {"gait": "trot", "terrain": {"kind": "slope", "slope_deg": 8.0}, "pushes": RANDOM_PUSHES},
    {"gait": "bound", "terrain": {"kind": "steps"}, "body": RANDOM_BODY, "time_limit_s": 1.2},
]


@pytest.mark.parametrize(
    "options", [None, {"terrain": {"kind": "slope", "slope_deg": -6.0}}, {"terrain": {"kind": "rough"}}]
)
def test_terrain_runs_bit_identically_on_each_envs_own_ground(options):
    native, sync = native_and_sync(TERRAIN_SETTINGS, AutoresetMode.NEXT_STEP)
    infos = []
    assert run_side_by_side(native, sync, 300, 8, seed=8, options=options, infos=infos) >= 6
    kinds = {(i, kind) for info in infos for i, kind in enumerate(info["terrain"])}
    assert {(0, "rough"), (1, "flat"), (2, "slope"), (3, "steps")} <= kinds  # the autoresets' own
    if options is not None:
        assert infos[0]["terrain"].tolist() == [options["terrain"]["kind"]] * 4


def test_terrain_in_some_envs_only_is_refused_naming_both_floors():
    with pytest.raises(
        ValueError, match=r"same model layout.*env 0 the MJCF floor \(terrain=None\), env 1 has terrain"
    ):
        CPGQuadVectorEnv(configs=[{}, {"terrain": {"kind": "flat"}}])


def test_the_batch_state_is_what_a_kick_writes():
    physics = CPGQuadVectorEnv(2)._physics
    assert np.shares_memory(physics.qvel, physics.state)  # a bound view: writing it moves the robot


# --- rewards and info -------------------------------------------------------------------------


def test_reward_terms_sum_to_the_reward_per_env_and_info_has_the_single_envs_keys():
    native = CPGQuadVectorEnv(configs=RESIDUAL_SETTINGS[:2], max_episode_steps=1000)
    single = CPGQuadEnv(gait="trot")
    _, reset_info = single.reset(seed=0)
    *_, step_info = single.step(np.zeros(8))
    _, infos = native.reset(seed=0)
    assert {k for k in infos if not k.startswith("_")} == set(reset_info)
    rng = np.random.default_rng(0)
    for _ in range(20):
        _, rewards, _, _, infos = native.step(rng.uniform(-1, 1, (2, 8)))
        assert {k for k in infos if not k.startswith("_")} == set(step_info)
        assert all(infos[f"_{key}"].all() for key in step_info)
        for i in range(2):
            assert sum(infos[name][i] for name in REWARD_NAMES) == rewards[i]  # in order, exactly
            assert set(info_row(infos, i)) == set(step_info)
    assert np.all(infos["reward_gait"][1] != 0.0) and infos["reward_gait"][0] == 0.0


# --- Gymnasium's vector env conventions -------------------------------------------------------


def test_make_vec_gives_the_native_env_and_it_keeps_gymnasiums_vector_conventions():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. make_vec's warning about missing autoreset metadata
        env = gym.make_vec("CPGQuad-v0", num_envs=3, vectorization_mode="vector_entry_point", gait="pace")
    assert isinstance(env, CPGQuadVectorEnv) and env.num_envs == 3 and env.max_episode_steps == 1000
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.spec.id == "CPGQuad-v0" and env.spec.kwargs["vectorization_mode"] == "vector_entry_point"
    assert env.single_observation_space == gym.make("CPGQuad-v0").observation_space
    assert env.observation_space == batch_space(env.single_observation_space, 3)
    assert env.action_space == batch_space(env.single_action_space, 3)

    obs, info = env.reset(seed=42)
    assert obs in env.observation_space and obs.dtype == np.float32 and isinstance(info, dict)
    assert env.np_random_seed == (42, 43, 44)
    env.action_space.seed(0)
    actions = env.action_space.sample()
    stepped = env.step(actions)
    assert stepped[0] in env.observation_space
    assert [(a.shape, a.dtype) for a in stepped[1:4]] == [
        ((3,), np.float64),
        ((3,), np.bool_),
        ((3,), np.bool_),
    ]
    stepped[0][:] = np.nan  # the returned arrays are the caller's own
    again = gym.make_vec("CPGQuad-v0", num_envs=3, vectorization_mode="vector_entry_point", gait="pace")
    assert data_equivalence(again.reset(seed=42), (obs, info), exact=True)  # same seed, same episode
    assert not np.array_equal(again.reset(seed=1)[0], obs)
    assert np.all(np.isfinite(env.step(actions)[0]))
    env.close()
    assert env.closed


def test_autoreset_modes_reset_when_gymnasium_says():
    for mode, reward_after_end in ((AutoresetMode.NEXT_STEP, 0.0), (AutoresetMode.SAME_STEP, None)):
        env = CPGQuadVectorEnv(2, time_limit_s=0.1, max_episode_steps=1000, autoreset_mode=mode.value)
        assert env.metadata["autoreset_mode"] == mode
        env.reset(seed=0)
        for _ in range(4):
            env.step(np.zeros((2, 8)))
        obs, rewards, _, truncated, info = env.step(np.zeros((2, 8)))  # the 5th step of 0.1 s
        assert truncated.all()
        if mode == AutoresetMode.SAME_STEP:  # reset at once: the step's own in final_*
            assert info["_final_obs"].all() and info["final_info"]["t_s"] == pytest.approx([0.1, 0.1])
            assert np.all(info["t_s"] == 0.0) and "reward_forward" not in info
            single = CPGQuadEnv(time_limit_s=0.1)
            single.reset(seed=0)
            for _ in range(5):
                single.step(np.zeros(8))
            assert np.array_equal(obs[0], single.reset()[0])  # the next episode, unseeded
        obs, rewards, terminated, truncated, info = env.step(np.zeros((2, 8)))
        if reward_after_end is not None:  # next step: the reset instead of a step
            assert (
                np.all(rewards == 0.0) and not (terminated | truncated).any() and np.all(info["t_s"] == 0.0)
            )
            assert "reward_forward" not in info
        else:
            assert np.all(info["t_s"] == pytest.approx(0.02))


def test_partial_reset_resets_only_the_masked_envs():
    env = CPGQuadVectorEnv(3, autoreset_mode=AutoresetMode.DISABLED)
    first, _ = env.reset(seed=[0, 1, 2])
    for _ in range(3):
        stepped, *_ = env.step(np.zeros((3, 8)))
    obs, info = env.reset(seed=[0, 1, 0], options={"reset_mask": np.array([True, True, False])})
    assert np.array_equal(obs[:2], first[:2]) and np.array_equal(obs[2], stepped[2])
    assert info["_t_s"].tolist() == [True, True, False]


# --- bad input ----------------------------------------------------------------------------------


def test_bad_input_gets_the_single_envs_errors_naming_the_env():
    env = CPGQuadVectorEnv(2)
    with pytest.raises(gym.error.ResetNeeded, match=r"before calling reset\(\)"):
        env.step(np.zeros((2, 8)))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"env 1: action must be finite, got \[nan, 0.0"):
        env.step(np.array([[0.0] * 8, [np.nan] + [0.0] * 7]))
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 8\), got \(8,\)"):
        env.step(np.zeros(8))
    with pytest.raises(ValueError, match=r"unknown reset options \['gaitt'\]; valid options are"):
        env.reset(options={"gaitt": "trot"})
    with pytest.raises(ValueError, match="does not run the reset option 'schedule'"):
        env.reset(options={"schedule": [{"time_s": 1.0, "gait": "pace"}]})
    with pytest.raises(
        ValueError, match=r"options\['reset_mask'\] must be a bool numpy array of shape \(2,\)"
    ):
        env.reset(options={"reset_mask": [True, False]})
    with pytest.raises(ValueError, match=r"unknown gait 'gallopp'"):
        gym.make_vec("CPGQuad-v0", num_envs=2, vectorization_mode="vector_entry_point", gait="gallopp")
    with pytest.raises(ValueError, match="the same action_mode: env 1 has 'direct', env 0 'residual'"):
        CPGQuadVectorEnv(configs=[{}, {"action_mode": "direct"}])
    with pytest.raises(ValueError, match=r"the same control_dt: env 1 has 0\.04, env 0 0\.02"):
        CPGQuadVectorEnv(configs=[{}, {"control_dt": 0.04}])
    with pytest.raises(
        ValueError, match=r"autoreset_mode must be one of \('NextStep', 'SameStep', 'Disabled'\)"
    ):
        CPGQuadVectorEnv(2, autoreset_mode="next")
    with pytest.raises(ValueError, match="num_envs=3 but configs has 2 entries"):
        CPGQuadVectorEnv(3, configs=[{}, {}])
    with pytest.raises(ValueError, match="renders nothing"):
        CPGQuadVectorEnv(1, render_mode="rgb_array")
    with pytest.raises(ValueError, match="TimeLimit changes step"):
        CPGQuadVectorEnv.from_envs([gym.make("CPGQuad-v0")])


def test_ended_envs_must_be_reset_before_they_step_again_when_autoreset_is_off():
    env = CPGQuadVectorEnv(2, time_limit_s=0.04, autoreset_mode=AutoresetMode.DISABLED)
    env.reset(seed=0)
    env.step(np.zeros((2, 8)))
    assert env.step(np.zeros((2, 8)))[3].all()
    with pytest.raises(RuntimeError, match=r"envs \[0, 1\] ended at the last step"):
        env.step(np.zeros((2, 8)))


# --- residual PPO on it -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "settings",
    [
        {},
        {"multi_gait": ("trot", "pace", "bound")},
        {"action_mode": "direct"},
        {"pushes": RANDOM_PUSHES, "body": RANDOM_BODY, "terrain": {"kind": "rough"}},  # robust training
    ],
)
def test_the_sb3_adapter_hands_ppo_what_dummy_vec_env_does(settings):
    env_cfg = EnvConfig(time_limit_s=1.0, n_envs=3, **settings)
    dummy = make_vec_env(dataclasses.replace(env_cfg, vec_env="dummy"), seed=3)
    native = make_vec_env(dataclasses.replace(env_cfg, vec_env="native"), seed=3)
    assert isinstance(native, NativeVecEnv) and native.env_is_wrapped(GaitSampler) == dummy.env_is_wrapped(
        GaitSampler
    )
    assert_bit_identical(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    episodes = 0
    for step in range(120):
        actions = rng.uniform(-1, 1, (3, native.action_space.shape[0])).astype(np.float32)
        (obs, rewards, dones, infos), expected = native.step(actions), dummy.step(actions)
        assert_bit_identical((obs, rewards, dones), expected[:3], f"step {step}")  # float32 rewards
        for i in np.flatnonzero(dones):
            episodes += 1
            mine, theirs = dict(infos[i]), dict(expected[3][i])
            assert mine.keys() == theirs.keys()
            assert mine["episode"].pop("t") >= 0 and theirs["episode"].pop("t") >= 0  # wall clocks
            assert_bit_identical(mine, theirs, f"step {step} env {i} info")
    assert episodes >= 6 and rewards.dtype == np.float32
    native.close()
    dummy.close()


def test_ppo_trains_checkpoints_resumes_and_reloads_on_the_native_vector_env(tmp_path):
    config = tiny_config(tmp_path, env={"vec_env": "native", "n_envs": 2}, train={"total_timesteps": 256})
    run = train(config, command="pytest native run")
    assert [steps for steps, _ in step_checkpoints(run)] == [128, 256]
    progress = (run / "progress.csv").read_text()
    assert "reward/gait" in progress.splitlines()[0] and len(progress.splitlines()) == 3
    assert all(p.strip() != "" for p in progress.splitlines()[-1].split(",")[:3])
    resumed = train(
        dataclasses.replace(config, train=dataclasses.replace(config.train, total_timesteps=384)), resume=run
    )
    agent = load_agent(resumed)
    assert agent.model.num_timesteps == 384
    obs, _ = agent.make_env().reset(seed=0)
    assert agent.predict(obs)[0].shape == (8,)


def test_dummy_and_native_train_the_same_policy_from_the_same_seed(tmp_path):
    models, logs = {}, {}
    for vec_env in ("dummy", "native"):
        config = tiny_config(
            tmp_path / vec_env,
            env={"vec_env": vec_env, "n_envs": 2, "time_limit_s": 1.0},  # episodes end within each rollout
            train={"total_timesteps": 256},
        )
        run = train(config, command="pytest")
        models[vec_env] = load_agent(run).model
        logs[vec_env] = [
            {k: v for k, v in row.items() if k not in ("wall_time_s", "env_steps_per_s")}
            for row in csv.DictReader((run / "progress.csv").open())
        ]
    dummy, native = (m.policy.state_dict() for m in models.values())
    assert all(torch.equal(dummy[k], native[k]) for k in dummy)
    assert logs["native"] == logs["dummy"] and int(logs["native"][-1]["episodes"]) >= 4  # every reward term


# --- the benchmark script -----------------------------------------------------------------------


def test_bench_script_times_every_vectoriser_and_trains_old_and_new_settings(load_script, tmp_path):
    bench = load_script("bench_vector_env")
    argv = [
        "--sizes", "1", "2", "--threads", "1", "--steps", "20", "--repeats", "1", "--async-max", "0",
        "--ppo", "--ppo-steps", "2048", "--checkpoint-every", "2048", "--eval-seeds", "1",
        "--eval-episode-s", "0.5", "--run-root", str(tmp_path), "--out", str(tmp_path / "bench.json"),
    ]  # fmt: skip
    figures = bench.main(argv)
    rows = {(r["vectoriser"], r["n_envs"], r["threads"]): r for r in figures["env"]}
    assert set(rows) == {
        ("native", 1, 1), ("physics alone", 1, 1), ("sync", 1, 1),
        ("native", 2, 1), ("physics alone", 2, 1), ("sync", 2, 1), ("single env", 1, 1),
        ("bare mj_step loop", 1, 1),
    }  # fmt: skip
    assert rows["single env", 1, 1]["vs_single_env"] == 1.0 and all(
        r["env_steps_per_s"] > 0 for r in rows.values()
    )
    old, new = figures["ppo"]
    assert (old["vec_env"], old["n_envs"], old["n_steps"]) == ("dummy", 4, 512)
    assert new["vec_env"] == bench.resolve_config(bench.DEFAULT_CONFIG, gait="trot").env.vec_env
    for result in (old, new):
        assert (
            result["curve"][0]["env_steps"] == 0
            and len(result["curve"]) >= 2
            and result["env_steps_per_s"] > 0
        )
        assert result["steps_to_target"] in (None, *(p["env_steps"] for p in result["curve"][1:]))
    assert (tmp_path / "bench.json").is_file()


def test_the_bench_ceiling_is_the_cores_share_of_the_physics_times_the_single_envs_overhead(
    load_script, capsys
):
    bench = load_script("bench_vector_env")
    rows = [
        {"vectoriser": name, "n_envs": n, "threads": t, "env_steps_per_s": sps}
        for name, n, t, sps in (
            ("physics alone", 16, 2, 18000.0), ("bare mj_step loop", 1, 1, 9000.0),
            ("single env", 1, 1, 6000.0), ("native", 16, 2, 12000.0),
        )
    ]  # fmt: skip
    bench.print_two_core_ceiling(rows)
    out = capsys.readouterr().out
    assert "physics alone runs 2.00x the bare loop" in out and "1.500x that bare loop" in out
    assert "at most 2.00 x 1.500 = 3.00x the single env, and reaches 2.00x (67% of the physics alone)" in out
