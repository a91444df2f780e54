"""Evaluation glue on real short rollouts: baselines, rollout traces, evaluate, the benchmark, transitions,
plots and videos (the tables themselves are tests/test_reporting.py's)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.analysis.baselines import CPGBaseline, SineBaseline
from cpg_env.core.env import parse_schedule
from cpg_env.core.mapping import HipMapping
from cpg_env.lab.benchmark import run_benchmark
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.metrics import LEGS, FootfallFidelity, debounce_contacts
from cpg_env.lab.rollout import NamedAgent, make_env, merged_env_kwargs, rollout
from cpg_env.lab.transitions import (
    TransitionPlan,
    transition_comparison,
    transitions_markdown,
    transitions_summary,
    transitions_summary_markdown,
)
from cpg_env.viz.plots import cost_of_transport_bars, gait_diagram, save_figure, speed_bars, transition_figure
from cpg_env.viz.video import record_video

METRIC_KEYS = (
    "duration_s", "fell", "distance_m", "mean_speed_m_s", "cost_of_transport", "energy_j",
    *FootfallFidelity.row_keys(), "stride_frequency_hz",
    "phase_error_cycles", "roll_rms_rad", "pitch_rms_rad", "froude_number", "lateral_drift_m",
)  # fmt: skip


TROT_KWARGS = {
    "gait": "trot",
    "mapping": HipMapping(0.3449, 0.8583, 0.5025, 0.2894, -0.2427),
    "frequency_hz": 1.8231,
    "time_limit_s": 6.0,
}
"""A trot mapping from a tuner run (entrained on 5 of 5 fresh seeds at 0.81 m/s over 20 s), pinned
so that these tests do not move when cpg_env/configs/mapping.yaml is re-tuned."""


@pytest.fixture(scope="module")
def trot_rows():
    """Two 6 s trot episodes of the hand-tuned CPG."""
    return evaluate(CPGBaseline(), TROT_KWARGS, 2, [0, 1], warmup_s=2.0, keep_episodes=True)


# --- baselines ---------------------------------------------------------------------------------


@pytest.mark.parametrize("baseline", [SineBaseline(), CPGBaseline()])
def test_baselines_return_zero_residuals_single_and_batched(baseline):
    single, state = baseline.predict(np.ones(54, np.float32))
    assert single.shape == (8,) and single.dtype == np.float32 and not single.any()
    assert state is None
    batch, _ = baseline.predict(np.ones((3, 54), np.float32), episode_start=np.ones(3, bool))
    assert batch.shape == (3, 8) and not batch.any()


def test_baselines_pin_their_generator_and_build_matching_envs():
    assert SineBaseline().env_kwargs["generator"] == "sine"
    assert CPGBaseline().env_kwargs["generator"] == "cpg"
    env = make_env(SineBaseline(), {"gait": "pace"})
    assert env.unwrapped.generator_kind == "sine"
    action, _ = SineBaseline().predict(env.reset(seed=0)[0])
    assert env.action_space.contains(action)
    env.close()


def test_env_kwargs_may_not_change_an_agents_generator():
    with pytest.raises(ValueError, match="needs generator='cpg'"):
        merged_env_kwargs(CPGBaseline(), {"generator": "sine"})
    # Other settings are the caller's to choose.
    assert merged_env_kwargs(CPGBaseline(), {"gait": "bound"})["gait"] == "bound"


def test_named_agent_forwards_predict_and_env_kwargs():
    agent = NamedAgent(CPGBaseline(), name="wrapped", env_kwargs={"generator": "cpg", "gait": "trot"})
    assert agent.predict(np.zeros(54))[0].shape == (8,)
    assert merged_env_kwargs(agent, {"gait": "pace"}) == {"generator": "cpg", "gait": "pace"}


# --- rollouts and evaluate ---------------------------------------------------------------------


def test_rollout_trace_follows_the_env_step_by_step():
    agent = CPGBaseline()
    env = make_env(agent, {"gait": "trot", "time_limit_s": 2.0})
    trace, extras = rollout(env, agent, seed=3)
    # Check against a plain loop over the same seed.
    _, info = env.reset(seed=3)
    xs, rewards = [info["x_position"]], []
    done = False
    while not done:
        _, reward, terminated, truncated, info = env.step(np.zeros(8))
        xs.append(info["x_position"])
        rewards.append(reward)
        done = terminated or truncated
    env.close()
    n_steps = round(2.0 / 0.02)
    assert trace.t_s.shape == (n_steps + 1,)
    np.testing.assert_allclose(trace.t_s, np.arange(n_steps + 1) * 0.02, atol=1e-9)
    np.testing.assert_array_equal(trace.x_m, xs)
    assert extras.episode_reward == pytest.approx(sum(rewards))
    assert extras.hip_targets_rad.shape == (n_steps + 1, 4)
    assert extras.gait == "trot" and extras.gait_table == {"LF": 0.0, "LH": 0.5, "RH": 0.0, "RF": 0.5}
    assert not trace.fell and extras.termination_reason is None
    assert np.all(trace.power_w >= 0) and trace.power_w[1:].mean() > 1.0  # the hips do work


def test_evaluate_returns_one_row_per_episode_with_metrics_and_labels(trot_rows):
    rows = trot_rows.rows
    assert len(rows) == 2 and [r["seed"] for r in rows] == [0, 1]
    for row in rows:
        assert set(METRIC_KEYS) <= set(row)
        assert row["gait"] == "trot" and row["generator"] == "cpg" and row["agent"] == "cpg"
        assert row["duration_s"] == pytest.approx(6.0)
        assert row["steps"] == 300 and row["fell"] == 0.0
        assert 0.0 <= row["duty_LF"] <= 1.0
        assert math.isfinite(row["episode_reward"])
    # The summary covers the numbers, not the labels.
    summary = trot_rows.summary
    assert "seed" not in summary and "gait" not in summary
    mean, std = summary["distance_m"]
    assert mean == pytest.approx(np.mean([r["distance_m"] for r in rows]))
    assert std >= 0.0


def test_a_tuned_trot_is_entrained_and_moves_forward(trot_rows):
    for row in trot_rows.rows:
        assert row["distance_m"] > 3.0
        assert 0 < row["cost_of_transport"] < math.inf
        assert row["entrained"] == 1.0
        for leg in LEGS:
            assert row[f"touchdowns_per_cycle_{leg}"] == pytest.approx(1.0, abs=0.1)
            assert row[f"locking_{leg}"] > 0.95


def test_same_seed_gives_identical_rows(trot_rows):
    again = evaluate(CPGBaseline(), TROT_KWARGS, 2, [0, 1], warmup_s=2.0)
    np.testing.assert_equal(again.rows, trot_rows.rows)


def test_evaluate_checks_seed_count():
    with pytest.raises(ValueError, match="n_episodes"):
        evaluate(CPGBaseline(), {"time_limit_s": 0.1}, 2, [0])


def test_debounce_fills_short_gaps_and_drops_short_touches():
    leg = np.array([0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1], bool)
    out = debounce_contacts(np.column_stack([leg] * 4), 2)[:, 0]
    expected = np.array([0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1], bool)
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(debounce_contacts(np.column_stack([leg] * 4), 0)[:, 0], leg)


# --- benchmark, transitions, plots ---------------------------------------------------------------


def test_run_benchmark_covers_every_gait_and_agent():
    result = run_benchmark([SineBaseline(), CPGBaseline()], ["trot", "pace"], [0], 1.0, warmup_s=0.2)
    assert [(r["gait"], r["agent"]) for r in result.rows] == [
        ("trot", "sine"), ("trot", "cpg"), ("pace", "sine"), ("pace", "cpg")
    ]  # fmt: skip
    assert set(result.episodes) == {("sine", "trot"), ("cpg", "trot"), ("sine", "pace"), ("cpg", "pace")}


TINY_PLAN = TransitionPlan(
    start_gait="walk_lateral",
    start_frequency_hz=1.0,
    switches=parse_schedule([{"time_s": 1.25, "gait": "trot", "frequency_hz": 1.0}]),
    duration_s=2.0,
)


@pytest.fixture(scope="module")
def tiny_transitions():
    """The sine table, the seed's CPG and the ramped CPG through one walk -> trot switch."""
    ramped = NamedAgent(CPGBaseline(), "cpg_ramp", {"switch_ramp_cycles": 0.5})
    return transition_comparison([SineBaseline(), CPGBaseline(), ramped], TINY_PLAN)


def test_a_ramped_cpg_switches_gait_and_mapping_with_a_smaller_hip_target_jump_than_sine(tiny_transitions):
    by_agent = {row["agent"]: row for row in tiny_transitions.rows}
    sine, cpg, ramped = by_agent["sine"], by_agent["cpg"], by_agent["cpg_ramp"]
    # At t = 1.25 s the mapping goes from walk_lateral's tuned set to trot's (front offsets up by
    # 0.44 rad, front scales from 0.56 to 0.86). The sine table and the unramped CPG take it at
    # once; their largest step is a front hip's, whose phase the switch leaves alone (LF 0, RF 0.5
    # in both tables), so it is the mapping's own jump and the same for both: 0.72 rad here.
    assert sine["max_hip_step_at_switch_rad"] > 0.5
    assert sine["max_hip_step_at_switch_rad"] > 3 * sine["max_hip_step_ordinary_rad"]
    assert cpg["max_hip_step_at_switch_rad"] == pytest.approx(sine["max_hip_step_at_switch_rad"], rel=1e-9)
    # ramped over half a cycle, lags, mapping and frequency together: no step beyond the gait's own
    assert ramped["max_hip_step_at_switch_rad"] < sine["max_hip_step_at_switch_rad"] / 5
    assert ramped["max_hip_step_at_switch_rad"] <= 1.5 * ramped["max_hip_step_ordinary_rad"]
    assert math.isfinite(ramped["speed_before_m_s"]) and math.isfinite(ramped["segment_speed_after_m_s"])
    table = transitions_markdown(tiny_transitions.rows)
    assert table.count("\n") == 1 + 3 and "walk_lateral 1 Hz" in table


def test_plots_write_pngs(tmp_path, trot_rows, tiny_transitions):
    episode = trot_rows.episodes[0]
    paths = [
        save_figure(
            gait_diagram({"cpg": episode, "again": episode}, "trot", start_s=1.0, span_s=2.0),
            tmp_path / "g.png",
        ),
        save_figure(speed_bars(trot_rows.rows), tmp_path / "speed.png"),
        save_figure(cost_of_transport_bars(trot_rows.rows), tmp_path / "cot.png"),
        save_figure(transition_figure(tiny_transitions), tmp_path / "tr.png"),
    ]
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert path.stat().st_size > 5_000


def test_record_video_writes_an_mp4(tmp_path):
    path = record_video(
        CPGBaseline(), {"gait": "trot", "time_limit_s": 0.4}, tmp_path / "v.mp4", width=96, height=64
    )
    assert path.stat().st_size > 1_000


def test_transitions_summary_counts_a_fall_against_the_switch_before_it():
    nan = math.nan

    def row(seed, switch, time_s, next_s, fell_at_s, after, cycles):
        fell = not math.isnan(fell_at_s)
        return {
            "agent": "sine", "seed": seed, "switch": switch, "time_s": time_s, "next_time_s": next_s,
            "from": "a", "to": "b", "reached": not fell or fell_at_s >= time_s, "fell": fell,
            "fell_at_s": fell_at_s, "max_hip_step_at_switch_rad": 0.5 + seed, "max_hip_step_ordinary_rad": 0.1,
            "speed_before_m_s": 0.4, "speed_after_m_s": after, "cycles_to_entrain": cycles,
            "segment_speed_before_m_s": 0.5, "segment_speed_after_m_s": after,
        }  # fmt: skip

    rows = [
        row(0, 1, 5.0, 10.0, nan, 0.3, 3.0), row(0, 2, 10.0, 15.0, nan, 0.2, 4.0),
        row(1, 1, 5.0, 10.0, 12.0, 0.1, nan), row(1, 2, 10.0, 15.0, 12.0, nan, nan),  # fell 2 s after switch 2
    ]  # fmt: skip
    first, second = transitions_summary(rows)
    assert (first["fell_after"], first["reached"], second["fell_after"], second["reached"]) == (0, 2, 1, 2)
    assert first["entrained_after"] == 1 and first["cycles_to_entrain"] == pytest.approx((3.0, 0.0))
    # 3 cycles is within the bound, 4 is entrained before the next switch but not within it
    assert (first["entrained_within"], second["entrained_after"], second["entrained_within"]) == (1, 1, 0)
    assert first["segment_speed_after_m_s"] == pytest.approx((0.2, 0.1))
    assert first["max_hip_step_at_switch_rad"] == pytest.approx((1.0, 0.5))
    assert first["speed_after_m_s"] == pytest.approx((0.2, 0.1))
    assert second["speed_after_m_s"] == pytest.approx((0.2, 0.0))  # the nan one is left out
    table = transitions_summary_markdown([first, second])
    assert "| sine | 2 | a → b at 10 s |" in table and "| 1/2 |" in table
