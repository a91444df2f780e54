"""The residual drive's gait switches: a schedule's gait brings its own tuned mapping and
frequency, moved in over switch_ramp_cycles with the chain lags, or at once."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest

from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.gaits import resolve_gait
from cpg_env.core.mapping import HipMapping, interpolate_mappings, load_mapping_table

TUNED = load_mapping_table()
TROT, TROT_HZ = TUNED.settings_for(resolve_gait("trot"))
PACE, PACE_HZ = TUNED.settings_for(resolve_gait("pace"))
BOUND, BOUND_HZ = TUNED.settings_for(resolve_gait("bound"))
RAMP_STEPS = 20
"""A ramp of 0.4 s: 20 control steps of 20 ms, so its middle falls on a step's end."""
RAMP_CYCLES = 0.4 * (TROT_HZ + PACE_HZ) / 2  # the frequency ramps too: its mean times the duration
TO_PACE_AT_1_S = {"schedule": [{"time_s": 1.0, "gait": "pace"}]}
"""Applied at the start of control step 51, the first one after t = 1.0 s."""


def run(env: CPGQuadEnv, n_steps: int, options: dict) -> list[tuple[dict, np.ndarray]]:
    """(info, the generator's leg outputs at the step's end) of each step, from step 1."""
    env.reset(seed=0, options=options)
    steps = []
    for _ in range(n_steps):
        info = env.step(np.zeros(8))[4]
        steps.append((info, env.generator.leg_outputs))
    return steps


def hips(mapping: HipMapping, legs: np.ndarray) -> np.ndarray:
    """The zero-residual hip targets of ``mapping`` at these leg outputs."""
    return mapping.offsets() + mapping.scales() * legs


def test_a_ramped_switch_moves_the_hips_to_the_new_gaits_tuned_set_halfway_then_whole():
    env = CPGQuadEnv(gait="trot", switch_ramp_cycles=RAMP_CYCLES, terminate_when_unhealthy=False)
    steps = run(env, 50 + RAMP_STEPS + 5, TO_PACE_AT_1_S)
    before, _ = steps[49]
    assert before["mapping"] == asdict(TROT) and before["frequency_hz"] == TROT_HZ
    # halfway along the ramp: every offset and scale halfway between trot's and pace's (by hand:
    # neither set has scale trims), and the frequency halfway between their tuned ones
    info, legs = steps[49 + RAMP_STEPS // 2]
    offsets, scales = (TROT.offsets() + PACE.offsets()) / 2, (TROT.scales() + PACE.scales()) / 2
    np.testing.assert_allclose(info["hip_targets"], offsets + scales * legs, atol=1e-9)
    assert info["frequency_hz"] == pytest.approx((TROT_HZ + PACE_HZ) / 2, abs=1e-9)
    assert info["mapping"]["hind_delay_cycles"] == pytest.approx(
        (TROT.hind_delay_cycles + PACE.hind_delay_cycles) / 2, abs=1e-9
    )
    # at the ramp's end and after it: pace's own set and frequency, exactly
    for info, legs in steps[49 + RAMP_STEPS :]:
        assert info["mapping"] == asdict(PACE) and info["frequency_hz"] == PACE_HZ
        np.testing.assert_allclose(info["hip_targets"], hips(PACE, legs), atol=1e-12)
    assert env.mapping is PACE and info["gait"] == "pace"
    np.testing.assert_allclose(env.generator.gait.phases, PACE.commanded(resolve_gait("pace")).phases)


@pytest.mark.parametrize("generator", ["cpg", "sine"])
def test_without_a_ramp_the_mapping_and_frequency_jump_at_the_switch(generator):
    env = CPGQuadEnv(gait="trot", generator=generator, terminate_when_unhealthy=False)
    steps = run(env, 52, TO_PACE_AT_1_S)
    (before, legs_before), (after, legs_after) = steps[49], steps[50]
    assert before["mapping"] == asdict(TROT) and before["frequency_hz"] == TROT_HZ
    np.testing.assert_allclose(before["hip_targets"], hips(TROT, legs_before), atol=1e-12)
    assert after["mapping"] == asdict(PACE) and after["frequency_hz"] == PACE_HZ
    np.testing.assert_allclose(after["hip_targets"], hips(PACE, legs_after), atol=1e-12)


def test_a_switch_during_a_ramp_starts_from_where_the_hips_have_got_to():
    env = CPGQuadEnv(gait="trot", switch_ramp_cycles=RAMP_CYCLES, terminate_when_unhealthy=False)
    schedule = [{"time_s": 1.0, "gait": "pace"}, {"time_s": 1.2, "gait": "bound"}]  # the 2nd halfway
    steps = run(env, 100, {"schedule": schedule})
    halfway = interpolate_mappings(TROT, PACE, 0.5)
    np.testing.assert_allclose(steps[59][0]["hip_targets"], hips(halfway, steps[59][1]), atol=1e-9)
    # the second ramp: from the halfway set, at the halfway frequency, over the same cycles
    mean_hz = (TROT_HZ + PACE_HZ) / 2
    n_steps = 2 * RAMP_CYCLES / (mean_hz + BOUND_HZ) / 0.02
    info, legs = steps[60]
    first = interpolate_mappings(halfway, BOUND, 1 / n_steps)
    np.testing.assert_allclose(info["hip_targets"], hips(first, legs), atol=1e-9)
    assert steps[-1][0]["mapping"] == asdict(BOUND) and steps[-1][0]["frequency_hz"] == BOUND_HZ


def test_an_entrys_frequency_wins_over_the_tuned_one_and_the_mapping_still_switches():
    env = CPGQuadEnv(gait="trot", switch_ramp_cycles=0.5, terminate_when_unhealthy=False)
    steps = run(env, 90, {"schedule": [{"time_s": 1.0, "gait": "pace", "frequency_hz": 1.5}]})
    assert steps[-1][0]["frequency_hz"] == 1.5 and steps[-1][0]["mapping"] == asdict(PACE)


def test_the_envs_own_frequency_and_mapping_settings_hold_through_a_switch():
    env = CPGQuadEnv(gait="trot", frequency_hz=1.6, terminate_when_unhealthy=False)
    info = run(env, 60, TO_PACE_AT_1_S)[-1][0]
    assert info["frequency_hz"] == 1.6 and info["mapping"] == asdict(PACE)
    pinned = HipMapping(0.1, 0.5, -0.2, 0.8, hind_delay_cycles=-0.1)
    env = CPGQuadEnv(gait="trot", mapping=pinned, switch_ramp_cycles=0.5, terminate_when_unhealthy=False)
    info = run(env, 90, TO_PACE_AT_1_S)[-1][0]
    assert info["mapping"] == asdict(pinned) and info["frequency_hz"] == PACE_HZ


def test_a_frequency_only_switch_leaves_the_mapping_alone():
    env = CPGQuadEnv(gait="trot", switch_ramp_cycles=0.5, terminate_when_unhealthy=False)
    info = run(env, 60, {"schedule": [{"time_s": 1.0, "frequency_hz": 1.4}]})[-1][0]
    assert info["mapping"] == asdict(TROT) and info["frequency_hz"] == 1.4 and info["gait"] == "trot"


@pytest.mark.parametrize(
    ("schedule", "message"),
    [
        ([{"time_s": 1.0, "gait": "gallop"}], r"unknown gait 'gallop'"),
        ([{"time_s": 1.0, "gait": "pace", "frequency_hz": 0}], r"frequency_hz must be a positive"),
        (
            [{"time_s": 2.0, "gait": "pace"}, {"time_s": 1.0, "gait": "bound"}],
            r"increasing, got 1\.0 after 2\.0",
        ),
    ],
)
def test_a_bad_gait_switch_is_refused_at_reset_naming_it(schedule, message):
    with pytest.raises(ValueError, match=message):
        CPGQuadEnv(gait="trot").reset(seed=0, options={"schedule": schedule})
