"""Rhythm generators: the CPG's optional lag ramp at a gait switch, and its bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from cpg_env.cpg import CPG, SINE_ALIGNED_PHASE_RAD
from cpg_env.env import CPGQuadEnv
from cpg_env.gaits import resolve_gait
from cpg_env.generators import CPGGenerator, make_generator

CONTROL_DT_S, SUBSTEPS = 0.02, 10


def run(generator: CPGGenerator, n_steps: int) -> np.ndarray:
    """Leg outputs of n control steps, stacked (n * SUBSTEPS, 4)."""
    return np.concatenate([generator.advance(CONTROL_DT_S, SUBSTEPS) for _ in range(n_steps)])


def test_ramp_moves_the_lags_linearly_then_lands_exactly_on_the_new_gait():
    generator = CPGGenerator("walk_lateral", 2.0, g=5.0, r0=1.0, switch_ramp_cycles=1.0)  # 0.5 s
    generator.reset("walk_lateral", 2.0)
    start, target = resolve_gait("walk_lateral").chain_lags, resolve_gait("trot").chain_lags
    generator.switch("trot")
    lags = []
    for _ in range(25):
        generator.advance(CONTROL_DT_S, SUBSTEPS)
        lags.append(generator.network.params.chain_lags)
    expected = [
        tuple((1 - s) * a + s * b for a, b in zip(start, target, strict=True)) for s in np.arange(1, 26) / 25
    ]
    np.testing.assert_allclose(lags, expected, atol=1e-12)
    assert generator.gait == resolve_gait("trot")  # the table itself once the ramp is over
    assert generator.gait.name == "trot"


def test_ramp_never_crosses_the_full_cycle_lag():
    # theta23 goes 0.5 -> 0.1 (trot -> transverse gallop); walk_diagonal -> canter moves a lag
    # from 0.75 to 0.3: linear within [0, 1), never through the singular lag of one cycle
    generator = CPGGenerator("walk_diagonal", 1.0, g=5.0, r0=1.0, switch_ramp_cycles=2.0)
    generator.reset("walk_diagonal", 1.0)
    generator.switch("canter")
    for _ in range(100):
        generator.advance(CONTROL_DT_S, SUBSTEPS)
        assert all(0.0 <= lag < 1.0 for lag in generator.network.params.chain_lags)


def test_ramped_switch_keeps_legs_near_their_amplitude_unlike_the_seeds_step_switch():
    peaks = {}
    for ramp in (0.0, 2.0):
        generator = CPGGenerator("walk_lateral", 1.85, g=5.0, r0=1.0, switch_ramp_cycles=ramp)
        generator.reset("walk_lateral", 1.85)
        run(generator, 50)
        generator.switch("trot")
        peaks[ramp] = np.abs(run(generator, 150)).max()
    # the seed's chains overshoot while they settle on the new lags (RF to 4.75 r0 here);
    # ramped over two cycles, the worst leg stays within 1.34 r0
    assert peaks[0.0] > 4.0
    assert peaks[2.0] < 1.4


def test_ramp_restarts_from_where_an_unfinished_ramp_got_to():
    generator = CPGGenerator("trot", 1.0, g=5.0, r0=1.0, switch_ramp_cycles=1.0)
    generator.reset("trot", 1.0)
    generator.switch("pace")
    run(generator, 25)  # half way
    halfway = generator.network.params.chain_lags
    generator.switch("bound")
    generator.advance(CONTROL_DT_S, SUBSTEPS)
    target = resolve_gait("bound").chain_lags
    np.testing.assert_allclose(
        generator.network.params.chain_lags,
        [a + (b - a) / 50 for a, b in zip(halfway, target, strict=True)],
        atol=1e-12,
    )


def test_zero_ramp_is_the_seeds_switch_bit_for_bit():
    # the seed's switch: the bare network, its lags set at once
    network = CPG("trot", frequency_hz=1.5, g=5.0, r0=1.0)
    network.reset("settled", phase_rad=SINE_ALIGNED_PHASE_RAD)
    for _ in range(10):
        network.advance(CONTROL_DT_S, SUBSTEPS)
    network.set_gait("pace")
    seed = np.concatenate([network.advance(CONTROL_DT_S, SUBSTEPS) for _ in range(30)])
    outputs = {}
    for ramp in (0.0, 0.5):
        generator = CPGGenerator("trot", 1.5, g=5.0, r0=1.0, switch_ramp_cycles=ramp)
        generator.reset("trot", 1.5)
        run(generator, 10)
        generator.switch("pace")
        outputs[ramp] = run(generator, 30)
    np.testing.assert_array_equal(outputs[0.0], seed)
    assert np.abs(outputs[0.5] - seed).max() > 0.01  # a ramp does change the switch


def test_bad_ramp_values_raise_naming_the_value():
    with pytest.raises(ValueError, match=r"switch_ramp_cycles must be a finite number >= 0, got -1"):
        CPGGenerator("trot", 1.0, g=5.0, r0=1.0, switch_ramp_cycles=-1)
    with pytest.raises(ValueError, match=r"switch_ramp_cycles.*nan"):
        CPGQuadEnv(switch_ramp_cycles=float("nan"))
    with pytest.raises(ValueError, match=r"switch_ramp_cycles=2\.0 needs generator='cpg'"):
        make_generator("sine", "trot", 1.0, 5.0, 1.0, switch_ramp_cycles=2.0)
