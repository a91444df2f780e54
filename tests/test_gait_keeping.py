"""The gait-keeping reward term: its footfall score on synthetic feet, and its place in the env's reward."""

import math

import numpy as np
import pytest

from cpg_env.core.env import REWARD_NAMES, CPGQuadEnv, HealthLimits, RewardWeights
from cpg_env.core.gait_keeping import MISSING_AFTER_CYCLES, FootfallScore, footfall_score_trace
from cpg_env.core.gaits import phase_vector

DT, DEBOUNCE, FREQ = 0.02, 0.06, 1.25  # 40 samples a cycle
TROT = phase_vector("trot")


def feet(lags, duty=0.5, cycles=10.0, extra=None):
    """Synthetic contacts: leg i down while ((cycle - lag_i) % 1) < duty; ``extra`` adds a second
    stance window per cycle to the legs it names, ``{leg: (start, length)}`` in cycles after the lag."""
    t = np.arange(0.0, cycles / FREQ, DT)
    cycle = FREQ * t
    contacts = np.zeros((t.size, 4), bool)
    for leg, lag in enumerate(lags):
        phase = (cycle - lag) % 1.0
        contacts[:, leg] = phase < duty
        if extra and leg in extra:
            start, length = extra[leg]
            contacts[:, leg] |= (phase >= start) & (phase < start + length)
    return contacts, 2.0 * math.pi * cycle


def steady_score(contacts, phase, table=TROT):
    scores = footfall_score_trace(contacts, phase, table, DT, DEBOUNCE)
    return float(scores[len(scores) // 2 :].mean())  # after the first cycles' unknown history


def test_a_perfect_gait_scores_one_on_every_leg():
    contacts, phase = feet(TROT)
    assert steady_score(contacts, phase) == pytest.approx(1.0, abs=1e-9)


def test_a_perfect_gait_scores_higher_than_a_double_stepping_one():
    perfect = steady_score(*feet(TROT, duty=0.35))
    # the hind feet land a second time half a cycle after their first touchdown
    double = steady_score(*feet(TROT, duty=0.35, extra={1: (0.5, 0.3), 2: (0.5, 0.3)}))
    assert perfect == pytest.approx(1.0, abs=1e-9)
    # each hind touchdown comes half a cycle after the last: rhythm 0, so those legs hold at most 0.5
    assert double < 0.8
    assert double == pytest.approx(0.5 * (1.0 + 0.5 * (0.0 + 0.0)) + 0.25 * 0.0, abs=0.15)


def test_a_footfall_off_the_table_lag_scores_lower_by_its_cosine():
    late = TROT + np.array([0.0, 0.25, 0.25, 0.0])  # hind feet a quarter cycle late
    score = steady_score(*feet(late))
    # LF and RF keep 1; each hind leg: rhythm 1, lag cos(2 pi 0.25) = 0 -> 0.5
    assert score == pytest.approx(0.75, abs=1e-6)


def test_a_foot_that_never_lands_holds_minus_one():
    contacts, phase = feet(TROT)
    contacts[:, 1] = False  # LH never lands
    scores = footfall_score_trace(contacts, phase, TROT, DT, DEBOUNCE)
    # after MISSING_AFTER_CYCLES cycles LH holds -1; the other three hold 1 (RH's lag is fine)
    late = scores[int((MISSING_AFTER_CYCLES + 1) / FREQ / DT) :]
    assert late.mean() == pytest.approx(0.5, abs=1e-9)


def test_a_foot_that_never_lifts_holds_minus_one():
    contacts, phase = feet(TROT)
    contacts[:, 2] = True
    scores = footfall_score_trace(contacts, phase, TROT, DT, DEBOUNCE)
    assert scores[-1] == pytest.approx(0.5, abs=1e-9)


def test_chatter_within_the_debounce_window_adds_no_touchdown():
    contacts, phase = feet(TROT, duty=0.5)
    clean = steady_score(contacts, phase)
    chattered = contacts.copy()
    # every stance opens with a 2-sample bounce: down, up, down (runs of 1-2 samples <= 60 ms)
    starts = np.flatnonzero(contacts[1:, 0] & ~contacts[:-1, 0]) + 1
    for s in starts:
        chattered[s + 1 : s + 3, 0] = False
    assert steady_score(chattered, phase) == pytest.approx(clean, abs=1e-9)
    # without the debounce the same bounce is a double step
    raw = footfall_score_trace(chattered, phase, TROT, DT, 0.0)
    assert raw[len(raw) // 2 :].mean() < clean - 0.1


def test_a_table_switch_rescores_against_the_new_lags():
    score = FootfallScore(DT, DEBOUNCE)
    contacts, phase = feet(phase_vector("pace"))
    score.reset(TROT, phase[0], contacts[0])
    trot_scores = [score.update(contacts[k], phase[k]) for k in range(1, 200)]
    score.set_table(phase_vector("pace"))
    pace_scores = [score.update(contacts[k], phase[k]) for k in range(200, contacts.shape[0])]
    # pace feet against the trot table: LH and RF half a cycle off (RH is right in both)
    assert np.mean(trot_scores[120:]) < 0.6
    assert pace_scores[-1] == pytest.approx(1.0, abs=1e-9)
    with pytest.raises(ValueError, match="table must be 4 finite footfall lags"):
        score.set_table([0.0, 0.5, math.nan, 0.5])


def test_the_env_pays_the_term_weighted_and_in_the_exact_sum():
    env = CPGQuadEnv(gait="trot", reward_weights={"gait": 0.8})
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    paid = []
    for _ in range(300):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-0.3, 0.3, 8))
        terms = [info[name] for name in REWARD_NAMES]
        assert reward == sum(terms)
        paid.append(info["reward_gait"])
        assert not (terminated or truncated)
    paid = np.array(paid)
    assert np.all(np.abs(paid) <= 0.8 + 1e-12)
    # the open-loop trot is entrained: after its first cycles the feet earn most of the weight
    assert paid[150:].mean() > 0.6


def test_at_weight_zero_the_term_is_zero_and_the_six_terms_make_the_reward():
    env = CPGQuadEnv(gait="bound")
    env.reset(seed=0)
    for _ in range(50):
        _, reward, *_, info = env.step(np.full(8, 0.2))
        assert info["reward_gait"] == 0.0
        assert reward == sum(info[name] for name in REWARD_NAMES if name != "reward_gait")


def test_direct_mode_refuses_a_gait_weight_naming_it():
    with pytest.raises(ValueError, match=r"reward_weights.gait=0.5 needs the CPG's cycle.*direct"):
        CPGQuadEnv(action_mode="direct", reward_weights=RewardWeights(gait=0.5))
    CPGQuadEnv(action_mode="direct")  # weight 0 is fine


def test_nested_arguments_take_plain_mappings_and_refuse_bad_values():
    env = CPGQuadEnv(reward_weights={"forward": 1.0}, health_limits={"min_upright": 0.3})
    assert env.config.reward_weights == RewardWeights(forward=1.0)
    assert env.config.health_limits == HealthLimits(min_upright=0.3)
    with pytest.raises(
        ValueError, match=r"reward_weights: unknown keys \['forwrd'\]; valid keys are \['forward'"
    ):
        CPGQuadEnv(reward_weights={"forwrd": 1.0})
    with pytest.raises(ValueError, match=r"RewardWeights\.gait must be a finite number, got nan"):
        RewardWeights(gait=math.nan)
    with pytest.raises(ValueError, match=r"HealthLimits\.min_upright must be a finite number, got nan"):
        HealthLimits(min_upright=math.nan)
    with pytest.raises(ValueError, match="target_speed must be a finite speed in m/s or None, got nan"):
        CPGQuadEnv(target_speed=math.nan)
    with pytest.raises(
        ValueError, match="health_limits must be a HealthLimits, a mapping of its fields or None"
    ):
        CPGQuadEnv(health_limits=0.5)


def test_a_walk_scores_each_strides_duty_against_its_least_duty():
    walk = phase_vector("walk_lateral")
    on_ground = steady_score(*feet(walk, duty=0.6), table=walk)
    contacts, phase = feet(walk, duty=0.6)
    scores = footfall_score_trace(contacts, phase, walk, DT, DEBOUNCE, min_duty=0.5)
    assert scores[len(scores) // 2 :].mean() == pytest.approx(on_ground, abs=1e-9) == pytest.approx(1.0)
    # 0.2 short of the least duty (more than DUTY_TOLERANCE): each leg's duty part is -1, so LF
    # holds (1 - 1) / 2 and the others (1 + 1 - 1) / 3
    contacts, phase = feet(walk, duty=0.3)
    short = footfall_score_trace(contacts, phase, walk, DT, DEBOUNCE, min_duty=0.5)
    assert short[len(short) // 2 :].mean() == pytest.approx(0.25 * (0.0 + 3 / 3), abs=1e-9)
    # a little short is penalised a little
    contacts, phase = feet(walk, duty=0.45)
    nearly = footfall_score_trace(contacts, phase, walk, DT, DEBOUNCE, min_duty=0.5)
    assert 0.25 < nearly[len(nearly) // 2 :].mean() < 0.95
    # a trot at the same duty has no least duty to miss
    assert steady_score(*feet(TROT, duty=0.45)) == pytest.approx(1.0, abs=1e-9)
    with pytest.raises(ValueError, match=r"min_duty must be in \[0, 1\), got 1.5"):
        FootfallScore(DT, DEBOUNCE).set_table(walk, 1.5)


def test_the_env_scores_the_walks_duty_and_no_other_gaits():
    walk = CPGQuadEnv(gait="walk_lateral", reward_weights={"gait": 1.0})
    walk.reset(seed=0)
    assert walk.reward.footfall._min_duty == 0.5
    trot = CPGQuadEnv(gait="trot", reward_weights={"gait": 1.0})
    trot.reset(seed=0)
    assert trot.reward.footfall._min_duty == 0.0
