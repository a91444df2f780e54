"""Recovery after kicks (cpg_env/lab/recovery.py): the kicks go through the env's pushes, and each is
scored by the cycles until the footfalls are entrained again, by kick_recoveries' rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpg_env.core.feedback import TouchdownFeedbackSettings
from cpg_env.core.gaits import LEGS, resolve_gait
from cpg_env.core.perturbations import Kick
from cpg_env.lab.recovery import (
    RECOVERY_WINDOW_CYCLES,
    kick_recoveries,
    kick_schedule,
    recovery_episode,
    recovery_markdown,
    recovery_rows,
    recovery_summary,
)
from cpg_env.lab.rollout import RolloutExtras
from cpg_env.lab.trace import EpisodeTrace

DT_S, HZ, DUTY = 0.02, 1.0, 0.6


def synthetic_trot(
    end_s: float, *, fell: bool = False, off_from_s: float = math.inf, back_at_s: float = math.inf
) -> tuple[EpisodeTrace, RolloutExtras]:
    """A 1 Hz trot whose feet land on the table, except from ``off_from_s`` to ``back_at_s``, when
    all four land together (a pronk: the wrong footfalls for a trot)."""
    t = DT_S * np.arange(round(end_s / DT_S) + 1)
    cycle = HZ * t
    table = resolve_gait("trot").as_dict()
    lags = np.array([table[leg] for leg in LEGS])
    off = (t >= off_from_s) & (t < back_at_s)
    lags_now = np.where(off[:, None], 0.0, lags[None, :])
    contacts = ((cycle[:, None] - lags_now) % 1.0) < DUTY
    zeros = np.zeros_like(t)
    trace = EpisodeTrace(
        t_s=t, x_m=zeros, y_m=zeros, power_w=zeros, roll_rad=zeros, pitch_rad=zeros, fell=fell,
        contacts=contacts, oscillator_phase_rad=2 * np.pi * cycle,
    )  # fmt: skip
    extras = RolloutExtras(
        hip_targets_rad=np.zeros((t.size, 4)), x_velocity_m_s=zeros, gait_per_sample=("trot",) * t.size,
        episode_reward=0.0, gait="trot", gait_table=table, gait_min_duty=0.0, frequency_hz=HZ,
        generator="cpg", termination_reason="fell" if fell else None, control_dt_s=DT_S,
    )  # fmt: skip
    return trace, extras


# --- kick_recoveries: the rules, on synthetic feet -------------------------------------------------


def test_feet_that_never_left_the_table_are_entrained_at_once_after_every_kick():
    trace, extras = synthetic_trot(12.0)
    assert kick_recoveries(trace, extras, [2.0, 5.0, 8.0], 3.0, 12.0) == [0.0, 0.0, 0.0]


def test_cycles_count_until_a_whole_window_after_the_kick_is_entrained_again():
    # wrong footfalls for half a cycle after the kick at 5 s: the window of RECOVERY_WINDOW_CYCLES
    # from the kick holds them, the one a cycle later is clear (and ends at the next kick)
    trace, extras = synthetic_trot(12.0, off_from_s=5.0, back_at_s=5.5)
    assert RECOVERY_WINDOW_CYCLES == 2
    assert kick_recoveries(trace, extras, [2.0, 5.0, 8.0], 3.0, 12.0) == [0.0, 1.0, 0.0]


def test_feet_that_never_find_the_table_again_before_the_next_kick_are_nan():
    trace, extras = synthetic_trot(12.0, off_from_s=5.0, back_at_s=8.0)
    result = kick_recoveries(trace, extras, [2.0, 5.0, 8.0], 3.0, 12.0)
    assert result[0] == 0.0 and math.isnan(result[1]) and result[2] == 0.0


def test_a_fall_before_the_next_kick_is_nan_and_kicks_after_the_fall_are_not_scored():
    trace, extras = synthetic_trot(9.0, fell=True)  # entrained to the end, but it fell at 9 s
    result = kick_recoveries(trace, extras, [2.0, 5.0, 8.0, 11.0], 3.0, 14.0)
    assert len(result) == 3 and result[:2] == [0.0, 0.0] and math.isnan(result[2])


def test_kicks_without_a_full_interval_after_them_end_the_count():
    trace, extras = synthetic_trot(10.0)
    assert kick_recoveries(trace, extras, [2.0, 5.0, 8.5], 3.0, 10.0) == [0.0, 0.0]  # 1.5 s left
    assert kick_recoveries(trace, extras, [2.0, 3.0, 6.0], 3.0, 10.0) == []  # the next 1 s after


@pytest.mark.parametrize(
    ("times", "every_s", "episode_s", "match"),
    [
        ([2.0], 0.0, 10.0, r"every_s must be a finite time > 0 in s, got 0.0"),
        ([2.0], 3.0, math.nan, r"episode_s must be a finite time > 0 in s, got nan"),
        ([5.0, 2.0], 3.0, 10.0, r"kick_times_s must be .* increasing, got \[5.0, 2.0\]"),
        ([-1.0], 3.0, 10.0, r"kick_times_s must be finite times >= 0 in s, .* got \[-1.0\]"),
    ],
)
def test_bad_kick_times_or_intervals_are_refused_naming_them(times, every_s, episode_s, match):
    trace, extras = synthetic_trot(10.0)
    with pytest.raises(ValueError, match=match):
        kick_recoveries(trace, extras, times, every_s, episode_s)


def test_an_episode_without_an_oscillator_phase_is_refused():
    trace, extras = synthetic_trot(10.0)
    direct = EpisodeTrace(**(vars(trace) | {"oscillator_phase_rad": np.full(trace.t_s.size, np.nan)}))
    direct_extras = RolloutExtras(**(vars(extras) | {"generator": None}))
    with pytest.raises(ValueError, match=r"counts CPG cycles, .*\(generator=None: direct mode runs none\)"):
        kick_recoveries(direct, direct_extras, [2.0], 3.0, 10.0)


# --- the schedule ----------------------------------------------------------------------------------


def test_kick_schedule_alternates_sideways_and_draws_random_directions_from_the_generator():
    sideways = kick_schedule(1.0, 20.0)
    assert all(isinstance(k, Kick) for k in sideways)  # the env's own kicks
    assert [k.time_s for k in sideways] == pytest.approx([4.0, 7.0, 10.0, 13.0, 16.0])
    assert [k.dv_xy_m_s[1] for k in sideways] == pytest.approx([1.0, -1.0, 1.0, -1.0, 1.0])
    assert [k.time_s for k in kick_schedule(0.5, 8.0, first_s=2.0, every_s=3.0)] == [2.0, 5.0]
    a = kick_schedule(0.5, 20.0, "random", np.random.default_rng(1))
    b = kick_schedule(0.5, 20.0, "random", np.random.default_rng(1))
    c = kick_schedule(0.5, 20.0, "random", np.random.default_rng(2))
    assert a == b and a != c
    assert all(math.hypot(*k.dv_xy_m_s) == pytest.approx(0.5) for k in a)
    with pytest.raises(ValueError, match="direction='random' needs rng"):
        kick_schedule(0.5, 20.0, "random")
    with pytest.raises(ValueError, match=r"direction must be one of \('sideways', 'random'\), got 'up'"):
        kick_schedule(0.5, 20.0, "up")
    with pytest.raises(ValueError, match="size_m_s must be a finite speed >= 0"):
        kick_schedule(-1.0, 20.0)
    with pytest.raises(ValueError, match="every_s must be a finite time > 0 in s, got 0"):
        kick_schedule(0.5, 20.0, every_s=0)


# --- kicked episodes, through the env's pushes ----------------------------------------------------


def test_kicks_change_the_torso_velocity_by_the_asked_amount():
    result = recovery_episode("trot", "cpg", (Kick(0.5, (0.0, 0.8)),), 0, 1.0, every_s=0.5)
    y = result.trace.y_m
    # the sideways velocity jumps by about the kick over the step it is given at (0.5 s)
    k = round(0.5 / 0.02)
    before, after = (y[k] - y[k - 1]) / 0.02, (y[k + 2] - y[k + 1]) / 0.02
    assert after - before == pytest.approx(0.8, abs=0.25)
    assert len(result.kicks) == 1 and result.kicks[0]["time_s"] == 0.5


def test_a_kick_the_open_loop_cannot_take_is_a_fall_soon_after_it():
    result = recovery_episode("trot", "cpg", kick_schedule(1.5, 8.0), 0, 8.0)
    assert result.fell and 4.0 < result.fell_at_s < 5.0
    assert len(result.kicks) == 1 and math.isnan(result.kicks[0]["cycles_to_entrain"])


def test_kicks_of_size_zero_leave_the_episode_unkicked_and_are_scored_as_the_control():
    control = recovery_episode("trot", "cpg", kick_schedule(0.0, 10.0), 0, 10.0)
    unkicked = recovery_episode("trot", "cpg", (), 0, 10.0)
    np.testing.assert_array_equal(control.hip_targets_rad, unkicked.hip_targets_rad)
    np.testing.assert_array_equal(control.trace.contacts, unkicked.trace.contacts)
    assert not control.fell and math.isnan(control.fell_at_s)
    assert [k["time_s"] for k in control.kicks] == [4.0, 7.0]
    assert [k["cycles_to_entrain"] for k in control.kicks] == [0.0, 0.0]
    assert unkicked.kicks == []


def test_the_summary_counts_kicks_recovered_and_falls_per_gait_generator_and_size():
    rows = recovery_rows(["trot"], ["cpg"], [0.0, 1.5], [0], duration_s=8.0)
    assert [(r["kick_m_s"], r["kick"]) for r in rows] == [(0.0, 0), (1.5, 0)]
    table = recovery_markdown(recovery_summary(rows))
    assert "| trot | 0.0 | cpg | 1 | 0.0 | 1.00 |" in table  # the control: entrained at once
    assert "| trot | 1.5 | cpg | 1 | inf | 0.00 |" in table  # fell before the next kick
    lines = table.splitlines()
    assert "| 0/1 | – |" in lines[2] and "| 1/1 | 4." in lines[3]


def test_a_small_kick_leaves_the_trot_entrained_and_a_large_one_throws_its_feet_out():
    small = recovery_episode("trot", "sine", (Kick(4.0, (0.0, 0.3)),), 0, 8.0).kicks[0]
    assert small["entrained_before"]
    assert small["cycles_to_entrain"] == 0.0 and small["front_off"] == small["hind_off"] == 0.0
    big = recovery_episode("trot", "sine", (Kick(4.0, (0.0, 1.0)),), 0, 8.0).kicks[0]
    assert big["entrained_before"]
    # not entrained again in the 4 s left, and both pairs of feet off for the 3 cycles after
    assert math.isnan(big["cycles_to_entrain"]) and big["front_off"] == big["hind_off"] == 1.0


def test_feedback_settings_for_an_open_loop_generator_are_refused():
    with pytest.raises(
        ValueError, match="feedback settings need generator='cpg_feedback', got generator='cpg'"
    ):
        recovery_episode("trot", "cpg", (), 0, 1.0, feedback=TouchdownFeedbackSettings())


def test_kicks_are_checked_as_the_envs_pushes_setting_checks_them():
    with pytest.raises(ValueError, match=r"PushSettings.kicks times must increase, got 2.0 after 5.0"):
        recovery_episode("trot", "cpg", [Kick(5.0, (0.0, 1.0)), Kick(2.0, (0.0, 1.0))], 0, 1.0)
    as_mapping = recovery_episode(
        "trot", "cpg", [{"time_s": 0.5, "dv_xy_m_s": [0, 0.8]}], 0, 1.0, every_s=0.5
    )
    as_kick = recovery_episode("trot", "cpg", [Kick(0.5, (0.0, 0.8))], 0, 1.0, every_s=0.5)
    np.testing.assert_array_equal(as_mapping.trace.y_m, as_kick.trace.y_m)
    assert as_mapping.kicks[0]["dv_y_m_s"] == 0.8


def test_env_kwargs_that_would_override_the_kicks_or_the_episode_are_refused():
    with pytest.raises(ValueError, match=r"env_kwargs must not set \['pushes', 'time_limit_s'\]"):
        recovery_episode("trot", "cpg", (), 0, 1.0, env_kwargs={"pushes": None, "time_limit_s": 5.0})


# --- the script ------------------------------------------------------------------------------------


def test_measure_recovery_script_writes_the_table_and_one_csv_row_per_kick(tmp_path, load_script, capsys):
    main = load_script("measure_recovery").main
    argv = ["--gaits", "trot", "--generators", "sine", "cpg_feedback", "--kicks", "0", "0.5", "--seeds", "1"]
    assert main([*argv, "--episode-s", "10", "--out", str(tmp_path)]) == 0
    rows = (tmp_path / "recovery.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2 * 2  # header, then kicks at 4 s and 7 s per size and generator
    table = (tmp_path / "recovery.md").read_text()
    assert table.strip() == capsys.readouterr().out.strip()
    for size in ("0.0", "0.5"):
        assert f"| trot | {size} | sine | 2 |" in table and f"| trot | {size} | cpg_feedback | 2 |" in table


def test_measure_recovery_script_takes_the_kick_timing(tmp_path, load_script):
    main = load_script("measure_recovery").main
    argv = ["--gaits", "pronk", "--generators", "cpg", "--kicks", "0", "--seeds", "1", "--episode-s", "8"]
    assert main([*argv, "--first-kick-s", "1", "--every-s", "2", "--out", str(tmp_path)]) == 0
    rows = (tmp_path / "recovery.csv").read_text().splitlines()
    assert len(rows) == 1 + 3  # kicks at 1, 3 and 5 s (7 s would have 1 s left)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--every-s", "0"], "--every-s 0 (must be > 0)"),
        (["--kicks", "0.5", "-1"], "--kicks -1 (must be >= 0)"),
        (["--first-kick-s", "-2"], "--first-kick-s -2 (must be >= 0)"),
        (["--gaits", "gallop"], "unknown gait 'gallop'"),
    ],
)
def test_measure_recovery_script_refuses_bad_flags_naming_them(load_script, capsys, argv, message):
    with pytest.raises(SystemExit):
        load_script("measure_recovery").parse_args(argv)
    assert message in capsys.readouterr().err
