"""The tuner's optimisers: each finds the peak of a quadratic and keeps to the unit cube."""

import numpy as np
import pytest

from cpg_env.tuning.optimisers import cma_es, differential_evolution, explore_then_refine


def peak(x: np.ndarray) -> np.ndarray:
    """A smooth test function over the unit cube with its maximum 0 at (0.3, 0.7, 0.5)."""
    return -np.sum((x - np.array([0.3, 0.7, 0.5])) ** 2, axis=1)


@pytest.mark.parametrize("optimiser", [cma_es, explore_then_refine, differential_evolution])
def test_optimisers_find_the_peak_of_a_quadratic(optimiser):
    points, scores = optimiser(peak, np.full(3, 0.9), 300, np.random.default_rng(0))
    assert len(scores) <= 300
    best = points[np.argmax(scores)]
    np.testing.assert_allclose(best, [0.3, 0.7, 0.5], atol=0.06)


def test_cma_es_stays_in_the_unit_cube_from_a_corner():
    points, _ = cma_es(lambda x: -np.sum(x, axis=1), np.zeros(4), 120, np.random.default_rng(1), sigma0=0.5)
    assert points.min() >= 0.0 and points.max() <= 1.0
