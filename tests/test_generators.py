"""Rhythm generators: the CPG's optional lag ramp at a gait switch, and its bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpg_env.core.cpg import CPG, SINE_ALIGNED_PHASE_RAD, settled_state
from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.gaits import Gait, resolve_gait
from cpg_env.core.generators import PHASE_RESET_GAIN, CPGGenerator, make_generator
from cpg_env.core.mapping import load_mapping_table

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
    # the seed's chains overshoot while they settle on the new lags (RF to 4.75 r0 here); the
    # ramp carries the network across the limit cycles it passes, so no leg leaves its r0
    assert peaks[0.0] > 4.0
    assert peaks[2.0] <= 1.0 + 1e-9


def commanded(name: str) -> tuple[Gait, float]:
    """A gait as the env commands it (less its tuned hind delay), and its tuned frequency."""
    mapping, frequency = load_mapping_table().settings_for(resolve_gait(name))
    return mapping.commanded(resolve_gait(name)), frequency


def test_a_ramp_to_a_near_full_cycle_chain_lag_keeps_every_leg_on_its_cycle():
    trot, trot_hz = commanded("trot")
    pace, pace_hz = commanded("pace")
    assert pace.chain_lags[2] > 0.93  # RF's chain: a gain of 1 / cos(phi / 4) = 10.6 per neuron
    peaks = {}
    for ramp in (0.0, 3.0):
        generator = CPGGenerator(trot, trot_hz, g=5.0, r0=1.0, switch_ramp_cycles=ramp)
        generator.reset(trot, trot_hz)
        run(generator, 50)
        generator.switch(pace, pace_hz)
        peaks[ramp] = np.abs(run(generator, 350)).max()  # 7 s, a shipped plan's segment
    # the seed's switch leaves RF's chain to settle on its own, far past the hip range (610 r0)
    assert peaks[0.0] > 100.0
    assert peaks[3.0] <= 1.0 + 1e-9
    # after the ramp the network is on pace's limit cycle, at the phase it has reached
    settled = settled_state(generator.network.params, generator.oscillator_phase)
    np.testing.assert_allclose(generator.neurons, settled, atol=1e-9)


def test_a_ramp_moves_the_frequency_with_the_lags_over_its_cycles():
    generator = CPGGenerator("trot", 1.5, g=5.0, r0=1.0, switch_ramp_cycles=2.0)
    generator.reset("trot", 1.5)
    assert generator.switch_progress == 1.0
    generator.switch("pace", 2.5)
    # 2 cycles at a mean of 2 Hz: 1 s, 50 control steps
    start = np.unwrap([generator.oscillator_phase])[0]
    phases = [start]
    for step in range(1, 51):
        generator.advance(CONTROL_DT_S, SUBSTEPS)
        phases.append(generator.oscillator_phase)
        if step == 25:
            assert generator.switch_progress == pytest.approx(0.5, abs=1e-12)
            assert generator.frequency_hz == pytest.approx(2.0, abs=1e-12)
    assert generator.switch_progress == 1.0 and generator.frequency_hz == 2.5
    assert generator.gait == resolve_gait("pace")
    # each step runs at the frequency at its end, so the ramp turns 2 cycles plus half a step's change
    cycles = (np.unwrap(phases)[-1] - start) / (2.0 * math.pi)
    assert cycles == pytest.approx(2.0 + 0.5 * CONTROL_DT_S * 1.0, abs=1e-6)


def test_a_frequency_switch_during_a_ramp_is_taken_at_once_and_kept():
    generator = CPGGenerator("trot", 1.0, g=5.0, r0=1.0, switch_ramp_cycles=1.0)
    generator.reset("trot", 1.0)
    generator.switch("pace", 2.0)
    run(generator, 10)
    generator.switch(None, 1.2)
    assert generator.frequency_hz == 1.2
    run(generator, 100)
    assert generator.frequency_hz == 1.2 and generator.gait == resolve_gait("pace")


def test_the_sine_table_takes_every_switch_whole():
    generator = make_generator("sine", "trot", 1.0, 5.0, 1.0)
    generator.switch("pace", 2.0)
    assert generator.switch_progress == 1.0 and generator.frequency_hz == 2.0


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


# --- phase resetting at LF touchdown (the opt-in feedback generator) ---------------------------


def test_shift_phase_moves_a_settled_network_along_its_limit_cycle_and_keeps_a_deviation():
    cpg = CPG("transverse_gallop", frequency_hz=1.5)
    cpg.advance(0.37, 10)
    before = cpg.oscillator_phase
    cpg.shift_phase(0.8)
    settled = settled_state(cpg.params, before + 0.8)
    np.testing.assert_allclose(cpg.state, settled, atol=1e-12)
    assert cpg.oscillator_phase == pytest.approx(before + 0.8)
    # off the limit cycle (a cold start): the deviation from the settled state is carried along
    cold = CPG("trot", frequency_hz=1.5)
    cold.reset("cold")
    cold.advance(0.1, 5)
    phase, state = cold.oscillator_phase, cold.state
    cold.shift_phase(-0.4)
    np.testing.assert_allclose(
        cold.state - settled_state(cold.params, phase - 0.4),
        state - settled_state(cold.params, phase),
        atol=1e-12,
    )
    with pytest.raises(ValueError, match="delta_rad"):
        cold.shift_phase(float("nan"))


def _lf(down: bool) -> np.ndarray:
    return np.array([down, True, True, True])


def test_phase_reset_pulls_each_lf_touchdown_halfway_to_the_first_ones_phase():
    generator = make_generator("cpg_reset", "trot", 1.0, 5.0, 1.0)
    generator.reset("trot", 1.0)
    generator.advance(0.02, 10)
    generator.sense(_lf(False))
    generator.sense(_lf(True))  # the first touchdown only sets the reset phase
    target = generator.oscillator_phase
    generator.advance(0.7, 10)  # 0.7 cycle later LF lifts off and lands again
    generator.sense(_lf(False))
    before = generator.oscillator_phase
    generator.sense(_lf(True))
    expected = before + PHASE_RESET_GAIN * math.remainder(target - before, 2 * math.pi)
    assert math.remainder(generator.oscillator_phase - expected, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    # a bounce a fifth of a cycle later is not a footfall: nothing moves
    generator.advance(0.2, 10)
    generator.sense(_lf(False))
    bounced = generator.oscillator_phase
    generator.sense(_lf(True))
    assert generator.oscillator_phase == bounced


def test_the_open_loop_generators_ignore_the_feet():
    for kind in ("cpg", "sine"):
        generator = make_generator(kind, "trot", 1.0, 5.0, 1.0)
        generator.reset("trot", 1.0)
        generator.advance(0.3, 10)
        phase = generator.oscillator_phase
        for down in (False, True, False, True):
            generator.sense(_lf(down))
        assert generator.oscillator_phase == phase


def test_env_scores_a_touchdown_at_the_phase_before_its_reset():
    env = CPGQuadEnv(gait="trot", generator="cpg_reset", terminate_when_unhealthy=False)
    _, info = env.reset(seed=0)
    step_rad = 2 * math.pi * info["frequency_hz"] * env.dt
    phases, contacts = [info["oscillator_phase"]], [info["foot_contacts"][0]]
    for _ in range(150):
        _, _, _, _, info = env.step(np.zeros(8))
        phases.append(info["oscillator_phase"])
        contacts.append(info["foot_contacts"][0])
    advance = np.remainder(np.diff(phases) + math.pi, 2 * math.pi) - math.pi  # per step, wrapped
    landed = [k for k in range(1, len(contacts)) if contacts[k] and not contacts[k - 1]]
    assert len(landed) >= 3
    # the step that saw a touchdown advanced as the open loop does; a reset shows in the next one
    for k in landed:
        assert advance[k - 1] == pytest.approx(step_rad, abs=1e-6)
    assert any(abs(advance[k] - step_rad) > 1e-3 for k in landed[1:] if k < len(advance))
