"""Gait transitions measured: the shipped plans switch by gait names alone, a ramped CPG is entrained
on the new gait soon after a switch, and a plan that cannot be run is refused naming why."""

from __future__ import annotations

import math

import pytest

from cpg_env.core.env import parse_schedule
from cpg_env.lab.baselines import CPGBaseline
from cpg_env.lab.rollout import NamedAgent
from cpg_env.lab.transitions import (
    SHIPPED_PLANS,
    TROT_PACE_BOUND,
    TransitionPlan,
    transition_comparison,
)


def test_the_shipped_plans_switch_by_gait_names_alone_seven_seconds_apart():
    assert TROT_PACE_BOUND.reset_options() == {
        "gait": "trot",
        "schedule": [{"time_s": 7.0, "gait": "pace"}, {"time_s": 14.0, "gait": "bound"}],
    }
    for plan in SHIPPED_PLANS.values():
        assert plan.duration_s == 21.0 and [s.time_s for s in plan.switches] == [7.0, 14.0]
    # the frequencies the env picks for them: each gait's tuned one (cpg_env/configs/mapping.yaml)
    assert TROT_PACE_BOUND.frequencies_hz() == [1.8231, 2.072, 2.8323]
    assert TROT_PACE_BOUND.label() == "trot 1.82 Hz → pace 2.07 Hz at 7 s → bound 2.83 Hz at 14 s"


def test_a_given_frequency_is_passed_on_and_labels_its_segment():
    plan = TransitionPlan(
        "trot", 1.5, parse_schedule([{"time_s": 2.0, "gait": "pace", "frequency_hz": 1.7}]), 4.0
    )
    assert plan.reset_options() == {
        "gait": "trot",
        "frequency_hz": 1.5,
        "schedule": [{"time_s": 2.0, "gait": "pace", "frequency_hz": 1.7}],
    }
    assert plan.frequencies_hz() == [1.5, 1.7]


def test_a_ramped_cpg_is_entrained_on_trot_soon_after_a_switch_from_the_walk():
    # 3 s of the lateral walk, then trot: measured entrained 1 cycle after the switch on seeds 0-4
    plan = TransitionPlan("walk_lateral", None, parse_schedule([{"time_s": 3.0, "gait": "trot"}]), 6.0)
    ramped = NamedAgent(CPGBaseline(), "cpg_ramp", {"switch_ramp_cycles": 0.5})
    (row,) = transition_comparison([ramped], plan, seed=0).rows
    assert not row["fell"] and row["to"] == "trot 1.82 Hz"
    assert row["cycles_to_entrain"] <= 3
    assert row["segment_speed_after_m_s"] > 0.3  # forwards, as a trot episode goes (0.75 m/s tuned)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (
            lambda: TransitionPlan(switches=parse_schedule([{"time_s": 1.0, "frequency_hz": 2.0}])),
            r"switches must be ScheduleEntry values that name a gait, got \[ScheduleEntry\(time_s=1\.0, gait=None",
        ),
        (
            lambda: TransitionPlan(switches=({"time_s": 1.0, "gait": "trot"},)),
            r"must be ScheduleEntry values that name a gait, got \[\{'time_s': 1\.0",
        ),
        (
            lambda: TransitionPlan(duration_s=10.0),
            r"duration_s must be finite and after the last switch \(14 s\), got 10\.0",
        ),
        (lambda: TransitionPlan(duration_s=math.inf), r"after the last switch \(14 s\), got inf"),
        (lambda: TransitionPlan(start_gait="gallop"), r"unknown gait 'gallop'"),
        (lambda: TransitionPlan(start_frequency_hz=-1.0), r"frequency_hz must be a positive finite number"),
    ],
)
def test_a_plan_that_cannot_be_run_is_refused_naming_why(build, message):
    with pytest.raises(ValueError, match=message):
        build()
