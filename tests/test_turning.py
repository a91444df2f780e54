"""The gallops' turning: the split bound tables, and a split that spins the bound's set."""

import pytest

from cpg_env.core.gaits import phase_vector
from cpg_env.core.mapping import HipMapping, TunedGait
from cpg_env.lab.turning import delay_tasks, split_bound, split_tasks, trim_tasks, turn_episode

# the bound's set shipped when this was measured (pinned, so a re-tune does not move the test)
BOUND_SET = TunedGait(HipMapping(0.0588, 0.8392, -0.5325, 0.4309, -0.3803), 2.8323)


@pytest.mark.parametrize(
    ("order", "gallop"), [("rotary", "rotary_gallop"), ("transverse", "transverse_gallop")]
)
def test_a_tenth_of_a_cycle_split_is_the_gallop_and_none_is_the_bound(order, gallop):
    assert split_bound(order, 0.1).phases == pytest.approx(phase_vector(gallop))
    assert split_bound(order, 0.0).phases == pytest.approx(phase_vector("bound"))


@pytest.mark.parametrize(("order", "split", "named"), [("gallop", 0.1, "'gallop'"), ("rotary", 0.5, "0.5")])
def test_bad_splits_raise_naming_the_value(order, split, named):
    with pytest.raises(ValueError, match=named):
        split_bound(order, split)


def test_splitting_the_bounds_footfalls_spins_the_body_and_the_trim_is_what_the_episode_ran():
    bound, rotary = split_tasks(BOUND_SET, "bound", "rotary", (0.0, 0.1), seeds=(2000,), episode_s=6.0)
    straight, spinning = turn_episode(bound), turn_episode(rotary)
    assert abs(straight["heading_change_turns"]) < 0.1 and straight["mean_speed_m_s"] > 0.4
    # the rotary gallop's 0.1-cycle split: over two turns in 6 s, and next to no x-distance
    assert spinning["heading_change_turns"] > 2.0 and abs(spinning["mean_speed_m_s"]) < 0.1
    (trimmed,) = trim_tasks("rotary_gallop", BOUND_SET, (-0.1,), seeds=(2000,), episode_s=1.0)
    assert trimmed.mapping.left_right_offset_rad == -0.1
    assert turn_episode(trimmed)["trim_rad"] == -0.1


# the lateral walk's set shipped when this was measured (pinned like the bound's)
WALK_LATERAL_SET = TunedGait(HipMapping(-0.094, 0.5642, 0.3027, 0.1185, -0.0282), 1.1689)


def test_the_diagonal_walks_hind_feet_follow_the_body_not_their_hips():
    tasks = delay_tasks(
        "walk_diagonal", WALK_LATERAL_SET, "walk_lateral", (-0.028, 0.4), seeds=(2000,), episode_s=8.0
    )
    assert [t.mapping.hind_delay_cycles for t in tasks] == [-0.028, 0.4]
    for row in map(turn_episode, tasks):
        # whatever the hips are told, each hind foot lands once a cycle, half a cycle off the table
        # (in the lateral walk's order), while the front feet keep theirs
        assert not row["entrained"]
        for leg in ("LH", "RH"):
            assert row[f"touchdowns_per_cycle_{leg}"] == pytest.approx(1.0, abs=0.1)
            assert abs(row[f"lag_error_{leg}"]) > 0.35
        assert abs(row["lag_error_RF"]) < 0.05
