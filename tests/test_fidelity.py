"""Tests for footfall_fidelity on synthetic episodes whose answers are known exactly.

Each episode is sampled at 50 Hz like the env; the oscillator runs at F_HZ and is passed wrapped
to (-pi, pi], as the env reports it. Leg i is down while ((cycle - phase_i) mod 1) < duty_i, so
it lands once a cycle at phase_i, stamped at the first sample in contact (up to one sample late).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpg_env.lab.metrics import (
    LEGS,
    EpisodeTrace,
    FootfallFidelity,
    cycle_starts,
    cycles_until_entrained,
    debounce_contacts,
    debounce_samples,
    footfall_fidelity,
    footfall_marks,
    table_touchdowns,
)

DT_S = 0.02
F_HZ = 1.0
ONE_SAMPLE = F_HZ * DT_S
"""One control step, in oscillator cycles: the resolution of a touchdown phase."""
PHASE0 = 0.137
"""Oscillator phase (cycles) at t = 0, chosen so that no sample falls on a touchdown boundary."""
TROT = {"LF": 0.0, "LH": 0.5, "RH": 0.0, "RF": 0.5}
DUTIES = (0.56, 0.6, 0.66, 0.7)
"""Stance lengths of whole samples (0.02 cycle), so duty factors come out exact to one sample."""


def episode(phases=TROT, duties=DUTIES, duration_s=20.0):
    """(t, contacts, wrapped oscillator phase in rad, true unwrapped cycle) of a clean gait."""
    t = np.arange(round(duration_s / DT_S)) * DT_S
    cycle = PHASE0 + F_HZ * t
    table = np.array([phases[leg] for leg in LEGS])
    contacts = np.mod(cycle[:, None] - table[None, :], 1.0) < np.asarray(duties)[None, :]
    return t, contacts, np.angle(np.exp(2j * np.pi * cycle)), cycle


def stance_after(cycle, touchdowns, stance_cycles):
    """A leg down for stance_cycles (one, or one per touchdown) after each sorted touchdown cycle."""
    idx = np.searchsorted(touchdowns, cycle, side="right") - 1
    last = np.where(idx >= 0, touchdowns[np.clip(idx, 0, None)], -np.inf)
    return cycle - last < np.broadcast_to(stance_cycles, touchdowns.shape)[np.clip(idx, 0, None)]


def circular_distance(a, b):
    """|a - b| on the unit circle, in cycles."""
    d = np.mod(np.asarray(a) - np.asarray(b), 1.0)
    return np.minimum(d, 1.0 - d)


def once_a_cycle(fid, legs=range(4)):
    """Touchdowns per cycle of the given legs are 1, give or take one touchdown in the window."""
    np.testing.assert_allclose(fid.touchdowns_per_cycle[list(legs)], 1.0, atol=1.0 / fid.cycles)


def test_perfect_trot_is_entrained():
    t, contacts, phase, _ = episode()
    fid = footfall_fidelity(t, contacts, phase, TROT)
    assert fid.cycles == pytest.approx(F_HZ * (t[-1] - t[0]))
    once_a_cycle(fid)
    np.testing.assert_array_less(0.99, fid.locking)
    np.testing.assert_array_equal(fid.clean_cycle_fraction, 1.0)
    np.testing.assert_allclose(fid.duty_factor, DUTIES, atol=1.0 / t.size)
    table = np.array([TROT[leg] for leg in LEGS])
    assert np.all(circular_distance(fid.touchdown_phase, table) <= ONE_SAMPLE)
    np.testing.assert_allclose(fid.lag, table, atol=1e-9)
    np.testing.assert_allclose(fid.lag_error, 0.0, atol=1e-9)
    np.testing.assert_array_equal(fid.leg_entrained, True)
    assert fid.entrained


def test_hind_double_step_is_not_entrained():
    t, contacts, phase, cycle = episode()
    # The hind legs land twice a cycle, half a cycle apart, at their table phase and 0.5 after.
    for leg in (1, 2):
        contacts[:, leg] = np.mod(cycle - TROT[LEGS[leg]], 0.5) < 0.3
    fid = footfall_fidelity(t, contacts, phase, TROT)
    np.testing.assert_allclose(fid.touchdowns_per_cycle[[1, 2]], 2.0, atol=2.0 / fid.cycles)
    once_a_cycle(fid, legs=(0, 3))
    np.testing.assert_array_less(fid.locking[[1, 2]], 0.05)  # the two landings cancel out
    np.testing.assert_array_equal(fid.clean_cycle_fraction[[1, 2]], 0.0)
    np.testing.assert_allclose(fid.duty_factor[[1, 2]], 0.6, atol=0.01)
    np.testing.assert_array_equal(fid.leg_entrained, [True, False, False, True])
    assert not fid.entrained


@pytest.mark.parametrize("down", [False, True], ids=["always_in_the_air", "always_in_contact"])
def test_leg_that_never_lands_is_not_entrained(down):
    t, contacts, phase, _ = episode()
    contacts[:, 2] = down
    fid = footfall_fidelity(t, contacts, phase, TROT)
    assert fid.touchdowns_per_cycle[2] == 0.0
    assert fid.locking[2] == 0.0
    assert fid.clean_cycle_fraction[2] == 0.0
    assert fid.duty_factor[2] == float(down)
    assert math.isnan(fid.touchdown_phase[2])
    assert math.isnan(fid.lag[2])
    assert math.isnan(fid.lag_error[2])
    np.testing.assert_array_equal(fid.leg_entrained, [True, True, False, True])
    assert not fid.entrained
    row = fid.as_row()
    assert math.isnan(row["max_abs_lag_error_cycles"])
    assert row["legs_entrained"] == 3.0


def test_lf_that_never_lands_leaves_every_lag_undefined():
    t, contacts, phase, _ = episode()
    contacts[:, 0] = False
    fid = footfall_fidelity(t, contacts, phase, TROT)
    assert np.all(np.isnan(fid.lag))
    assert np.all(np.isnan(fid.lag_error))
    once_a_cycle(fid, legs=(1, 2, 3))
    np.testing.assert_array_equal(fid.leg_entrained, False)


@pytest.mark.parametrize(("late", "entrained"), [(0.05, True), (0.25, False), (-0.25, False)])
def test_locked_leg_off_its_lag_is_entrained_only_within_a_tenth_of_a_cycle(late, entrained):
    t, contacts, phase, _ = episode(phases={**TROT, "LH": 0.5 + late})
    fid = footfall_fidelity(t, contacts, phase, TROT)
    once_a_cycle(fid)
    np.testing.assert_array_less(0.99, fid.locking)
    np.testing.assert_array_equal(fid.clean_cycle_fraction, 1.0)
    assert fid.lag_error[1] == pytest.approx(late, abs=ONE_SAMPLE)  # positive: lands late
    assert fid.lag[1] == pytest.approx(0.5 + late, abs=ONE_SAMPLE)
    np.testing.assert_allclose(fid.lag_error[[0, 2, 3]], 0.0, atol=1e-9)
    np.testing.assert_array_equal(fid.leg_entrained, [True, entrained, True, True])
    assert fid.entrained is entrained


ROTARY = {"LF": 0.0, "LH": 0.4, "RH": 0.5, "RF": 0.9}


@pytest.mark.parametrize(
    ("landed", "kept", "violation"),
    [
        (ROTARY, True, 0.0),
        # the hind pair lands together: a gallop closed into a bound, at the edge of the lag bound
        ({**ROTARY, "LH": 0.46, "RH": 0.44}, False, 0.02),
        # both pairs split half as wide as the table, in its order: still the gallop
        ({**ROTARY, "LH": 0.45, "RF": 0.95}, True, 0.0),
    ],
)
def test_a_gallops_split_pairs_must_land_in_the_tables_order(landed, kept, violation):
    t, contacts, phase, _ = episode(phases=landed)
    fid = footfall_fidelity(t, contacts, phase, ROTARY)
    # every leg alone is within a tenth of a cycle of its lag...
    np.testing.assert_array_equal(fid.leg_entrained, True)
    # ...but the verdict also wants LH before RH and RF before LF, as the table has them
    assert fid.order_kept is kept and fid.entrained is kept
    assert fid.order_violation == pytest.approx(violation, abs=2 * ONE_SAMPLE)
    assert fid.as_row()["order_violation_cycles"] == fid.order_violation


def test_tables_without_split_pairs_never_fail_on_order():
    # a trot whose RH and RF land 0.08 early keeps its verdict: its pairs are together or half
    # apart, so RH landing before LF (and RF before LH) is no order to keep
    t, contacts, phase, _ = episode(phases={**TROT, "RH": 0.92, "RF": 0.42})
    fid = footfall_fidelity(t, contacts, phase, TROT)
    assert fid.order_violation == 0.0 and fid.entrained


@pytest.mark.parametrize(("early", "late"), [(0.03, 0.03), (0.05, 0.03)])  # mean phase 0.007, 0.997
def test_touchdowns_jittering_across_the_cycle_wrap_are_locked_and_counted_once(early, late):
    t, contacts, phase, cycle = episode()
    # LF and RH land alternately before and after the wrap (phase 1 - early, late, 1 - early, ...),
    # so binning touchdowns by whole oscillator cycles would put two in one cycle and none in the next.
    k = np.arange(-1, 23)
    touchdowns = k + np.where(k % 2 == 0, -early, late)
    for leg in (0, 2):
        contacts[:, leg] = stance_after(cycle, touchdowns, DUTIES[leg])
    fid = footfall_fidelity(t, contacts, phase, TROT)
    once_a_cycle(fid)
    np.testing.assert_array_less(0.95, fid.locking[[0, 2]])  # cos(2 pi 0.04) = 0.969
    np.testing.assert_array_equal(fid.clean_cycle_fraction, 1.0)
    assert np.all(circular_distance(fid.touchdown_phase[[0, 2]], 0.0) <= ONE_SAMPLE)
    assert np.all(circular_distance(fid.lag, [TROT[leg] for leg in LEGS]) <= ONE_SAMPLE)
    assert fid.entrained


def chattering(contacts):
    """Each touchdown followed by a bounce: 1 sample down, then 1 or 2 (alternately) up, then down."""
    out = contacts.copy()
    for leg in range(4):
        landings = np.flatnonzero(contacts[1:, leg] & ~contacts[:-1, leg]) + 1
        for n, i in enumerate(landings):
            out[i + 1 : i + 2 + n % 2, leg] = False
    return out


def test_chattering_contacts_are_entrained_only_after_debouncing():
    t, contacts, phase, _ = episode()
    bouncy = chattering(contacts)
    raw = footfall_fidelity(t, bouncy, phase, TROT)
    np.testing.assert_allclose(raw.touchdowns_per_cycle, 2.0, atol=2.0 / raw.cycles)
    np.testing.assert_array_equal(raw.leg_entrained, False)
    assert not raw.entrained
    k = debounce_samples(DT_S, 0.06)
    assert k == 3
    np.testing.assert_array_equal(debounce_contacts(bouncy, k), contacts)
    fid = footfall_fidelity(t, bouncy, phase, TROT, debounce_samples=k)
    assert fid.as_row() == footfall_fidelity(t, contacts, phase, TROT).as_row()
    once_a_cycle(fid)
    np.testing.assert_allclose(fid.duty_factor, DUTIES, atol=1.0 / t.size)
    assert fid.entrained


def test_foot_stepping_at_a_drifting_phase_is_not_entrained():
    t, contacts, phase, cycle = episode()
    # RF steps at 1.05x the oscillator: about once a cycle, but its phase slips a whole cycle.
    contacts[:, 3] = np.mod(1.05 * cycle - 0.5, 1.0) < DUTIES[3]
    fid = footfall_fidelity(t, contacts, phase, TROT)
    assert 1.0 < fid.touchdowns_per_cycle[3] < 1.1  # the rate alone would pass
    assert fid.touchdowns_per_cycle[3] == pytest.approx(1.05, abs=1.0 / fid.cycles)
    assert fid.locking[3] < 0.2
    assert fid.clean_cycle_fraction[3] < 0.5
    np.testing.assert_array_equal(fid.leg_entrained, [True, True, True, False])
    assert not fid.entrained


def test_leg_that_now_and_then_lands_far_off_its_phase_fails_on_locking_alone():
    t, contacts, phase, cycle = episode()
    # LH lands once a cycle at 0.5, but every 8th cycle 0.4 cycle off (alternately early and late):
    # rate, clean cycles (7 in 8) and mean lag all pass; only the phase locking does not.
    k = np.arange(-1, 23)
    off = np.where(k % 8 == 0, np.where(k % 16 == 0, 0.4, -0.4), 0.0)
    contacts[:, 1] = stance_after(cycle, k + 0.5 + off, 0.5)
    fid = footfall_fidelity(t, contacts, phase, TROT)
    once_a_cycle(fid)
    assert 0.8 <= fid.clean_cycle_fraction[1] < 1.0
    assert abs(fid.lag_error[1]) < 0.05
    assert 0.6 < fid.locking[1] < 0.8  # 3 of its 20 touchdowns 0.4 cycle off: R = 0.73
    np.testing.assert_array_equal(fid.leg_entrained, [True, False, True, True])
    assert not fid.entrained


def test_leg_that_skips_every_seventh_step_fails_on_rate_alone():
    t, contacts, phase, cycle = episode()
    k = np.arange(-1, 23)
    contacts[:, 1] = stance_after(cycle, k[k % 7 != 3] + 0.5, 0.5)
    fid = footfall_fidelity(t, contacts, phase, TROT)
    assert fid.touchdowns_per_cycle[1] == pytest.approx(17 / fid.cycles)  # below 0.9
    assert fid.clean_cycle_fraction[1] >= 0.8
    assert fid.locking[1] > 0.99
    assert abs(fid.lag_error[1]) < 1e-9
    np.testing.assert_array_equal(fid.leg_entrained, [True, False, True, True])


def test_leg_with_bounces_and_skipped_steps_fails_on_clean_cycles_alone():
    t, contacts, phase, cycle = episode()
    # LH over each 4 cycles: lands, lands and lands again 0.1 later, lands, skips: 4 touchdowns.
    steps = []  # (touchdown cycle, stance cycles)
    for k in range(-1, 23):
        if k % 4 == 1:
            steps += [(k + 0.5, 0.04), (k + 0.6, 0.4)]  # a short first touch, then the stance
        elif k % 4 != 3:
            steps.append((k + 0.5, 0.4))
    touchdowns, stance = np.array(steps).T
    contacts[:, 1] = stance_after(cycle, touchdowns, stance)
    fid = footfall_fidelity(t, contacts, phase, TROT)
    once_a_cycle(fid)
    assert fid.locking[1] > 0.95  # |4 + exp(0.2 pi i)| / 5 = 0.97
    assert abs(fid.lag_error[1]) < 0.05
    assert fid.clean_cycle_fraction[1] == pytest.approx(0.5, abs=0.06)
    np.testing.assert_array_equal(fid.leg_entrained, [True, False, True, True])


def test_warmup_leaves_a_messy_start_out_of_the_verdict():
    t, contacts, phase, _ = episode()
    messy = contacts.copy()
    messy[t < 2.0] = np.random.default_rng(0).random((int(np.sum(t < 2.0)), 4)) < 0.5
    assert not footfall_fidelity(t, messy, phase, TROT).entrained
    fid = footfall_fidelity(t, messy, phase, TROT, warmup_s=2.0)
    assert fid.cycles == pytest.approx(F_HZ * (t[-1] - 2.0))
    assert fid.as_row() == footfall_fidelity(t, contacts, phase, TROT, warmup_s=2.0).as_row()
    assert fid.entrained


def test_bad_inputs_raise_naming_the_bad_value():
    t, contacts, phase, _ = episode()
    with pytest.raises(ValueError, match=r"oscillator_phase_rad has shape \(999,\), expected \(1000,\)"):
        footfall_fidelity(t, contacts, phase[:-1], TROT)
    nan_phase = phase.copy()
    nan_phase[10] = np.nan
    with pytest.raises(ValueError, match="oscillator_phase_rad must be finite"):
        footfall_fidelity(t, contacts, nan_phase, TROT)
    with pytest.raises(ValueError, match="oscillator_phase_rad runs backwards"):
        footfall_fidelity(t, contacts, -phase, TROT)
    with pytest.raises(ValueError, match="did not advance"):
        footfall_fidelity(t, contacts, np.zeros_like(phase), TROT)
    with pytest.raises(ValueError, match=r"warmup_s=19\.99 leaves fewer than two samples of 1000"):
        footfall_fidelity(t, contacts, phase, TROT, warmup_s=19.99)
    with pytest.raises(ValueError, match="fewer than two samples"):
        footfall_fidelity(t, contacts, phase, TROT, warmup_s=t[-1])  # leaves exactly one
    with pytest.raises(ValueError, match=r"warmup_s must be a finite number >= 0, got -1\.0"):
        footfall_fidelity(t, contacts, phase, TROT, warmup_s=-1.0)
    with pytest.raises(ValueError, match=r"target_phases .*missing \['RF'\]"):
        footfall_fidelity(t, contacts, phase, {"LF": 0.0, "LH": 0.5, "RH": 0.0})
    with pytest.raises(ValueError, match=r"contacts has shape \(1000, 3\)"):
        footfall_fidelity(t, contacts[:, :3], phase, TROT)


def test_as_row_flattens_every_figure_by_leg():
    t, contacts, phase, _ = episode(phases={**TROT, "LH": 0.75})
    fid = footfall_fidelity(t, contacts, phase, TROT)
    row = fid.as_row()
    fields = {
        "touchdowns_per_cycle": fid.touchdowns_per_cycle,
        "locking": fid.locking,
        "clean_cycles": fid.clean_cycle_fraction,
        "duty": fid.duty_factor,
        "touchdown_phase": fid.touchdown_phase,
        "lag": fid.lag,
        "lag_error": fid.lag_error,
    }
    keys = ["cycles", "entrained", "legs_entrained", "max_abs_lag_error_cycles", "order_violation_cycles"]
    assert list(row) == [*keys, *(f"{prefix}_{leg}" for prefix in fields for leg in LEGS)]
    assert list(row) == FootfallFidelity.row_keys()
    assert all(type(value) is float for value in row.values())
    assert row["cycles"] == fid.cycles
    assert row["entrained"] == 0.0
    assert row["legs_entrained"] == 3.0
    for prefix, values in fields.items():
        for i, leg in enumerate(LEGS):
            assert row[f"{prefix}_{leg}"] == values[i]
    assert row["lag_error_LH"] == pytest.approx(0.25, abs=ONE_SAMPLE)
    assert row["duty_RF"] == pytest.approx(DUTIES[3], abs=1.0 / t.size)
    assert row["max_abs_lag_error_cycles"] == abs(fid.lag_error[1])
    perfect = footfall_fidelity(*episode()[:3], TROT).as_row()
    assert perfect["entrained"] == 1.0
    assert perfect["legs_entrained"] == 4.0
    assert perfect["max_abs_lag_error_cycles"] == pytest.approx(0.0, abs=1e-9)


def test_debounce_closes_short_gaps_and_drops_short_touches():
    # A short run at either end stays; interior gaps of <= 2 close, then touches of <= 2 go.
    leg = np.array([bit == "1" for bit in "11000010000111101110011100001"])
    want = np.array([bit == "1" for bit in "11000000000111111111111100001"])
    n = leg.size
    contacts = np.column_stack([leg, np.ones(n, bool), np.zeros(n, bool), leg[::-1]])
    out = debounce_contacts(contacts.astype(int), 2)  # 0/1 logs are accepted
    assert out.dtype == bool
    np.testing.assert_array_equal(out, np.column_stack([want, np.ones(n), np.zeros(n), want[::-1]]))
    want_1 = want.copy()
    want_1[19:21] = False  # a 2-sample gap outlasts max_run_samples=1
    np.testing.assert_array_equal(debounce_contacts(contacts, 1)[:, 0], want_1)
    off = debounce_contacts(contacts, 0)
    np.testing.assert_array_equal(off, contacts)
    assert off is not contacts
    with pytest.raises(ValueError, match=r"contacts has shape \(29, 2\)"):
        debounce_contacts(contacts[:, :2], 2)


@pytest.mark.parametrize(("debounce_s", "samples"), [(0.06, 3), (0.05, 2), (0.01, 0), (0.0, 0)])
def test_debounce_samples_counts_whole_control_steps(debounce_s, samples):
    assert debounce_samples(DT_S, debounce_s) == samples


def test_a_custom_table_with_lf_off_zero_is_judged_by_its_lags_behind_lf():
    shifted = {leg: (phase + 0.3) % 1.0 for leg, phase in TROT.items()}
    t, contacts, phase, _ = episode(phases=shifted)
    fid = footfall_fidelity(t, contacts, phase, shifted)
    np.testing.assert_allclose(fid.lag_error, 0.0, atol=1e-9)
    assert fid.entrained


def test_cycles_until_entrained_counts_the_messy_cycles_after_a_switch():
    t, contacts, phase, cycle = episode()
    # for the first 6 cycles after the switch at t = 2 s the hind feet land at pace's lags
    pace = episode(phases={"LF": 0.0, "LH": 0.0, "RH": 0.5, "RF": 0.5})[1]
    messy = (t >= 2.0) & (cycle < PHASE0 + 2.0 * F_HZ + 6.0)
    contacts[messy] = pace[messy]
    cycles = cycles_until_entrained(t, contacts, phase, TROT, 2.0, 20.0, window_cycles=3)
    assert cycles == pytest.approx(6.0, abs=1.0)
    assert cycles_until_entrained(*episode()[:3], TROT, 2.0, 20.0) == 0.0
    # never entrained before the segment ends
    assert math.isnan(cycles_until_entrained(t, contacts, phase, TROT, 2.0, 7.0))
    # the same contacts are judged against the gait they do follow
    assert (
        cycles_until_entrained(t, contacts, phase, {"LF": 0.0, "LH": 0.0, "RH": 0.5, "RF": 0.5}, 2.0, 7.0)
        == 0.0
    )


def test_cycle_starts_fall_on_whole_cycles_and_the_table_ticks_on_each_legs_lag():
    t, contacts, phase, _ = episode()
    starts = cycle_starts(t, phase)
    # the phase is PHASE0 + F_HZ t cycles: whole cycle k is reached at t = (k - PHASE0) / F_HZ
    np.testing.assert_allclose(starts, (np.arange(1, starts.size + 1) - PHASE0) / F_HZ, atol=1e-9)
    assert starts.size == 20  # cycles 1..20 of 0.137..20.117
    fid = footfall_fidelity(t, contacts, phase, TROT)
    table = [TROT[leg] for leg in LEGS]
    ticks = table_touchdowns(fid, starts, table)
    assert [tick.size for tick in ticks] == [starts.size + 1] * 4  # and one cycle before the first
    # a trot's diagonal pairs land together, half a cycle apart, at LF's measured touchdown phase
    np.testing.assert_allclose(ticks[0], ticks[2])
    np.testing.assert_allclose(ticks[1] - ticks[0], 0.5 / F_HZ)
    np.testing.assert_allclose(
        circular_distance(PHASE0 + F_HZ * ticks[0], fid.touchdown_phase[0]), 0.0, atol=1e-9
    )
    # no phase (direct mode), a phase that stands still, or no verdict: nothing to tick
    assert cycle_starts(t, np.full(t.shape, np.nan)).size == 0
    assert cycle_starts(t, np.zeros(t.shape)).size == 0
    assert all(tick.size == 0 for tick in table_touchdowns(None, starts, table))


def test_footfall_marks_are_the_debounced_bars_the_verdict_the_cycle_lines_and_the_ticks():
    t, contacts, phase, _ = episode()
    chattering = contacts.copy()
    chattering[101, 0] = not chattering[101, 0]  # one 20 ms flicker, under the 40 ms debounce
    trace = EpisodeTrace(t, np.zeros_like(t), np.zeros_like(t), np.zeros_like(t), chattering,
                         np.zeros_like(t), np.zeros_like(t), phase, False)  # fmt: skip
    table = [TROT[leg] for leg in LEGS]
    marks = footfall_marks(trace, table, DT_S, warmup_s=2.0)
    np.testing.assert_array_equal(marks.stance, debounce_contacts(chattering, debounce_samples(DT_S, 0.04)))
    assert marks.stance[101, 0] == contacts[101, 0]  # the flicker is gone from the bars
    assert marks.fidelity is not None and marks.fidelity.entrained
    fid = footfall_fidelity(
        t, chattering, phase, TROT, warmup_s=2.0, debounce_samples=debounce_samples(DT_S, 0.04)
    )
    assert marks.fidelity.as_row() == pytest.approx(fid.as_row(), nan_ok=True)
    np.testing.assert_array_equal(marks.cycle_starts, cycle_starts(t, phase))
    for got, want in zip(
        marks.table_touchdowns, table_touchdowns(fid, marks.cycle_starts, table), strict=True
    ):
        np.testing.assert_array_equal(got, want)
    # no generator (direct mode): bars, but no verdict, no cycle lines and no ticks
    direct = footfall_marks(
        EpisodeTrace(**{**trace.__dict__, "oscillator_phase_rad": np.full(t.shape, np.nan)}), table, DT_S, 2.0
    )
    assert direct.fidelity is None and direct.cycle_starts.size == 0
    assert all(tick.size == 0 for tick in direct.table_touchdowns)
