"""The tuner's search space: bad bounds and a start outside them raise, naming the value."""

import math

import numpy as np
import pytest

from cpg_env.core.mapping import HipMapping
from cpg_env.tuning.search_space import SearchSpace


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"offset_rad": (0.5, -0.5)}, "offset_rad"),
        ({"scale_rad": (0.0, 3.0)}, "scale_rad"),
        ({"scale_rad": (-0.2, 1.0)}, "scale_rad"),
        ({"frequency_hz": (1.0, math.nan)}, "frequency_hz"),
        ({"frequency_hz": "fast"}, "fast"),
        ({"fixed_frequency_hz": -1.0}, "-1.0"),
        ({"left_right_rad": (0.2, 0.1)}, "left_right_rad"),
        ({"fixed_left_right_rad": math.inf}, "inf"),
        ({"diagonal_rad": (0.1, -0.1)}, "diagonal_rad"),
        ({"scale_trim_frac": (-1.0, 0.5)}, "scale_trim_frac"),
        (
            {"frequency_hz": (1.0, 20.0)},
            r"frequency_hz bounds \(1\.0, 20\.0\) must lie within \[0\.001, 10\.0\]",
        ),
        ({"fixed_frequency_hz": 12.0}, r"fixed_frequency_hz must be at most 10 Hz, got 12\.0"),
        (
            {"offset_rad": (True, 0.5)},
            r"offset_rad bounds must be two numbers \(low, high\), got \(True, 0\.5\)",
        ),
        ({"fixed_per_leg": (True, 0.0, 0.0)}, r"fixed_per_leg must be three finite numbers"),
        (
            {"fixed_left_right_rad": "0.1"},
            r"fixed_left_right_rad must be a finite number within .*got '0\.1'",
        ),
    ],
)
def test_bad_bounds_raise_naming_the_value(kwargs, named):
    with pytest.raises(ValueError, match=named):
        SearchSpace(**kwargs)


def test_start_outside_the_bounds_raises_naming_it():
    with pytest.raises(ValueError, match=r"front_scale_rad=1\.2"):
        SearchSpace().encode(HipMapping(front_scale_rad=1.2))


def test_the_steering_trim_is_searched_only_when_asked_and_otherwise_held_fixed():
    plain, steered = SearchSpace(), SearchSpace(tune_left_right=True, left_right_rad=(-0.2, 0.2))
    assert "left_right_offset_rad" not in plain.names
    assert steered.names[-1] == "left_right_offset_rad"
    start = HipMapping(0.1, 0.5, -0.2, 0.4, 0.0, left_right_offset_rad=-0.1)
    # searched: it travels through the cube and back
    mapping, _ = steered.decode(steered.encode(start))
    assert mapping == start
    # not searched: a start with another trim would be dropped silently, so it is refused
    with pytest.raises(ValueError, match=r"left_right_offset_rad=-0\.1.*fixed trim 0\.0"):
        plain.encode(start)
    fixed = SearchSpace(fixed_left_right_rad=-0.1)
    mapping, _ = fixed.decode(np.full(len(fixed.names), 0.5))
    assert mapping.left_right_offset_rad == -0.1
    assert fixed.clip(HipMapping(left_right_offset_rad=0.3)).left_right_offset_rad == -0.1


def test_the_per_leg_trims_are_searched_together_and_otherwise_held_at_zero():
    plain, per_leg = SearchSpace(tune_frequency=True), SearchSpace(tune_per_leg=True, tune_frequency=True)
    assert plain.names == (
        "front_offset_rad",
        "front_scale_rad",
        "hind_offset_rad",
        "hind_scale_rad",
        "hind_delay_cycles",
        "frequency_hz",
    )
    # the steering trim comes with them: with it, every leg has its own offset and scale
    assert per_leg.names[5:] == (
        "left_right_offset_rad",
        "left_right_scale_frac",
        "diagonal_offset_rad",
        "diagonal_scale_frac",
        "frequency_hz",
    )
    start = HipMapping(0.1, 0.5, -0.2, 0.4, 0.0, -0.05, 0.3, 0.1, -0.2)
    mapping, frequency = per_leg.decode(per_leg.encode(start, 2.0))
    assert mapping == start and frequency == 2.0
    # not searched, a start's diagonal trim would be dropped silently: refused, naming it
    with pytest.raises(ValueError, match=r"diagonal_offset_rad=0\.1.*tune_per_leg"):
        plain.encode(HipMapping(diagonal_offset_rad=0.1))
    mapping, _ = plain.decode(np.full(len(plain.names), 0.5))
    assert not mapping.per_leg
    assert not plain.clip(HipMapping(diagonal_scale_frac=0.4)).per_leg
    # searched, each trim is held within its own bounds
    assert per_leg.clip(HipMapping(diagonal_scale_frac=0.9)).diagonal_scale_frac == 0.6
    assert per_leg.clip(HipMapping(diagonal_offset_rad=-0.5)).diagonal_offset_rad == -0.3
