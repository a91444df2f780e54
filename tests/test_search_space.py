"""The tuner's search space: bad bounds and a start outside them raise, naming the value."""

import math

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
    ],
)
def test_bad_bounds_raise_naming_the_value(kwargs, named):
    with pytest.raises(ValueError, match=named):
        SearchSpace(**kwargs)


def test_start_outside_the_bounds_raises_naming_it():
    with pytest.raises(ValueError, match=r"front_scale_rad=1\.2"):
        SearchSpace().encode(HipMapping(front_scale_rad=1.2))
