"""Tests for cpg_env.lab.metrics on synthetic contact sequences whose answers are known exactly."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from cpg_env.lab.metrics import (
    LEGS,
    EpisodeTrace,
    FootfallFidelity,
    cost_of_transport,
    duty_factors,
    episode_metrics,
    footfall_fidelity,
    format_summary,
    froude_number,
    heading_change_turns,
    phase_errors,
    stride_frequency_hz,
    summarize,
    touchdown_times,
)

DT_S = 1e-3
GRAVITY_M_S2 = 9.81

GAITS: dict[str, tuple[float, float, float, float]] = {
    "trot": (0.0, 0.5, 0.0, 0.5),
    "pace": (0.0, 0.0, 0.5, 0.5),
    "bound": (0.0, 0.5, 0.5, 0.0),
    "transverse_gallop": (0.0, 0.5, 0.6, 0.1),
    "rotary_gallop": (0.0, 0.4, 0.5, 0.9),
    "walk": (0.0, 0.75, 0.25, 0.5),
}


def gait_contacts(
    t_s: np.ndarray,
    frequency_hz: float,
    phases: tuple[float, ...] | np.ndarray,
    duties: tuple[float, ...] | np.ndarray | float,
) -> np.ndarray:
    """Leg i is down while ((t f - phase_i) mod 1) < duty_i, so it lands at phase_i."""
    phases = np.asarray(phases, dtype=float)
    duties = np.broadcast_to(np.asarray(duties, dtype=float), (4,))
    cycle = np.mod(t_s[:, None] * frequency_hz - phases[None, :], 1.0)
    return cycle < duties[None, :]


def oscillator_phase(t_s: np.ndarray, frequency_hz: float, t0_s: float = 0.0) -> np.ndarray:
    """The LF oscillator's phase, wrapped to (-pi, pi] as the env reports it, on the cycle
    (t - t0) f: the cycle gait_contacts builds its contacts on (for t0 = 0), so LF lands at 0."""
    return np.angle(np.exp(2j * np.pi * frequency_hz * (np.asarray(t_s) - t0_s)))


def circular_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| on the unit circle, in cycles."""
    d = np.mod(np.asarray(a) - np.asarray(b), 1.0)
    return np.minimum(d, 1.0 - d)


def make_trace(
    t_s: np.ndarray,
    contacts: np.ndarray,
    *,
    frequency_hz: float = 1.7,
    speed_m_s: float = 0.5,
    power_w: float = 10.0,
    fell: bool = False,
) -> EpisodeTrace:
    """A trace moving forward at constant speed with constant power and a level torso, its
    oscillator running at frequency_hz (the frequency the contacts were built at)."""
    n = t_s.shape[0]
    return EpisodeTrace(
        t_s=t_s,
        x_m=speed_m_s * (t_s - t_s[0]),
        y_m=np.zeros(n),
        power_w=np.full(n, power_w),
        contacts=contacts,
        roll_rad=np.zeros(n),
        pitch_rad=np.zeros(n),
        oscillator_phase_rad=oscillator_phase(t_s, frequency_hz),
        fell=fell,
    )


# --- touchdowns, duty, stride ----------------------------------------------------------------


def test_touchdown_times_are_false_to_true_transitions_only():
    t = np.arange(8) * 0.1
    contacts = np.zeros((8, 4), dtype=bool)
    contacts[:3, 0] = True  # down from the start: landing time unknown, not a touchdown
    contacts[5:, 0] = True
    contacts[2:4, 1] = True
    contacts[6, 1] = True
    contacts[:, 2] = True  # always down
    got = touchdown_times(t, contacts)
    np.testing.assert_allclose(got[0], [0.5])
    np.testing.assert_allclose(got[1], [0.2, 0.6])
    assert got[2].size == 0
    assert got[3].size == 0


def test_duty_factors_recovered_for_different_duty_per_leg():
    t = np.arange(0.0, 10.0, DT_S)
    duties = np.array([0.6, 0.45, 0.75, 0.3])
    contacts = gait_contacts(t, 1.7, GAITS["walk"], duties)
    np.testing.assert_allclose(duty_factors(contacts), duties, atol=0.01)


def test_stride_frequency_recovered_with_1ms_sampling():
    t = np.arange(0.0, 10.0, DT_S)
    contacts = gait_contacts(t, 1.7, GAITS["trot"], 0.6)
    assert stride_frequency_hz(t, contacts) == pytest.approx(1.7, rel=1e-3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stride_frequency_recovered_for_random_gaits(seed):
    rng = np.random.default_rng(seed)
    frequency_hz = rng.uniform(0.8, 3.0)
    phases = np.concatenate([[0.0], rng.uniform(0.0, 1.0, 3)])
    duties = rng.uniform(0.3, 0.8, 4)
    t = np.arange(rng.uniform(0.0, 1.0), 12.0, DT_S)
    contacts = gait_contacts(t, frequency_hz, phases, duties)
    assert stride_frequency_hz(t, contacts) == pytest.approx(frequency_hz, rel=1e-3)


def test_stride_frequency_is_nan_when_no_leg_steps_twice():
    t = np.arange(0.0, 1.0, DT_S)
    contacts = np.zeros((t.size, 4), dtype=bool)
    contacts[500:, :] = True  # every leg lands once
    assert math.isnan(stride_frequency_hz(t, contacts))


# --- footfall lags on the oscillator's cycle ----------------------------------------------------

ONE_SAMPLE_CYCLES = 1.7 * DT_S
"""One 1 ms sample at 1.7 Hz, in cycles: how late a touchdown can be stamped."""


@pytest.mark.parametrize(
    ("gait", "frequency_hz", "duty"),
    [(gait, 1.7, 0.4 if "gallop" in gait else 0.65) for gait in GAITS] + [("walk", 1.5, 0.75)],
)
def test_footfall_lags_recover_gait_table(gait, frequency_hz, duty):
    target = np.array(GAITS[gait])
    # Start off a cycle boundary so the first LF touchdown is not the first sample.
    t = np.arange(0.37, 8.0, DT_S)
    contacts = gait_contacts(t, frequency_hz, target, duty)
    fid = footfall_fidelity(t, contacts, oscillator_phase(t, frequency_hz), target)
    assert fid.lag[0] == 0.0
    assert np.all((fid.lag >= 0.0) & (fid.lag < 1.0))
    assert np.max(circular_distance(fid.lag, target)) < 0.01
    assert np.max(np.abs(fid.lag_error)) < 0.01
    # LF lands at the oscillator's phase 0, so touchdown phases on its cycle are the table too.
    assert np.max(circular_distance(fid.touchdown_phase, target)) <= frequency_hz * DT_S
    np.testing.assert_allclose(fid.touchdowns_per_cycle, 1.0, atol=1.0 / fid.cycles)
    assert fid.entrained


def contacts_from_touchdowns(t_s: np.ndarray, touchdowns_s: list[np.ndarray], stance_s: float) -> np.ndarray:
    """Each leg is down for stance_s after each of its touchdowns."""
    contacts = np.zeros((t_s.size, len(touchdowns_s)), dtype=bool)
    for leg, times in enumerate(touchdowns_s):
        for t0 in times:
            contacts[(t_s >= t0) & (t_s < t0 + stance_s), leg] = True
    return contacts


def test_lag_jittering_across_zero_averages_on_the_circle():
    # RH lands a few ms either side of LF, so its per-stride lags are near 0.003 or near 0.997.
    # A linear mean of those would sit near 0.5; the circular mean must stay near 0.
    rng = np.random.default_rng(11)
    period_s = 0.5
    lf = 0.2 + period_s * np.arange(16)
    jitter = rng.choice([-1.0, 1.0], lf.size) * rng.uniform(0.001, 0.004, lf.size)
    touchdowns = [lf, lf + 0.5 * period_s, lf + jitter, lf + 0.25 * period_s]
    t = np.arange(0.0, lf[-1] + period_s, DT_S)
    contacts = contacts_from_touchdowns(t, touchdowns, 0.3 * period_s)
    table = [0.0, 0.5, 0.0, 0.25]
    fid = footfall_fidelity(t, contacts, oscillator_phase(t, 1.0 / period_s, t0_s=0.2), table)
    assert circular_distance(fid.lag[2], 0.0) < 0.01
    assert circular_distance(fid.touchdown_phase[2], 0.0) < 0.01
    assert np.max(circular_distance(fid.lag, table)) < 0.01
    assert abs(fid.lag_error[2]) < 0.01
    assert fid.entrained


def test_rotary_gallop_rf_at_0p9_is_a_small_error_against_0p1_target_wrapped():
    t = np.arange(0.0, 8.0, DT_S)
    contacts = gait_contacts(t, 2.3, GAITS["rotary_gallop"], 0.4)
    table = [0.0, 0.4, 0.5, 0.1]
    fid = footfall_fidelity(t, contacts, oscillator_phase(t, 2.3), table)
    assert fid.lag[3] == pytest.approx(0.9, abs=0.01)
    # Against a table that puts RF at 0.1 the error is 0.2 cycle early, not 0.8 late.
    assert fid.lag_error[3] == pytest.approx(-0.2, abs=0.01)
    assert phase_errors(fid.lag, table)[3] == pytest.approx(-0.2, abs=0.01)
    # 0.2 cycle off the table is too far to be entrained; the other legs are on it.
    np.testing.assert_array_equal(fid.leg_entrained, [True, True, True, False])


@pytest.mark.parametrize("stuck_down", [False, True])
def test_leg_that_never_touches_down_counts_half_a_cycle_in_phase_error(stuck_down):
    target = np.array(GAITS["trot"])
    t = np.arange(0.0, 6.0, DT_S)
    contacts = gait_contacts(t, 1.7, target, 0.6)
    contacts[:, 3] = stuck_down  # RF held in the air, or planted throughout
    trace = make_trace(t, contacts)
    m = episode_metrics(trace, target_phases=target, mass_kg=10.0, leg_length_m=0.3)
    assert math.isnan(m["lag_RF"])
    assert math.isnan(m["lag_error_RF"])
    assert math.isnan(m["max_abs_lag_error_cycles"])
    assert m["touchdowns_per_cycle_RF"] == 0.0
    assert np.max(circular_distance([m[f"lag_{leg}"] for leg in LEGS[:3]], target[:3])) < 0.01
    assert m["entrained"] == 0.0
    assert m["legs_entrained"] == 3.0
    # LH and RH are on the table; RF's unknown lag counts as the worst, 0.5 cycle.
    assert m["phase_error_cycles"] == pytest.approx(0.5 / 3, abs=0.01)
    assert m["phase_error_cycles"] >= 0.5 / 3
    # So an offset on RF in the target changes nothing.
    shifted = target.copy()
    shifted[3] += 0.1
    m_shifted = episode_metrics(trace, target_phases=shifted, mass_kg=10.0, leg_length_m=0.3)
    assert m_shifted["phase_error_cycles"] == pytest.approx(m["phase_error_cycles"])


def test_all_lags_nan_and_phase_error_half_a_cycle_when_lf_never_touches_down():
    t = np.arange(0.0, 4.0, DT_S)
    contacts = gait_contacts(t, 1.7, GAITS["trot"], 0.6)
    contacts[:, 0] = False
    m = episode_metrics(make_trace(t, contacts), target_phases=GAITS["trot"], mass_kg=10.0, leg_length_m=0.3)
    for leg in LEGS:
        assert math.isnan(m[f"lag_{leg}"])
        assert math.isnan(m[f"lag_error_{leg}"])
    assert m["entrained"] == 0.0
    assert m["phase_error_cycles"] == 0.5


# --- phase errors ------------------------------------------------------------------------------


def test_phase_error_sign_is_measured_minus_target_wrapped():
    # Positive means the leg lands later than the table asks.
    assert phase_errors([0, 0.6, 0, 0], [0, 0.5, 0, 0])[1] == pytest.approx(0.1)
    assert phase_errors([0, 0.4, 0, 0], [0, 0.5, 0, 0])[1] == pytest.approx(-0.1)
    # Across the wrap: 0.95 is 0.1 *before* 0.05, and 0.05 is 0.1 after 0.95.
    assert phase_errors([0, 0.95, 0, 0], [0, 0.05, 0, 0])[1] == pytest.approx(-0.1)
    assert phase_errors([0, 0.05, 0, 0], [0, 0.95, 0, 0])[1] == pytest.approx(0.1)


def test_phase_error_across_wrap_is_short_way_round():
    errors = phase_errors([0.0, 0.9, 0.1, 0.5], [0.0, 0.1, 0.9, 0.5])
    np.testing.assert_allclose(errors, [0.0, -0.2, 0.2, 0.0], atol=1e-12)


def test_phase_error_range_is_half_open():
    errors = phase_errors([0.0, 0.75, 0.25, 0.0], [0.0, 0.25, 0.75, 0.0])
    np.testing.assert_allclose(errors[1:3], [-0.5, -0.5])
    assert np.all((errors >= -0.5) & (errors < 0.5))


def test_phase_errors_accept_gait_table_mappings():
    target = dict(zip(LEGS, GAITS["trot"], strict=True))
    errors = phase_errors(np.array([0.0, 0.52, 0.98, 0.5]), target)
    np.testing.assert_allclose(errors, [0.0, 0.02, -0.02, 0.0], atol=1e-12)


# --- energetics --------------------------------------------------------------------------------


def test_cost_of_transport_known_value():
    # Constant 10 W for 10 s is 100 J.
    assert cost_of_transport(100.0, 10.0, 5.0) == pytest.approx(100.0 / (10.0 * 9.81 * 5.0))


@pytest.mark.parametrize("distance_m", [0.0, -1.0])
def test_cost_of_transport_is_inf_without_forward_progress(distance_m):
    assert cost_of_transport(100.0, 10.0, distance_m) == math.inf


def test_froude_number_known_value():
    assert froude_number(1.5, 0.3) == pytest.approx(1.5**2 / (9.81 * 0.3))
    assert froude_number(-1.5, 0.3) == pytest.approx(froude_number(1.5, 0.3))


# --- episode metrics ---------------------------------------------------------------------------


def test_heading_change_counts_whole_turns_through_the_wrap():
    t = np.linspace(0.0, 20.0, 20001)
    # 2.5 turns to the right, recorded wrapped into (-pi, pi] as the robot reports it
    yaw = np.angle(np.exp(-1j * 2 * np.pi * 2.5 * t / 20.0))
    assert heading_change_turns(yaw) == pytest.approx(-2.5, abs=1e-6)
    assert heading_change_turns(0.1 * np.sin(t)) == pytest.approx(0.1 * np.sin(20.0) / (2 * np.pi))
    assert math.isnan(heading_change_turns(None))


def test_episode_metrics_on_synthetic_trace():
    speed_m_s, amp_roll_rad, amp_pitch_rad, wobble_hz = 0.5, 0.08, 0.05, 2.0
    t = np.arange(0, 10001) * DT_S  # 0 .. 10 s inclusive: a whole number of wobble periods
    contacts = gait_contacts(t, 1.7, GAITS["trot"], 0.6)
    trace = EpisodeTrace(
        t_s=t,
        x_m=speed_m_s * t,
        y_m=0.02 * t,
        power_w=np.full(t.size, 10.0),
        contacts=contacts,
        roll_rad=amp_roll_rad * np.sin(2 * np.pi * wobble_hz * t),
        pitch_rad=amp_pitch_rad * np.cos(2 * np.pi * wobble_hz * t),
        oscillator_phase_rad=oscillator_phase(t, 1.7),
        fell=False,
    )
    kwargs = dict(target_phases=dict(zip(LEGS, GAITS["trot"], strict=True)), mass_kg=10.0, leg_length_m=0.3)
    m = episode_metrics(trace, **kwargs)
    expected_keys = {
        "duration_s", "fell", "distance_m", "mean_speed_m_s", "cost_of_transport", "energy_j",
        *FootfallFidelity.row_keys(), "stride_frequency_hz", "phase_error_cycles", "roll_rms_rad",
        "pitch_rms_rad", "froude_number", "lateral_drift_m", "heading_change_turns",
    }  # fmt: skip
    assert set(m) == expected_keys
    assert math.isnan(m["heading_change_turns"])  # no heading recorded
    assert not any(key.startswith("phase_") and key != "phase_error_cycles" for key in m)
    assert all(isinstance(v, float) for v in m.values())
    assert m["duration_s"] == pytest.approx(10.0)
    assert m["fell"] == 0.0
    assert m["distance_m"] == pytest.approx(5.0)
    assert m["mean_speed_m_s"] == pytest.approx(speed_m_s)
    assert m["energy_j"] == pytest.approx(100.0)
    assert m["cost_of_transport"] == pytest.approx(100.0 / (10.0 * 9.81 * 5.0))
    # The trot follows its oscillator: entrained, each foot once a cycle at the table's lag.
    assert m["cycles"] == pytest.approx(1.7 * 10.0)
    assert m["entrained"] == 1.0
    assert m["legs_entrained"] == 4.0
    for leg, phase in zip(LEGS, GAITS["trot"], strict=True):
        assert m[f"duty_{leg}"] == pytest.approx(0.6, abs=0.01)
        assert m[f"touchdowns_per_cycle_{leg}"] == pytest.approx(1.0, abs=1.0 / m["cycles"])
        assert m[f"locking_{leg}"] > 0.99
        assert m[f"clean_cycles_{leg}"] == 1.0
        assert m[f"lag_{leg}"] == pytest.approx(phase, abs=ONE_SAMPLE_CYCLES)
        assert abs(m[f"lag_error_{leg}"]) <= ONE_SAMPLE_CYCLES
        assert circular_distance(m[f"touchdown_phase_{leg}"], phase) <= ONE_SAMPLE_CYCLES
    assert m["lag_LF"] == 0.0
    assert m["max_abs_lag_error_cycles"] <= ONE_SAMPLE_CYCLES
    assert m["stride_frequency_hz"] == pytest.approx(1.7, rel=1e-3)
    assert m["phase_error_cycles"] < 0.01
    # The oscillator's phase may be passed wrapped or not.
    unwrapped = EpisodeTrace(**{**trace.__dict__, "oscillator_phase_rad": 2 * np.pi * 1.7 * t})
    assert episode_metrics(unwrapped, **kwargs) == pytest.approx(m, nan_ok=True)
    assert m["roll_rms_rad"] == pytest.approx(amp_roll_rad / math.sqrt(2), rel=1e-3)
    assert m["pitch_rms_rad"] == pytest.approx(amp_pitch_rad / math.sqrt(2), rel=1e-3)
    assert m["froude_number"] == pytest.approx(speed_m_s**2 / (9.81 * 0.3))
    assert m["lateral_drift_m"] == pytest.approx(0.2)


def test_episode_metrics_energy_integrates_varying_power_by_trapezoid():
    t = np.arange(0, 1001) * DT_S
    contacts = gait_contacts(t, 1.7, GAITS["trot"], 0.6)
    trace = make_trace(t, contacts)
    trace = EpisodeTrace(**{**trace.__dict__, "power_w": 20.0 * t})  # ramp: 0.5 * 20 * 1^2
    m = episode_metrics(trace, target_phases=GAITS["trot"], mass_kg=10.0, leg_length_m=0.3)
    assert m["energy_j"] == pytest.approx(10.0)


def test_episode_metrics_reports_fall():
    t = np.arange(0.0, 2.0, DT_S)
    trace = make_trace(t, gait_contacts(t, 1.7, GAITS["trot"], 0.6), fell=True)
    m = episode_metrics(trace, target_phases=GAITS["trot"], mass_kg=10.0, leg_length_m=0.3)
    assert m["fell"] == 1.0


def test_warmup_hides_startup_transient_from_gait_stats_only():
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 8.0, DT_S)
    contacts = gait_contacts(t, 1.7, GAITS["bound"], 0.5)
    startup = t < 2.0
    contacts[startup] = rng.random((int(startup.sum()), 4)) < 0.8  # flailing while settling
    trace = make_trace(t, contacts, speed_m_s=0.4)
    kwargs = dict(target_phases=GAITS["bound"], mass_kg=12.0, leg_length_m=0.25)

    settled = episode_metrics(trace, warmup_s=2.0, **kwargs)
    raw = episode_metrics(trace, **kwargs)

    # Flailing lands each foot many times a cycle: without a warm-up it spoils the verdict.
    assert raw["entrained"] == 0.0
    assert raw["touchdowns_per_cycle_LF"] > 1.1
    assert settled["entrained"] == 1.0
    assert settled["cycles"] == pytest.approx(1.7 * (t[-1] - 2.0), abs=ONE_SAMPLE_CYCLES)
    for leg, phase in zip(LEGS, GAITS["bound"], strict=True):
        assert settled[f"duty_{leg}"] == pytest.approx(0.5, abs=0.01)
        assert settled[f"lag_{leg}"] == pytest.approx(phase, abs=ONE_SAMPLE_CYCLES)
    assert settled["stride_frequency_hz"] == pytest.approx(1.7, rel=1e-3)
    assert settled["phase_error_cycles"] < 0.01
    assert raw["duty_LF"] > 0.55  # the transient would have biased duty upwards
    # Speed and distance always use the whole episode.
    for key in ("distance_m", "mean_speed_m_s", "energy_j", "duration_s"):
        assert settled[key] == raw[key]
    assert settled["mean_speed_m_s"] == pytest.approx(0.4)


def test_warmup_longer_than_episode_gives_nan_gait_stats():
    t = np.arange(0.0, 1.0, DT_S)
    trace = make_trace(t, gait_contacts(t, 1.7, GAITS["trot"], 0.6), fell=True)
    m = episode_metrics(trace, target_phases=GAITS["trot"], mass_kg=10.0, leg_length_m=0.3, warmup_s=2.0)
    assert set(FootfallFidelity.row_keys()) <= set(m)
    for key in FootfallFidelity.row_keys():
        if key not in ("entrained", "legs_entrained"):
            assert math.isnan(m[key]), key
    assert m["entrained"] == 0.0 and m["legs_entrained"] == 0.0  # nothing scored is not entrained
    assert math.isnan(m["duty_LF"])
    assert math.isnan(m["stride_frequency_hz"])
    assert math.isnan(m["phase_error_cycles"])
    assert m["distance_m"] == pytest.approx(0.5 * t[-1])
    assert m["fell"] == 1.0


# --- bad input ---------------------------------------------------------------------------------


def test_contacts_with_wrong_shape_are_rejected():
    t = np.arange(100) * DT_S
    with pytest.raises(ValueError, match=r"contacts has shape \(100, 3\), expected \(100, 4\)"):
        touchdown_times(t, np.zeros((100, 3), dtype=bool))
    with pytest.raises(ValueError, match=r"contacts has shape \(99, 4\), expected \(100, 4\)"):
        stride_frequency_hz(t, np.zeros((99, 4), dtype=bool))
    with pytest.raises(ValueError, match=r"contacts has shape \(100,\)"):
        duty_factors(np.zeros(100, dtype=bool))


def test_non_binary_contacts_are_rejected():
    with pytest.raises(ValueError, match="contacts must be bool"):
        duty_factors(np.full((10, 4), 3.5))


def test_non_monotonic_time_is_rejected():
    t = np.array([0.0, 0.1, 0.2, 0.15, 0.3])
    with pytest.raises(ValueError, match=r"strictly increasing.*t_s\[2\]=0.2 and t_s\[3\]=0.15"):
        touchdown_times(t, np.zeros((5, 4), dtype=bool))


@pytest.mark.parametrize("mass_kg", [-1.0, 0.0, math.nan])
def test_non_positive_mass_is_rejected(mass_kg):
    with pytest.raises(ValueError, match=rf"mass_kg must be a finite number > 0, got {mass_kg}"):
        cost_of_transport(100.0, mass_kg, 5.0)


def test_bad_leg_length_and_energy_are_rejected():
    with pytest.raises(ValueError, match="leg_length_m must be a finite number > 0, got 0"):
        froude_number(1.0, 0.0)
    with pytest.raises(ValueError, match="energy_j must be a finite number >= 0, got -3"):
        cost_of_transport(-3.0, 10.0, 5.0)


def test_target_table_missing_a_leg_is_rejected():
    t = np.arange(0.0, 2.0, DT_S)
    trace = make_trace(t, gait_contacts(t, 1.7, GAITS["trot"], 0.6))
    with pytest.raises(ValueError, match=r"target_phases .*missing \['RF'\]"):
        episode_metrics(trace, target_phases={"LF": 0, "LH": 0.5, "RH": 0}, mass_kg=10.0, leg_length_m=0.3)
    with pytest.raises(ValueError, match=r"unknown \['XX'\]"):
        phase_errors(GAITS["trot"], {"LF": 0, "LH": 0.5, "RH": 0, "RF": 0.5, "XX": 0.1})
    with pytest.raises(ValueError, match=r"target has shape \(3,\), expected \(4,\)"):
        phase_errors(GAITS["trot"], [0.0, 0.5, 0.0])


def test_negative_warmup_and_mass_in_episode_metrics_are_rejected():
    t = np.arange(0.0, 2.0, DT_S)
    trace = make_trace(t, gait_contacts(t, 1.7, GAITS["trot"], 0.6))
    with pytest.raises(ValueError, match="warmup_s must be a finite number >= 0, got -1"):
        episode_metrics(trace, target_phases=GAITS["trot"], mass_kg=10.0, leg_length_m=0.3, warmup_s=-1)
    with pytest.raises(ValueError, match="mass_kg must be a finite number > 0, got -2"):
        episode_metrics(trace, target_phases=GAITS["trot"], mass_kg=-2, leg_length_m=0.3)


def test_episode_trace_rejects_mismatched_field_shapes():
    t = np.arange(0.0, 1.0, DT_S)
    good = make_trace(t, gait_contacts(t, 1.7, GAITS["trot"], 0.6)).__dict__
    with pytest.raises(ValueError, match=r"EpisodeTrace\.x_m has shape \(999,\), expected \(1000,\)"):
        EpisodeTrace(**{**good, "x_m": np.zeros(999)})
    with pytest.raises(ValueError, match=r"EpisodeTrace\.yaw_rad has shape \(999,\), expected \(1000,\)"):
        EpisodeTrace(**{**good, "yaw_rad": np.zeros(999)})
    assert EpisodeTrace(**{**good, "yaw_rad": [0.0] * 1000}).yaw_rad.dtype == float  # coerced like the rest
    with pytest.raises(ValueError, match=r"contacts has shape \(1000, 2\), expected \(1000, 4\)"):
        EpisodeTrace(**{**good, "contacts": np.zeros((1000, 2), dtype=bool)})
    with pytest.raises(ValueError, match=r"EpisodeTrace\.fell must be a bool"):
        EpisodeTrace(**{**good, "fell": "no"})


@pytest.mark.parametrize("shape", [(999,), (1000, 1), (1000, 4), ()])
def test_episode_trace_rejects_oscillator_phase_of_wrong_shape(shape):
    t = np.arange(0.0, 1.0, DT_S)
    good = make_trace(t, gait_contacts(t, 1.7, GAITS["trot"], 0.6)).__dict__
    expected = re.escape(f"EpisodeTrace.oscillator_phase_rad has shape {shape}, expected (1000,)")
    with pytest.raises(ValueError, match=expected):
        EpisodeTrace(**{**good, "oscillator_phase_rad": np.zeros(shape)})


def test_episode_trace_is_frozen():
    t = np.arange(0.0, 1.0, DT_S)
    trace = make_trace(t, gait_contacts(t, 1.7, GAITS["trot"], 0.6))
    with pytest.raises(AttributeError):
        trace.fell = True  # type: ignore[misc]


# --- summaries ---------------------------------------------------------------------------------


def test_summarize_gives_mean_and_std_over_episodes():
    rng = np.random.default_rng(3)
    speeds = rng.uniform(0.3, 0.6, 5)
    rows = [{"mean_speed_m_s": float(s), "fell": float(i % 2)} for i, s in enumerate(speeds)]
    summary = summarize(rows)
    assert summary["mean_speed_m_s"] == pytest.approx((np.mean(speeds), np.std(speeds)))
    assert summary["fell"] == pytest.approx((0.4, np.std([0, 1, 0, 1, 0])))
    assert list(summary) == ["mean_speed_m_s", "fell"]


def test_summarize_ignores_nan_and_reports_all_nan_as_nan():
    rows = [
        {"phase_error_cycles": 0.1, "stride_frequency_hz": math.nan},
        {"phase_error_cycles": math.nan, "stride_frequency_hz": math.nan},
        {"phase_error_cycles": 0.3, "stride_frequency_hz": math.nan},
    ]
    summary = summarize(rows)
    assert summary["phase_error_cycles"] == pytest.approx((0.2, 0.1))
    mean, std = summary["stride_frequency_hz"]
    assert math.isnan(mean) and math.isnan(std)


def test_summarize_rejects_no_rows():
    with pytest.raises(ValueError, match="rows is empty"):
        summarize([])


def test_format_summary_writes_mean_plus_minus_std():
    summary = {"phase_error_cycles": (0.41234, 0.03149), "mean_speed_m_s": (0.5, 0.0)}
    text = format_summary(summary)
    assert text.splitlines() == [
        "phase_error_cycles  0.412 ± 0.031",
        "mean_speed_m_s      0.500 ± 0.000",
    ]
    assert format_summary(summary, keys=["mean_speed_m_s"]) == "mean_speed_m_s  0.500 ± 0.000"
    with pytest.raises(ValueError, match=r"keys \['speed'\] are not in the summary"):
        format_summary(summary, keys=["speed"])
