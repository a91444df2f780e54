"""The posture bound on what a residual can do against kicks: the postures' actions, a held
posture against the open loop, and a posture taken only after the kick."""

from __future__ import annotations

import numpy as np
import pytest

from cpg_env.core.gaits import LEGS
from cpg_env.lab.baselines import CPGBaseline
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.kick_postures import (
    PostureEpisode,
    all_postures,
    kick_postures,
    posture_action,
    posture_episode,
    posture_summary,
)


def test_a_posture_moves_both_front_legs_alike_and_both_hind_legs_alike():
    action = posture_action((0.5, -1.0, 0.25, 1.0))
    for leg, i in ((leg, LEGS.index(leg)) for leg in LEGS):
        front = leg.endswith("F")
        assert action[i] == (0.5 if front else -1.0)
        assert action[4 + i] == (0.25 if front else 1.0)
    postures = all_postures()
    assert len(postures) == 81 == len(set(postures)) and (0.0, 0.0, 0.0, 0.0) in postures


def test_the_zero_posture_without_kicks_is_the_open_loop_cpg():
    row = posture_episode(PostureEpisode((0.0, 0.0, 0.0, 0.0), "trot", 0.0, seed=3, episode_s=2.0))
    cpg = evaluate(CPGBaseline(), {"gait": "trot", "time_limit_s": 2.0}, 1, [3], keep_episodes=True)
    trace, _ = cpg.episodes[0]
    assert row["stood"]
    assert row["speed_m_s"] == pytest.approx((trace.x_m[-1] - trace.x_m[0]) / 2.0, rel=1e-9)


def test_a_posture_taken_after_the_kick_leaves_the_episode_as_the_open_loop_until_then():
    posture = (0.0, 1.0, 1.0, 0.0)
    held, after, zero = (
        posture_episode(PostureEpisode(p, "trot", 1.0, seed=1, episode_s=4.5, react_s=r))
        for p, r in ((posture, None), (posture, 0.3), ((0.0, 0.0, 0.0, 0.0), None))
    )
    # the first kick comes at 4 s: taking the posture only after it changes the last half second
    assert after["speed_m_s"] != zero["speed_m_s"] and after["speed_m_s"] != held["speed_m_s"]
    early = posture_episode(PostureEpisode(posture, "trot", 1.0, seed=1, episode_s=3.9, react_s=0.3))
    plain = posture_episode(PostureEpisode((0.0, 0.0, 0.0, 0.0), "trot", 1.0, seed=1, episode_s=3.9))
    assert early["speed_m_s"] == plain["speed_m_s"]


def test_the_summary_counts_each_postures_episodes_most_stood_first():
    rows = kick_postures("trot", 0.0, [0, 1], 1.0, postures=[(0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 1.0)])
    summary = posture_summary(rows)
    assert [r["episodes"] for r in summary] == [2, 2]
    assert all(r["stood"] == 2 for r in summary)
    assert summary[0]["speed_m_s"] >= summary[1]["speed_m_s"]
    np.testing.assert_allclose(
        summary[0]["speed_m_s"],
        np.mean([r["speed_m_s"] for r in rows if r["posture"] == summary[0]["posture"]]),
    )
    with pytest.raises(ValueError, match=r"react_s must be a time > 0 in s, or None.*got 0"):
        kick_postures("trot", 1.0, [0], 1.0, react_s=0)
