"""CPGQuadConfig's checks: every hostile setting is refused naming the value and the valid range,
through ``CPGQuadConfig`` and ``gym.make`` alike."""

import math

import gymnasium as gym
import numpy as np
import pytest

import cpg_env  # noqa: F401  (registers CPGQuad-v0)
from cpg_env.core.env_config import MAX_OFFSET_RAD, CPGQuadConfig, HealthLimits, RewardWeights
from cpg_env.core.robot import HIP_RANGE_RAD


@pytest.mark.parametrize("value", [1, 2, 3, 1.0, -0.1, math.inf])
def test_max_scale_frac_outside_zero_to_one_is_refused(value):
    with pytest.raises(ValueError, match=r"max_scale_frac must .*\[0, 1\)"):
        CPGQuadConfig(max_scale_frac=value)


def test_max_scale_frac_of_one_is_refused_by_gym_make_too():
    with pytest.raises(
        ValueError, match=r"max_scale_frac must lie in \[0, 1\), got 1\.0: at an action of -1"
    ):
        gym.make("CPGQuad-v0", max_scale_frac=1.0)


def test_max_scale_frac_just_below_one_keeps_every_scale_positive():
    env = gym.make("CPGQuad-v0", max_scale_frac=0.99).unwrapped
    env.reset(seed=0)
    _, scales = env.drive.residual(-np.ones(8))
    assert np.all(scales > 0)


def test_max_offset_rad_beyond_half_the_hip_range_is_refused():
    assert CPGQuadConfig(max_offset_rad=HIP_RANGE_RAD[1]).max_offset_rad == MAX_OFFSET_RAD
    with pytest.raises(
        ValueError, match=r"max_offset_rad must lie in \[0, 1\.5708\] rad \(half the hip range"
    ):
        CPGQuadConfig(max_offset_rad=10)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"target_speed": "fast"}, r"target_speed must be a finite speed in m/s or None, got str 'fast'"),
        ({"target_speed": True}, r"target_speed must be a finite speed in m/s or None, got bool True"),
        ({"frequency_hz": "2"}, r"frequency_hz must be a positive finite number, got str '2'"),
        ({"frequency_hz": True}, r"frequency_hz must be a positive finite number, got bool True"),
        ({"g": np.True_}, r"g must be a positive finite number, got bool np\.True_"),
        ({"g": 1e300}, r"g must be at most 1e\+06 1/s, got 1e\+300"),
        ({"r0": 1e300}, r"r0 must lie in \[0\.001, 1000\] \(R0_RANGE: the observation divides"),
        ({"r0": 1e-300}, r"r0 must lie in \[0\.001, 1000\]"),
        ({"r0": [1.0]}, r"r0 must be a positive finite number, got list \[1\.0\]"),
        ({"control_dt": None}, r"control_dt must be a positive finite number, got NoneType None"),
        ({"switch_ramp_cycles": "abc"}, r"switch_ramp_cycles must be a finite number >= 0, got str 'abc'"),
        ({"reset_noise_scale": 1j}, r"reset_noise_scale must be a finite number >= 0, got complex 1j"),
        ({"max_offset_rad": {"a": 1}}, r"max_offset_rad must be a finite angle in rad, got dict"),
        ({"time_limit_s": False}, r"time_limit_s must be a positive finite number, got bool False"),
        ({"terminate_when_unhealthy": "no"}, r"terminate_when_unhealthy must be True or False, got 'no'"),
        ({"terminate_when_unhealthy": 0}, r"terminate_when_unhealthy must be True or False, got 0"),
        (
            {"spine_target_rad": 1.0},
            r"spine_target_rad must lie in \[-0\.6, 0\.6\] rad \(the spine servo's range",
        ),
        ({"spine_target_rad": "0"}, r"spine_target_rad must be a finite angle in rad, got str '0'"),
        ({"xml_file": 3}, r"xml_file must be a path or a file name in cpg_env/assets/, got 3"),
        ({"control_dt": 2.0, "time_limit_s": 1.0}, r"control_dt=2\.0 s is longer than time_limit_s=1\.0 s"),
        ({"reward_weights": {"forward": True}}, r"RewardWeights\.forward must be a finite number, got True"),
        ({"health_limits": {"min_upright": 2.0}}, r"HealthLimits\.min_upright must lie in \[-1, 1\]"),
        (
            {"health_limits": {"min_body_height_m": "0.1"}},
            r"HealthLimits\.min_body_height_m must be a finite number",
        ),
    ],
)
def test_a_hostile_setting_is_refused_naming_it(settings, message):
    with pytest.raises(ValueError, match=message):
        CPGQuadConfig(**settings)


def test_numpy_numbers_are_taken_where_numbers_go():
    config = CPGQuadConfig(frequency_hz=np.float32(1.5), g=np.int64(4), target_speed=np.float64(0.3))
    assert (config.frequency_hz, config.g, config.target_speed) == (1.5, 4.0, 0.3)
    assert type(config.g) is float


def test_health_limits_and_weights_take_their_whole_valid_range():
    assert HealthLimits(min_upright=-1.0, min_body_height_m=-1.0).min_upright == -1.0
    assert RewardWeights(forward=-2.0).forward == -2.0  # a weight's sign is the user's choice
