"""The feedback CPG (generator="cpg_feedback"): it re-locks to kicked feet, is the open loop when the
feet land where they should, keeps the gaits on flat ground, and refuses bad gains."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import cpg_env
from cpg_env.core.contacts import DEFAULT_CONTACT_DEBOUNCE_S, debounce_samples
from cpg_env.core.feedback import (
    LegFeedbackSettings,
    TouchdownFeedbackSettings,
    TouchdownPhaseFeedback,
    wrap_cycles,
)
from cpg_env.core.gaits import LEGS
from cpg_env.core.generators import (
    GENERATORS,
    CPGGenerator,
    FeedbackCPGGenerator,
    LegFeedbackCPGGenerator,
    make_generator,
)
from cpg_env.lab.footfalls import footfall_fidelity
from cpg_env.lab.recovery import recovery_episode, touchdown_errors
from cpg_env.lab.trace import EpisodeTrace

CONTROL_DT_S, SUBSTEPS, FREQUENCY_HZ = 0.02, 10, 2.0
EXPECTED = (0.30, 0.80, 0.30, 0.80)
"""Where the synthetic body's feet land on its own clock, cycles (a trot, say)."""
DUTY = 0.4


def synthetic_feet(body_cycle: float) -> np.ndarray:
    """Contacts of a body whose leg i is down for DUTY of a cycle from its clock's EXPECTED[i]."""
    return np.array([((body_cycle - e) % 1.0) < DUTY for e in EXPECTED])


def run_against_body(
    generator, n_steps: int, kick_at_step: int | None = None, kick_cycles: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Step the generator beside a synthetic body on the generator's own rhythm, whose clock jumps
    by ``kick_cycles`` at ``kick_at_step``; return the oscillator-minus-body phase error (cycles,
    per step) and the leg outputs (n_steps * SUBSTEPS, 4)."""
    generator.reset("trot", FREQUENCY_HZ)
    body = generator.oscillator_phase / (2 * math.pi)  # the body starts in step with the rhythm
    errors, legs = [], []
    for step in range(n_steps):
        legs.append(generator.advance(CONTROL_DT_S, SUBSTEPS))
        body += FREQUENCY_HZ * CONTROL_DT_S
        if step == kick_at_step:
            body += kick_cycles
        generator.sense(synthetic_feet(body))
        errors.append(wrap_cycles(generator.oscillator_phase / (2 * math.pi) - body))
    return np.array(errors), np.concatenate(legs)


def test_feedback_cpg_relocks_to_feet_kicked_a_fifth_of_a_cycle():
    generator = make_generator("cpg_feedback", "trot", FREQUENCY_HZ, 5.0, 1.0)
    steps_per_cycle = round(1 / (FREQUENCY_HZ * CONTROL_DT_S))
    kick_step = 10 * steps_per_cycle  # after the calibration (cycles 4 to 7)
    errors, _ = run_against_body(generator, 24 * steps_per_cycle, kick_step, kick_cycles=0.2)
    assert generator.feedback.calibrated
    assert abs(errors[kick_step - 1]) < 1e-9  # in step before the kick
    assert abs(errors[kick_step]) == pytest.approx(0.2, abs=1e-9)
    # the default gain (0.25 a cycle) takes the error beyond the dead band (0.1 here) down by a
    # factor of 0.75 a cycle: 0.1 * 0.75**6 = 0.018 after 6 cycles, 0.002 after 14
    deadband = generator.feedback.settings.deadband_cycles
    assert abs(errors[kick_step + 6 * steps_per_cycle]) < deadband + 0.025
    assert deadband < abs(errors[-1]) < deadband + 0.005


def test_open_loop_stays_off_by_the_kick():
    """The oracle the feedback is measured against: the open loop never re-locks."""
    generator = make_generator("cpg", "trot", FREQUENCY_HZ, 5.0, 1.0)
    steps_per_cycle = round(1 / (FREQUENCY_HZ * CONTROL_DT_S))
    errors, _ = run_against_body(generator, 20 * steps_per_cycle, 8 * steps_per_cycle, kick_cycles=0.2)
    assert abs(errors[-1]) == pytest.approx(0.2, abs=1e-9)


def test_feedback_cpg_on_feet_that_land_on_time_gives_the_open_loops_outputs_bit_for_bit():
    steps = 400
    _, open_loop = run_against_body(make_generator("cpg", "trot", FREQUENCY_HZ, 5.0, 1.0), steps)
    feedback = make_generator("cpg_feedback", "trot", FREQUENCY_HZ, 5.0, 1.0)
    _, closed_loop = run_against_body(feedback, steps)
    assert feedback.feedback.calibrated and feedback.feedback.expected_phase[0] is not None
    np.testing.assert_array_equal(closed_loop, open_loop)


def test_a_touchdown_beyond_the_dead_band_moves_the_phase_by_the_gain_times_its_excess():
    settings = TouchdownFeedbackSettings(gain=0.5, deadband_cycles=0.1, calibration_start_cycles=0.0,
                                         calibration_cycles=2.0)  # fmt: skip
    law = TouchdownPhaseFeedback(settings)
    up, lf = [False] * 4, [True, False, False, False]
    for cycle in (0.25, 1.25):  # LF lands at phase 0.25 twice: its expected phase
        law.update(up, 2 * math.pi * 0.2, cycle - 0.05)
        assert law.update(lf, 2 * math.pi * 0.25, cycle) == 0.0
    law.update(up, 0.0, 2.2)
    assert law.calibrated and law.expected_phase[0] == pytest.approx(0.25)
    assert law.expected_phase[1:] == [None, None, None]  # never landed: they do not listen
    # 0.25 cycle late: 0.15 beyond the dead band, half of it corrected, by the one listening leg
    assert law.update(lf, 2 * math.pi * 0.50, 2.5) == pytest.approx(-2 * math.pi * 0.5 * 0.15)
    law.update(up, 0.0, 3.0)
    # within the dead band (0.05 early): nothing
    assert law.update(lf, 2 * math.pi * 0.20, 3.5) == 0.0
    law.update(up, 0.0, 3.9)
    # 0.4 cycle off, beyond max_error_cycles (0.3): a stray step, nothing
    assert law.update(lf, 2 * math.pi * 0.65, 4.65) == 0.0
    assert law.last_error_cycles[0] == pytest.approx(0.4)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("gain", 0.0),
        ("gain", 1.5),
        ("gain", math.nan),
        ("deadband_cycles", 0.5),
        ("deadband_cycles", -0.1),
        ("calibration_cycles", 0.0),
        ("calibration_start_cycles", math.inf),
        ("refractory_cycles", 1.0),
        ("min_locking", 1.2),
        ("max_error_cycles", 0.05),
        ("gain", "0.3"),
    ],
)
def test_bad_feedback_settings_are_refused_naming_the_setting_and_its_range(field, value):
    with pytest.raises(ValueError, match=rf"feedback {field} must be a finite number in [\[(]"):
        TouchdownFeedbackSettings(**{field: value})


def test_a_generator_refuses_feedback_that_is_not_its_settings():
    with pytest.raises(ValueError, match="feedback must be a TouchdownFeedbackSettings or None, got"):
        FeedbackCPGGenerator("trot", 1.0, 5.0, 1.0, feedback={"gain": 0.3})  # type: ignore[arg-type]


def test_env_lists_both_feedback_cpgs_and_refuses_unknown_generators():
    assert {"cpg_feedback", "cpg_leg_feedback"} <= set(GENERATORS)
    with pytest.raises(
        ValueError, match=r"generator must be one of \(.*'cpg_feedback', 'cpg_leg_feedback'\), got 'tegotae'"
    ):
        cpg_env.make(generator="tegotae")


def _flat_fidelity(gait: str, generator: str, seed: int, duration_s: float):
    result = recovery_episode(gait, generator, (), seed, duration_s)
    trace, table = result.trace, [cpg_env.core.gaits.resolve_gait(gait).as_dict()[leg] for leg in LEGS]
    k = debounce_samples(0.02, DEFAULT_CONTACT_DEBOUNCE_S)
    return result, footfall_fidelity(trace.t_s, trace.contacts, trace.oscillator_phase_rad, table,
                                     warmup_s=2.0, debounce_samples=k)  # fmt: skip


@pytest.mark.parametrize("generator", ["cpg_feedback", "cpg_leg_feedback"])
@pytest.mark.parametrize("gait", ["trot", "bound"])
def test_feedback_cpg_keeps_the_open_loops_footfalls_on_flat_ground(gait, generator):
    _, open_loop = _flat_fidelity(gait, "cpg", 0, 8.0)
    result, closed_loop = _flat_fidelity(gait, generator, 0, 8.0)
    assert open_loop.entrained and closed_loop.entrained
    assert not result.fell


@pytest.mark.parametrize("generator", ["cpg_feedback", "cpg_leg_feedback"])
def test_vector_env_runs_a_feedback_cpg_as_the_single_env_does(generator):
    kwargs = {"gait": "trot", "generator": generator}
    single = cpg_env.make(disable_env_checker=True, **kwargs)
    vector = gym.make_vec("CPGQuad-v0", num_envs=2, vectorization_mode="vector_entry_point", **kwargs)
    obs, _ = single.reset(seed=3)
    vobs, _ = vector.reset(seed=[3, 4])
    np.testing.assert_array_equal(vobs[0], obs)
    for _ in range(200):  # 4 s: past the calibration, so the feedback is live
        obs, *_ = single.step(np.zeros(8))
        vobs, *_ = vector.step(np.zeros((2, 8)))
    np.testing.assert_allclose(vobs[0], obs, rtol=0, atol=1e-9)
    single.close()
    vector.close()


def test_touchdown_errors_of_a_recorded_trace_show_a_known_shift_of_the_feet():
    t = CONTROL_DT_S * np.arange(500)  # 10 s at 2 Hz
    body = FREQUENCY_HZ * t + np.where(t >= 5.0, 0.2, 0.0)  # the feet land 0.2 cycle early from 5 s
    zeros = np.zeros_like(t)
    trace = EpisodeTrace(
        t_s=t, x_m=zeros, y_m=zeros, power_w=zeros, roll_rad=zeros, pitch_rad=zeros, fell=False,
        contacts=np.array([synthetic_feet(c) for c in body]), oscillator_phase_rad=2 * np.pi * FREQUENCY_HZ * t,
    )  # fmt: skip
    errors = touchdown_errors(trace, FREQUENCY_HZ)
    before = [e for t_s, _, e in errors if t_s < 5.0]
    after = [e for t_s, _, e in errors if t_s >= 5.0]
    assert before and max(abs(e) for e in before) < 0.05  # one control step is 0.04 cycle
    assert after and all(e == pytest.approx(-0.2, abs=0.05) for e in after)


# --- the per-leg law (generator="cpg_leg_feedback") ------------------------------------------

LEG_FREQUENCY_HZ = 2.5
"""A quarter cycle is 0.1 s, five control steps: a leg offset by it can be compared with the open
loop's output five steps on."""


def test_a_leg_offset_by_a_quarter_cycle_outputs_the_open_loops_leg_a_quarter_cycle_later():
    settings = LegFeedbackSettings(decay_cycles=1e12)  # the offset held (it decays by 1e-13 a step)
    shifted = LegFeedbackCPGGenerator("trot", LEG_FREQUENCY_HZ, 5.0, 1.0, feedback=settings)
    open_loop = make_generator("cpg", "trot", LEG_FREQUENCY_HZ, 5.0, 1.0)
    shifted.reset("trot", LEG_FREQUENCY_HZ)
    open_loop.reset("trot", LEG_FREQUENCY_HZ)
    shifted.feedback.shift_cycles = [0.0, 0.25, 0.0, 0.0]
    legs = np.concatenate([shifted.advance(CONTROL_DT_S, SUBSTEPS) for _ in range(60)])
    reference = np.concatenate([open_loop.advance(CONTROL_DT_S, SUBSTEPS) for _ in range(65)])
    quarter = 5 * SUBSTEPS
    np.testing.assert_allclose(legs[:, 1], reference[quarter : quarter + legs.shape[0], 1], atol=1e-9)
    np.testing.assert_array_equal(legs[:, [0, 2, 3]], reference[: legs.shape[0], [0, 2, 3]])
    np.testing.assert_array_equal(shifted.leg_outputs, legs[-1])


def run_leg_law_against_body(
    generator: CPGGenerator, n_steps: int, kicked_leg: int, delay: list[float]
) -> tuple[list[tuple[float, float]], np.ndarray]:
    """Step the generator beside a synthetic body whose foot i lands where its own hip rhythm (the
    oscillator's cycle plus the leg's offset) passes EXPECTED[i], ``delay[step]`` cycles later for
    ``kicked_leg``; return that leg's touchdowns as (cycle, phase error against EXPECTED on the
    oscillator's cycle) and the leg outputs (n_steps * SUBSTEPS, 4)."""
    generator.reset("trot", LEG_FREQUENCY_HZ)
    start = generator.oscillator_phase / (2 * math.pi)
    down, touchdowns, legs = [True] * 4, [], []
    for step in range(n_steps):
        legs.append(generator.advance(CONTROL_DT_S, SUBSTEPS))
        cycle = start + LEG_FREQUENCY_HZ * CONTROL_DT_S * (step + 1)
        law = generator.feedback if isinstance(generator, LegFeedbackCPGGenerator) else None
        own = [cycle + shift for shift in (law.shift_cycles if law is not None else [0.0] * 4)]
        late = [delay[step] if leg == kicked_leg else 0.0 for leg in range(4)]
        contacts = np.array([((own[i] - EXPECTED[i] - late[i]) % 1.0) < DUTY for i in range(4)])
        if contacts[kicked_leg] and not down[kicked_leg]:
            touchdowns.append((cycle - start, wrap_cycles(cycle - EXPECTED[kicked_leg])))
        down = list(contacts)
        generator.sense(contacts)
    return touchdowns, np.concatenate(legs)


def test_leg_law_brings_a_kicked_hind_foot_back_to_its_phase_and_leaves_the_other_legs():
    steps_per_cycle = round(1 / (LEG_FREQUENCY_HZ * CONTROL_DT_S))
    n_steps, kick = 40 * steps_per_cycle, 10 * steps_per_cycle  # the kick after the calibration
    delay = [0.0] * kick + [0.25] * (n_steps - kick)  # from the kick on, LH lands 0.25 cycle late
    # a slow decay, so that the law's own pull back to the open loop does not hold the foot off
    settings = LegFeedbackSettings(decay_cycles=100.0)
    generator = LegFeedbackCPGGenerator("trot", LEG_FREQUENCY_HZ, 5.0, 1.0, feedback=settings)
    touchdowns, legs = run_leg_law_against_body(generator, n_steps, 1, delay)
    _, open_loop = run_leg_law_against_body(make_generator("cpg", "trot", LEG_FREQUENCY_HZ, 5.0, 1.0),
                                            n_steps, 1, delay)  # fmt: skip
    assert generator.feedback.touchdowns.expected_phase[1] is not None  # LH listens
    before = [abs(e) for c, e in touchdowns if 7 < c < 10]
    first_after = [e for c, e in touchdowns if 10.2 < c < 11.2]
    settled = [abs(e) for c, e in touchdowns if c > 20]
    assert before and max(before) < 0.05  # one control step is 0.05 cycle
    assert first_after and first_after[0] == pytest.approx(0.25, abs=0.05)
    # within 10 cycles the foot is back to the dead band (0.1) and stays there
    assert settled and max(settled) < settings.deadband_cycles + 0.06
    assert generator.feedback.shift_cycles[1] > 0.1  # LH's rhythm runs ahead, to land on time
    assert generator.feedback.shift_cycles[0] == generator.feedback.shift_cycles[2] == 0.0
    np.testing.assert_array_equal(legs[:, [0, 2, 3]], open_loop[:, [0, 2, 3]])


def test_leg_law_returns_to_the_open_loop_bit_for_bit_once_the_foot_is_back():
    steps_per_cycle = round(1 / (LEG_FREQUENCY_HZ * CONTROL_DT_S))
    n_steps, kick = 40 * steps_per_cycle, 10 * steps_per_cycle
    delay = [0.0] * n_steps
    delay[kick : kick + 2 * steps_per_cycle] = [0.25] * (2 * steps_per_cycle)  # two cycles late
    generator = make_generator("cpg_leg_feedback", "trot", LEG_FREQUENCY_HZ, 5.0, 1.0)
    _, legs = run_leg_law_against_body(generator, n_steps, 1, delay)
    _, open_loop = run_leg_law_against_body(make_generator("cpg", "trot", LEG_FREQUENCY_HZ, 5.0, 1.0),
                                            n_steps, 1, delay)  # fmt: skip
    moved = np.abs(legs[:, 1] - open_loop[:, 1]) > 0.0
    assert moved[kick * SUBSTEPS : (kick + 3 * steps_per_cycle) * SUBSTEPS].any()
    last = (n_steps - 10 * steps_per_cycle) * SUBSTEPS  # ten cycles on, the offset has decayed away
    np.testing.assert_array_equal(legs[last:], open_loop[last:])


def test_leg_law_on_feet_that_land_on_time_gives_the_open_loops_outputs_bit_for_bit():
    steps = 400
    _, open_loop = run_against_body(make_generator("cpg", "trot", FREQUENCY_HZ, 5.0, 1.0), steps)
    settings = LegFeedbackSettings(legs="all")
    feedback = LegFeedbackCPGGenerator("trot", FREQUENCY_HZ, 5.0, 1.0, feedback=settings)
    _, closed_loop = run_against_body(feedback, steps)
    assert feedback.feedback.touchdowns.calibrated
    assert all(e is not None for e in feedback.feedback.touchdowns.expected_phase)
    np.testing.assert_array_equal(closed_loop, open_loop)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("gain", 0.0),
        ("gain", -0.5),
        ("gain", 1.5),
        ("deadband_cycles", 0.5),
        ("decay_cycles", 0.0),
        ("decay_cycles", math.inf),
        ("max_shift_cycles", 0.0),
        ("max_shift_cycles", 0.6),
        ("gain", math.nan),
        ("deadband_cycles", "0.1"),
    ],
)
def test_bad_leg_feedback_settings_are_refused_naming_the_setting_and_its_range(field, value):
    with pytest.raises(
        ValueError, match=rf"feedback {field} must be a finite number in [\[(].*got {value!r}"
    ):
        LegFeedbackSettings(**{field: value})


def test_leg_feedback_refuses_unknown_legs_and_settings_of_the_other_law():
    with pytest.raises(
        ValueError, match=r"feedback legs must be one of \('hind', 'all', 'front'\), got 'left'"
    ):
        LegFeedbackSettings(legs="left")
    with pytest.raises(ValueError, match="feedback touchdowns must be a TouchdownFeedbackSettings, got"):
        LegFeedbackSettings(touchdowns={"min_locking": 0.9})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="feedback must be a LegFeedbackSettings or None, got Touchdown"):
        LegFeedbackCPGGenerator("trot", 1.0, 5.0, 1.0, feedback=TouchdownFeedbackSettings())  # type: ignore[arg-type]
    with pytest.raises(
        ValueError, match="feedback settings need generator='cpg_leg_feedback', got generator='cpg_feedback'"
    ):
        recovery_episode("trot", "cpg_feedback", (), 0, 1.0, feedback=LegFeedbackSettings())
