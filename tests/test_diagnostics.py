"""Body diagnostics: each measurement reads what it claims on cases with a known answer."""

import math

import numpy as np
import pytest

from cpg_env.core.mapping import HipMapping
from cpg_env.core.robot import KNEE_STIFFNESS_NM_PER_RAD
from cpg_env.lab.diagnostics import _air_runs, _lag_s, diagnosis_row, gait_body, stance


def test_servo_lag_of_a_delayed_sine_is_its_delay():
    t = np.arange(0.0, 5.0, 0.02)
    target = np.sin(2 * np.pi * 1.5 * t)
    actual = np.sin(2 * np.pi * 1.5 * (t - 0.06))
    assert _lag_s(target, actual, 0.02) == pytest.approx(0.06)
    assert _lag_s(target, target, 0.02) == 0.0


def test_air_runs_are_the_whole_swings_between_two_stances():
    down = np.array([1, 1, 0, 0, 0, 1, 1, 0, 1, 0, 0], dtype=bool)
    # the last run is cut by the episode's end: not a whole swing
    assert _air_runs(down) == [(2, 5), (7, 8)]
    assert _air_runs(np.zeros(5, bool)) == []


def test_standing_load_split_and_spring_mass_frequency_follow_the_model():
    upright = stance(HipMapping(0.0, 0.0, 0.0, 0.0))
    # hips at 0: the centre of mass sits a little ahead of the middle between the feet
    assert 0.45 < upright.front_load_fraction < 0.65
    front_hz, hind_hz = upright.vertical_frequency_hz
    # two knees of 25 N m/rad on a ~9 cm lever carry about 5 kg: a few hertz
    assert 3.0 < front_hz < 8.0 and 3.0 < hind_hz < 8.0
    # hind hips swung forward bring the hind feet under the centre of mass: more load on them
    forward_hind = stance(HipMapping(0.0, 0.0, 0.5, 0.0))
    assert forward_hind.front_load_fraction < upright.front_load_fraction - 0.05
    assert KNEE_STIFFNESS_NM_PER_RAD == 25.0  # the figure the bounds above assume


def test_a_trot_episode_gives_per_leg_figures_and_a_row():
    body = gait_body("trot", HipMapping(0.0, 0.45, 0.5, 0.2), 1.5, episode_s=4.0)
    assert body.swing_clearance_m.shape == (4,) and body.hip_lag_cycles.shape == (4,)
    assert np.all((body.hip_lag_cycles > 0.0) & (body.hip_lag_cycles < 0.25))
    assert np.all(np.isfinite(body.swing_clearance_m)) and np.all(body.swing_clearance_m > 0.0)
    assert 0.0 < body.front_load_fraction < 1.0
    row = diagnosis_row(body, stance(HipMapping(0.0, 0.45, 0.5, 0.2)))
    assert row["gait"] == "trot" and len(row["hip_lag_cycles"].split()) == 4
    assert math.isfinite(row["spring_mass_hind_hz"])
