"""Issue 10's agent side: the multi-gait policy's train/install/load path, the residual analysis,
the multi-gait and gait-weight summaries; shipped policies with a damaged or missing file."""

import math
import re
import shutil

import numpy as np
import pytest
from test_training import damage

from agents.analysis.gait_tradeoff import tradeoff_markdown, tradeoff_summary
from agents.analysis.multi_gait import PER_GAIT, multi_gait_markdown, multi_gait_summary
from agents.analysis.residual_analysis import (
    ConstantAction,
    PhaseSchedule,
    action_spread,
    observed_phase,
    phase_bin,
    phase_binned,
)
from agents.config import DEFAULT_CONFIG, resolve_config, with_overrides
from agents.pretrained import (
    MULTI_GAIT,
    PRETRAINED_DIR,
    PretrainedNotFoundError,
    install_pretrained,
    list_pretrained,
    load_pretrained,
    pretrained_agents,
)
from agents.residual_ppo import GaitSampler, ResidualPolicyAgent, train
from agents.runs import CheckpointReadError, find_checkpoint, load_agent, load_vec_normalize

TINY = {
    "env": {"n_envs": 1, "time_limit_s": 1.0, "multi_gait": ["trot", "pace", "bound"]},
    "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    "train": {
        "total_timesteps": 64,
        "checkpoint_every_steps": 64,
        "log_every_steps": 64,
        "progress_bar": False,
        "tensorboard": False,
    },
}


def test_a_shipped_policy_folder_is_one_checkpoint_that_loads_as_its_own_files():
    from stable_baselines3 import PPO

    folder = PRETRAINED_DIR / "trot"
    assert find_checkpoint(folder) == folder  # the shipped folder is itself the checkpoint
    shipped = load_pretrained("trot")
    by_path = load_agent(folder)
    by_hand = ResidualPolicyAgent(
        PPO.load(folder / "model.zip", device="cpu"),
        load_vec_normalize(folder / "vecnormalize.pkl"),
        shipped.config,
    )
    env = shipped.make_env()
    obs, _ = env.reset(seed=3)
    observations = [obs]
    for _ in range(30):
        obs, *_ = env.step(shipped.predict(obs)[0])
        observations.append(obs)
    observations = np.array(observations)
    expected = by_hand.predict(observations)[0]
    np.testing.assert_array_equal(shipped.predict(observations)[0], expected)
    np.testing.assert_array_equal(by_path.predict(observations)[0], expected)
    assert by_path.config == shipped.config and shipped.config.env.gait == "trot"


def test_a_tiny_multi_gait_run_trains_installs_and_reloads_through_load_pretrained(tmp_path):
    config = resolve_config(DEFAULT_CONFIG, overrides=TINY)
    config = with_overrides(config, {"train": {"run_root": str(tmp_path / "runs")}})
    run = train(config, command="pytest multi")
    dest = tmp_path / "pretrained"
    installed = install_pretrained(run, dest=dest)  # a multi-gait run installs as multi_gait
    assert installed == dest / MULTI_GAIT and list(list_pretrained(dest)) == [MULTI_GAIT]
    assert pretrained_agents(root=dest) == {}  # not a gait's own policy
    policy = load_pretrained(MULTI_GAIT, root=dest)
    assert policy.config.env.multi_gait == ("trot", "pace", "bound")
    assert policy.config.env.reward_weights.gait == config.env.reward_weights.gait
    env = policy.make_env()
    assert isinstance(env, GaitSampler)
    drawn = {env.reset(seed=s)[1]["gait"] for s in range(12)}
    assert drawn == {"trot", "pace", "bound"}
    fixed = policy.make_env(gait="pace")
    obs, info = fixed.reset(seed=0)
    assert info["gait"] == "pace"
    action, state = policy.predict(obs, deterministic=True)
    assert action.shape == (8,) and state is None and np.all(np.abs(action) <= 1)
    with pytest.raises(ValueError, match="trained on 'trot' alone"):
        single = with_overrides(config, {"env": {"multi_gait": []}, "train": {"exp_name": "single"}})
        install_pretrained(train(single, command="pytest single"), MULTI_GAIT, dest=dest)


def test_the_shipped_config_turns_the_gait_term_on_for_residual_runs_only():
    config = resolve_config(DEFAULT_CONFIG, gait="trot")
    assert config.env.reward_weights.gait > 0
    direct = resolve_config(DEFAULT_CONFIG, gait="trot", overrides={"env": {"action_mode": "direct"}})
    assert direct.env.reward_weights.gait == 0.0


def test_action_spread_credits_the_phase_with_a_phase_schedule_and_not_with_noise():
    rng = np.random.default_rng(0)
    phases = rng.uniform(0, 2 * math.pi, 4000)
    actions = np.zeros((4000, 8))
    actions[:, 0] = 0.5 * np.sin(phases)  # a pure phase schedule
    actions[:, 1] = rng.normal(0.2, 0.3, 4000)  # noise that has nothing to do with the phase
    spread = action_spread(phases, actions, n_bins=20)
    assert spread[0].phase_r2 > 0.98
    assert abs(spread[1].phase_r2) < 0.02 and spread[1].mean == pytest.approx(0.2, abs=0.02)
    assert math.isnan(spread[2].phase_r2) and spread[2].std == 0.0  # never varies
    table = phase_binned(phases, actions, 20)
    assert table.shape == (20, 8)
    assert table[5, 0] == pytest.approx(0.5 * np.sin(2 * math.pi * 5.5 / 20), abs=0.03)


def test_the_replay_agents_send_the_constant_and_the_observed_phase_bin():
    obs = np.zeros(54)
    obs[32], obs[33] = math.cos(2.0), math.sin(2.0)
    assert observed_phase(obs) == pytest.approx(2.0)
    assert phase_bin(2.0, 20) == 6 and phase_bin(2 * math.pi - 1e-12, 20) == 19
    table = np.arange(20 * 8, dtype=float).reshape(20, 8)
    np.testing.assert_array_equal(PhaseSchedule(table).predict(obs)[0], table[6])
    np.testing.assert_array_equal(
        ConstantAction(np.full(8, 0.3)).predict(obs)[0], np.full(8, 0.3, np.float32)
    )


def _row(agent, gait, speed, entrained=1.0, fell=False, duty=0.6, score=0.95):
    row = {"agent": agent, "gait": gait, "mean_speed_m_s": speed, "fell": float(fell), "entrained": entrained}
    return row | {f"duty_{leg}": duty for leg in ("LF", "LH", "RH", "RF")} | {"footfall_score": score}


def test_multi_gait_verdicts_need_the_gait_kept_wherever_the_per_gait_policy_keeps_it():
    rows = []
    for _ in range(5):
        rows += [_row(MULTI_GAIT, "trot", 0.95), _row(PER_GAIT, "trot", 1.0), _row("cpg", "trot", 0.8)]
        # pace: per-gait keeps it, multi-gait does not (and is slower)
        rows += [
            _row(MULTI_GAIT, "pace", 0.5, entrained=0.0),
            _row(PER_GAIT, "pace", 0.8),
            _row("cpg", "pace", 0.6),
        ]
        # bound: no per-gait policy kept it, so the multi-gait one is not judged on it
        rows += [_row(MULTI_GAIT, "bound", 0.7, entrained=0.0), _row(PER_GAIT, "bound", 0.7, entrained=0.0)]
    summary = multi_gait_summary(rows, ["trot", "pace", "bound"])
    by_gait = {s["gait"]: s for s in summary}
    assert by_gait["trot"]["entrained_where_per_gait_is"] is True and by_gait["trot"]["within_tolerance"]
    assert by_gait["pace"]["entrained_where_per_gait_is"] is False and not by_gait["pace"]["within_tolerance"]
    assert by_gait["bound"]["entrained_where_per_gait_is"] is None and by_gait["bound"]["speed_ratio"] == 1.0
    text = multi_gait_markdown(summary)
    assert "1/2 gaits (missed: pace): not met" in text
    assert "on 2 gaits (trot, bound; target ≥ 6): not met" in text


def test_tradeoff_summary_orders_by_weight_and_counts_the_kept_episodes():
    rows = []
    for weight, speed, entrained in ((1.0, 1.0, 1.0), (0.0, 1.2, 0.0), (math.nan, 0.8, 1.0)):
        run = "cpg" if math.isnan(weight) else f"w{weight}"
        for _ in range(4):
            rows.append(
                _row("x", "pace", speed, entrained)
                | {"gait_weight": weight, "run": run, "max_abs_lag_error_cycles": 0.05}
            )
    summary = tradeoff_summary(rows)
    assert [s["run"] for s in summary] == ["cpg", "w0.0", "w1.0"]
    assert [s["kept"] for s in summary] == [4, 0, 4]
    text = tradeoff_markdown(summary)
    assert "| 0 | 1.200 ± 0.000 | +50.0 % | 0/4 | 0/4 |" in text


def test_the_multi_gait_layer_puts_many_gaits_into_every_rollout():
    shipped = DEFAULT_CONFIG
    multi = resolve_config(shipped, overrides={"env": {"multi_gait": ["trot", "pace"]}})
    single = resolve_config(shipped, gait="trot")
    assert (multi.env.n_envs, multi.ppo.n_steps) == (16, 128)
    # the same 2048 steps per rollout as one gait's (32 native envs of 64 steps since the vector env;
    # the multi-gait policy was trained with 16 x 128, four times the episodes of the 4 x 512 then)
    assert multi.env.n_envs * multi.ppo.n_steps == single.env.n_envs * single.ppo.n_steps
    assert (single.env.n_envs, single.ppo.n_steps) == (32, 64)


class _ConstantTeacher:
    """A stand-in per-gait policy: one fixed action whatever it sees."""

    def __init__(self, value: float) -> None:
        self.value = value

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full(8, self.value, np.float32), state


def test_distillation_learns_each_gaits_teacher_and_installs_as_multi_gait(tmp_path):
    from agents.distill import DISTILL_FILE, DistillSettings, distill

    overrides = {
        "env": {"multi_gait": ["trot", "pace"], "n_envs": 1, "time_limit_s": 1.0},
        "ppo": {"n_steps": 64, "batch_size": 64},
        "train": {"exp_name": "distilled", "run_root": str(tmp_path / "runs")},
    }
    config = resolve_config(DEFAULT_CONFIG, overrides=overrides)
    teachers = {"trot": _ConstantTeacher(0.3), "pace": None}  # None: the zero residual
    settings = DistillSettings(rounds=2, episodes_per_gait=1, episode_s=1.0, epochs=60, learning_rate=3e-3)
    with pytest.raises(ValueError, match=r"no teacher for \['pace'\]"):
        distill(config, {"trot": teachers["trot"]}, settings, log=lambda _: None)
    run = distill(config, teachers, settings, command="pytest distill", log=lambda _: None)
    # 2 gaits x 1 episode x 50 steps a round, aggregated over the rounds
    log = (run / DISTILL_FILE).read_text()
    assert "round 1/2: 100 samples" in log and "round 2/2: 200 samples" in log
    installed = install_pretrained(run, dest=tmp_path / "pretrained")
    student = load_pretrained(MULTI_GAIT, root=tmp_path / "pretrained")
    assert installed.name == MULTI_GAIT and student.config.env.multi_gait == ("trot", "pace")
    # on each gait it acts as that gait's teacher, told apart by the gait encoding alone
    for gait, want in (("trot", 0.3), ("pace", 0.0)):
        obs, _ = student.make_env(gait=gait).reset(seed=9)
        action, _ = student.predict(obs, deterministic=True)
        np.testing.assert_allclose(action, want, atol=0.05)


def test_a_shipped_policy_pickles_and_acts_the_same_so_a_pool_or_ray_can_run_it():
    import pickle

    agent = load_pretrained("trot")
    observations = np.random.default_rng(0).normal(size=(7, 54)).astype(np.float32)
    copy = pickle.loads(pickle.dumps(agent))
    np.testing.assert_array_equal(copy.predict(observations)[0], agent.predict(observations)[0])
    assert copy.obs_normalizer.training is False and copy.config == agent.config


def test_a_policy_on_a_per_leg_set_pins_every_legs_offset_and_scale():
    # the shipped canter policy was trained on the per-leg canter; its config must carry the trims,
    # or a later re-tuning (or a front/hind-only loader) would change the gait under the policy
    pinned = load_pretrained("canter").config.env.mapping
    assert pinned.per_leg and pinned.diagonal_scale_frac == 0.1392
    env = load_pretrained("canter").make_env()
    _, info = env.reset(seed=0)
    assert env.unwrapped.mapping == pinned and info["mapping"]["diagonal_offset_rad"] == 0.037


def _damaged_copy(tmp_path, name: str):
    """A copy of the shipped trot policy under ``tmp_path/pretrained/`` with ``name`` damaged (:func:`damage`)."""
    return damage(shutil.copytree(PRETRAINED_DIR / "trot", tmp_path / "pretrained" / "trot"), name)


@pytest.mark.parametrize("name", ["model.zip", "vecnormalize.pkl"])
def test_a_shipped_policy_with_a_damaged_file_is_an_error_naming_it(tmp_path, name):
    damaged = _damaged_copy(tmp_path, name)
    with pytest.raises(CheckpointReadError, match=rf"cannot load {re.escape(str(damaged))}: \w+"):
        load_pretrained("trot", root=tmp_path / "pretrained")


@pytest.mark.parametrize("name", ["model.zip", "vecnormalize.pkl"])
def test_evaluate_names_the_damaged_file_of_the_policy_it_was_given(tmp_path, capsys, load_script, name):
    damaged = _damaged_copy(tmp_path, name)
    argv = [
        str(damaged.parent),
        "--seeds",
        "1",
        "--episode-s",
        "1",
        "--no-plots",
        "--out",
        str(tmp_path / "out"),
    ]
    assert load_script("evaluate").main(argv) == 2
    assert f"error: cannot load {damaged}: " in capsys.readouterr().err


def test_a_shipped_policy_folder_without_its_statistics_says_which_file_is_missing_where(tmp_path):
    folder = shutil.copytree(PRETRAINED_DIR / "trot", tmp_path / "pretrained" / "trot")
    (folder / "vecnormalize.pkl").unlink()
    with pytest.raises(
        PretrainedNotFoundError,
        match=rf"the pretrained policy folder {re.escape(str(folder))} has no vecnormalize.pkl; "
        r"complete gaits in .*: none\. Reinstall it",
    ):
        load_pretrained("trot", root=tmp_path / "pretrained")
    with pytest.raises(
        PretrainedNotFoundError, match=r"no flat pretrained policy for gait 'pace' .* available gaits: none"
    ):
        load_pretrained("pace", root=tmp_path / "pretrained")
