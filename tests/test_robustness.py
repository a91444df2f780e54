"""The robustness benchmark: its ladders' settings, one episode's row, the summary with its
Wilson interval, and the command's outputs."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from cpg_env.commands.robustness import main as robustness_main
from cpg_env.lab.baselines import CPGBaseline, SineBaseline
from cpg_env.lab.robustness import (
    LADDERS,
    RobustnessEpisode,
    breaking_kick,
    kicked_episodes,
    ladder,
    robustness_episode,
    robustness_markdown,
    robustness_summary,
    run_robustness,
    wilson_interval,
)


def test_wilson_interval_matches_a_hand_computation():
    # k = 0 of n = 10: [0, z^2 / (n + z^2)] = [0, 3.8416 / 13.8416]
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(3.8416 / 13.8416, rel=1e-12)
    low, high = wilson_interval(5, 10)
    assert (low, high) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_each_ladder_is_the_plain_env_at_its_nominal_rung_and_a_setting_elsewhere():
    assert {name: LADDERS[name].env_kwargs(LADDERS[name].nominal) for name in LADDERS} == {
        key: {} for key in LADDERS
    }
    assert ladder("kick").env_kwargs(1.0) == {"pushes": {"interval_s": 3.0, "size_m_s": 1.0, "first_s": 4.0}}
    assert ladder("slope").env_kwargs(-5.0) == {"terrain": {"kind": "slope", "slope_deg": -5.0}}
    assert ladder("mass").env_kwargs(0.7) == {"body": {"mass_scale": 0.7}}
    assert ladder("latency").env_kwargs(0.02) == {"body": {"latency_s": 0.02}}
    with pytest.raises(ValueError, match=r"unknown ladder 'ice'; valid ladders are \['kick', 'slope'"):
        ladder("ice")


def test_a_kicked_episode_scores_the_kicks_with_a_whole_interval_after_them():
    row = robustness_episode(RobustnessEpisode(CPGBaseline(), "kick", 0.5, "trot", seed=0, episode_s=8.0))
    assert (row["ladder"], row["value"], row["agent"], row["gait"]) == ("kick", 0.5, "cpg", "trot")
    # kicks at 4 s and 7 s: only the first has 3 s of episode after it
    assert row["kicks_scored"] == 1 and row["kicks_recovered"] in (0, 1)
    assert not row["fell"]  # a 0.5 m/s kick leaves the trot standing
    unkicked = robustness_episode(
        RobustnessEpisode(CPGBaseline(), "mass", 1.0, "trot", seed=0, episode_s=8.0)
    )
    assert unkicked["kicks_scored"] == 0 and math.isnan(unkicked["recovery_cycles_median"])


def test_the_summary_counts_falls_with_their_interval_and_finds_the_breaking_kick():
    rows = run_robustness(
        [SineBaseline(), CPGBaseline()], ["trot"], {"kick": [0.5, 2.0]}, seeds=[0, 1], episode_s=6.0
    )
    assert [(r["value"], r["agent"], r["seed"]) for r in rows[:4]] == [
        (0.5, "sine", 0), (0.5, "sine", 1), (0.5, "cpg", 0), (0.5, "cpg", 1)
    ]  # fmt: skip
    summary = robustness_summary(rows)
    by = {(r["value"], r["agent"]): r for r in summary}
    assert by[0.5, "cpg"]["falls"] == 0 and by[0.5, "cpg"]["fall_rate_high"] == pytest.approx(
        wilson_interval(0, 2)[1]
    )
    assert by[2.0, "cpg"]["falls"] == 2  # 2 m/s kicks fell every open-loop trot measured
    assert breaking_kick(summary, "trot", "cpg") == 2.0
    assert math.isnan(breaking_kick(summary, "trot", "nobody"))
    table = robustness_markdown(summary)
    assert "| kick | 2 m/s | trot | cpg | 2/2 (100%" in table


def test_kicked_episodes_give_one_trace_per_agent_that_leaves_the_unkicked_one_at_the_first_kick():
    kicked, _ = kicked_episodes([CPGBaseline()], "trot", 1.0, seed=0, episode_s=5.0)["cpg"]
    plain, extras = kicked_episodes([CPGBaseline()], "trot", 0.0, seed=0, episode_s=5.0)["cpg"]
    assert extras.gait == "trot" and kicked.t_s[-1] == pytest.approx(5.0)
    before, after = kicked.t_s < 4.0 - 1e-9, kicked.t_s > 4.5
    np.testing.assert_array_equal(kicked.x_m[before], plain.x_m[before])  # the same episode until the kick
    moved = np.hypot(kicked.x_m[after] - plain.x_m[after], kicked.y_m[after] - plain.y_m[after])
    assert moved.min() > 0.1  # a 1 m/s kick carries the robot tens of centimetres off its path


def test_the_command_writes_its_tables_and_refuses_an_unknown_ladder(tmp_path, capsys):
    out = tmp_path / "rob"
    code = robustness_main(
        ["--ladders", "kick", "mass", "--gaits", "trot", "--seeds", "1", "--episode-s", "8", "--no-plots",
         "--out", str(out), "--workers", "1"]
    )  # fmt: skip
    assert code == 0
    with open(out / "robustness.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert (
        len(rows) == (len(LADDERS["kick"].quick) + len(LADDERS["mass"].quick)) * 4
    )  # sine, cpg, cpg_feedback, cpg_leg_feedback
    assert "falls (95 % interval)" in (out / "robustness.md").read_text()
    assert (out / "summary.csv").is_file()
    with pytest.raises(SystemExit):
        robustness_main(["--ladders", "ice"])
    assert "invalid choice: 'ice'" in capsys.readouterr().err
