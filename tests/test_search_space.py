"""The tuner's search space: bad bounds and a start outside them raise, naming the value."""

import math

import numpy as np
import pytest

from cpg_env.mapping import HipMapping
from cpg_env.search_space import SearchSpace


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
