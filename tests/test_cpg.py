"""The CPG network: the seed's equations, solved exactly, with measured lags and amplitudes."""

import math

import numpy as np
import pytest

from cpg_env.core import cpg
from cpg_env.core.gaits import LEGS, gait_names, phase_vector, resolve_gait

ALL_GAITS = gait_names()


def circular_difference(a, b):
    """Signed difference a - b in cycles, wrapped to [-0.5, 0.5)."""
    return (np.asarray(a) - np.asarray(b) + 0.5) % 1.0 - 0.5


def test_nine_default_gaits_are_in_the_table():
    assert set(ALL_GAITS) == {
        "walk_lateral", "walk_diagonal", "trot", "pace", "bound", "pronk",
        "transverse_gallop", "rotary_gallop", "canter",
    }  # fmt: skip


@pytest.mark.parametrize(
    ("gait", "lags"),
    [
        ("trot", (0.5, 0.5, 0.5)),
        ("transverse_gallop", (0.5, 0.1, 0.5)),  # the seed's worked example
        ("pace", (0.0, 0.5, 0.0)),
        ("walk_lateral", (0.75, 0.5, 0.25)),
    ],
)
def test_chain_lags_follow_the_seed_wrap_rule(gait, lags):
    np.testing.assert_allclose(resolve_gait(gait).chain_lags, lags, atol=1e-12)


@pytest.mark.parametrize("gait", ALL_GAITS)
def test_settled_legs_lag_by_the_table_at_amplitude_r0(gait):
    t, y = cpg.simulate(gait, 20.0, 0.002, frequency_hz=1.3, r0=0.7, start="cold")
    settled = t > 15.0
    lags, amplitude = cpg.measure_lags(t[settled], y[settled][:, cpg.LEG_NEURONS], frequency_hz=1.3)
    assert np.abs(circular_difference(lags, phase_vector(gait))).max() < 1e-4
    np.testing.assert_allclose(amplitude, 0.7, rtol=1e-4)


@pytest.mark.parametrize("gait", ALL_GAITS)
def test_settled_start_is_on_the_limit_cycle_from_t0(gait):
    t, y = cpg.simulate(gait, 2.0, 0.001, start="settled")
    lags, amplitude = cpg.measure_lags(t, y[:, cpg.LEG_NEURONS], frequency_hz=1.0)
    assert np.abs(circular_difference(lags, phase_vector(gait))).max() < 1e-9
    np.testing.assert_allclose(amplitude, 1.0, rtol=1e-9)
    # LF = r0 sin(2 pi f t): the same clock as the procedural sine gait
    np.testing.assert_allclose(y[:, 0], np.sin(2 * np.pi * t), atol=1e-9)


@pytest.mark.parametrize("gait", ALL_GAITS)
def test_exact_method_matches_radau_reference_from_cold_start(gait):
    t, y = cpg.simulate(gait, 10.0, 0.01, start="cold")
    _, reference = cpg.simulate(gait, 10.0, 0.01, start="cold", method="radau", rtol=1e-10, atol=1e-12)
    legs = list(cpg.LEG_NEURONS)
    assert np.abs(y[:, legs] - reference[:, legs]).max() < 1e-6 * 1.0


def test_rk45_path_agrees_with_exact():
    t, y = cpg.simulate("transverse_gallop", 5.0, 0.01, method="rk45", rtol=1e-10, atol=1e-12)
    _, exact = cpg.simulate("transverse_gallop", 5.0, 0.01)
    assert np.abs(y - exact).max() < 1e-7


@pytest.mark.parametrize("gait", ["pace", "pronk", "bound", "trot"])
def test_zero_lag_is_exactly_zero_phase_difference(gait):
    t, y = cpg.simulate(gait, 5.0, 0.005, start="cold")
    table = phase_vector(gait)
    for leg in range(1, 4):
        if table[leg] == table[leg - 1]:  # a zero-lag chain between consecutive legs
            a, b = cpg.LEG_NEURONS[leg - 1], cpg.LEG_NEURONS[leg]
            assert np.array_equal(y[:, a], y[:, b]) or np.abs(y[:, a] - y[:, b]).max() < 1e-12


def test_seed_zero_lag_substitution_gives_a_small_nonzero_lag():
    t, y = cpg.simulate("pace", 10.0, 0.001, start="settled", zero_lag="seed")
    lags, _ = cpg.measure_lags(t, y[:, cpg.LEG_NEURONS], frequency_hz=1.0)
    # LF -> LH is 0.001 cycle; RH and RF lag a further 0.5 and 0.001
    np.testing.assert_allclose(lags, [0.0, 0.001, 0.501, 0.502], atol=1e-9)


@pytest.mark.parametrize("zero_lag", ["exact", "seed"])
@pytest.mark.parametrize("gait", ["pace", "pronk", "bound"])
def test_stiff_gaits_are_stable_at_a_50ms_step(gait, zero_lag):
    t, y = cpg.simulate(gait, 10.0, 0.05, start="cold", zero_lag=zero_lag)
    _, fine = cpg.simulate(gait, 10.0, 0.001, start="cold", zero_lag=zero_lag)
    assert np.all(np.isfinite(y))
    assert np.abs(y - fine[::50]).max() < 1e-9


def test_oscillator_converges_to_r0_at_rate_g():
    for g in (1.0, 5.0):
        t, y = cpg.simulate("trot", 3.0, 0.01, g=g, r0=1.5, start="cold")
        r = np.hypot(y[:, 0], y[:, 1])
        # polar form: r(t) = r0 + (r(0) - r0) e^{-g t}
        np.testing.assert_allclose(r, 1.5 + (0.1 - 1.5) * np.exp(-g * t), atol=1e-10)


def test_larger_g_reaches_the_limit_cycle_sooner():
    def time_to_95_percent(g):
        t, y = cpg.simulate("trot", 5.0, 0.001, g=g, r0=1.5, start="cold")
        r = np.hypot(y[:, 0], y[:, 1])
        return t[np.argmax(r >= 0.95 * 1.5)]

    fast, slow = time_to_95_percent(5.0), time_to_95_percent(1.0)
    assert fast < slow / 4


def test_single_neuron_asked_for_60_degrees_lags_one_sixth_cycle_at_unit_gain():
    # One neuron (tau, k) for phi = 60 degrees, driven by the settled oscillator's y0.
    omega = 2 * np.pi
    tau = math.tan(math.radians(60)) / omega
    k = math.sqrt(1 + tau**2 * omega**2)
    dt = 1e-4
    t = np.arange(0.0, 8.0, dt)
    u = np.sin(omega * t)
    # exact zero-order-hold-free update for a first-order lag driven by a sinusoid
    y = np.zeros_like(t)
    decay = math.exp(-dt / tau)
    for n in range(1, len(t)):  # trapezoidal input over each tiny step
        y[n] = decay * y[n - 1] + (1 - decay) * k * 0.5 * (u[n] + u[n - 1])
    settled = t > 4.0
    lags, amplitude = cpg.measure_lags(t[settled], np.column_stack([u, y])[settled], frequency_hz=1.0)
    assert abs(lags[1] - 1 / 6) < 1e-3
    assert abs(amplitude[1] - 1.0) < 1e-3


def test_chain_neuron_constants_match_the_seed_formula():
    params = cpg.CPGParams.for_gait("transverse_gallop", frequency_hz=2.0)
    (tau12, k12), (tau23, k23), _ = params.chain_constants()
    omega = 4 * np.pi
    assert tau12 == pytest.approx(math.tan(0.5 * 2 * np.pi / 4) / omega)
    assert k12 == pytest.approx(math.sqrt(1 + tau12**2 * omega**2))
    assert tau23 == pytest.approx(math.tan(0.1 * 2 * np.pi / 4) / omega)


def test_time_grid_includes_zero_and_duration():
    t, y = cpg.simulate("trot", 1.05, 0.1)
    assert t[0] == 0.0 and t[-1] == 1.05 and y.shape == (len(t), 14)
    np.testing.assert_allclose(np.diff(t)[:-1], 0.1)
    _, fine = cpg.simulate("trot", 1.05, 0.05)
    np.testing.assert_allclose(y[-1], fine[-1], atol=1e-12)


def test_stepper_matches_bulk_simulation_substep_for_substep():
    net = cpg.CPG("rotary_gallop", frequency_hz=1.7)
    net.reset("cold")
    states = np.concatenate([net.advance_states(0.02, 10) for _ in range(100)])
    _, bulk = cpg.simulate("rotary_gallop", 2.0, 0.002, frequency_hz=1.7, start="cold")
    np.testing.assert_allclose(states, bulk[1:], atol=1e-12)
    assert net.t == pytest.approx(2.0)


def test_stepper_rk45_path_agrees_with_exact():
    exact, slow = cpg.CPG("bound"), cpg.CPG("bound", method="rk45", rtol=1e-10, atol=1e-12)
    exact.reset("cold"), slow.reset("cold")
    for _ in range(25):
        a, b = exact.advance(0.02, 4), slow.advance(0.02, 4)
    np.testing.assert_allclose(a, b, atol=1e-7)


def _switch_run(first, second, switch_s=4.0, total_s=14.0, dt=0.002):
    net = cpg.CPG(first)
    net.reset("settled")
    n_before = round(switch_s / dt)
    before = net.advance_states(switch_s, n_before)
    net.set_gait(second)
    after = net.advance_states(total_s - switch_s, round((total_s - switch_s) / dt))
    return np.concatenate([before, after]), n_before


@pytest.mark.parametrize(
    ("first", "second"),
    [("walk_lateral", "trot"), ("trot", "pace"), ("pace", "trot"), ("pronk", "transverse_gallop"),
     ("rotary_gallop", "pronk"), ("bound", "canter")],
)  # fmt: skip
def test_gait_switch_keeps_outputs_continuous_and_settles_on_new_lags(first, second):
    # continuity: the change across the switch shrinks with the step, as it cannot for a jump
    steps = {}
    for dt in (0.002, 0.0005):
        states, n_before = _switch_run(first, second, dt=dt)
        legs = cpg.CPG.legs(states)
        steps[dt] = np.abs(legs[n_before] - legs[n_before - 1]).max()
    assert steps[0.002] < 0.05
    assert steps[0.0005] < 0.3 * steps[0.002]
    # settled on the new lags by 6 cycles after the switch
    states, _ = _switch_run(first, second)
    legs = cpg.CPG.legs(states)
    t = 0.002 * np.arange(1, len(states) + 1)
    late = t > 10.0
    lags, amplitude = cpg.measure_lags(t[late], legs[late], frequency_hz=1.0)
    assert np.abs(circular_difference(lags, phase_vector(second))).max() < 1e-3
    np.testing.assert_allclose(amplitude, 1.0, rtol=1e-3)


def test_frequency_change_keeps_outputs_continuous():
    net = cpg.CPG("trot")
    net.reset("settled")
    before = net.advance_states(1.0, 500)
    net.set_params(frequency_hz=2.0)
    after = net.advance_states(5.0, 2500)
    legs = cpg.CPG.legs(np.concatenate([before, after]))
    assert np.abs(legs[500] - legs[499]).max() < 0.03
    lags, amplitude = cpg.measure_lags(np.arange(1000) * 0.002, legs[-1000:], frequency_hz=2.0)
    assert np.abs(circular_difference(lags, phase_vector("trot"))).max() < 1e-3


def test_custom_phase_table_is_accepted_like_a_name():
    table = {"LF": 0.0, "LH": 0.3, "RH": 0.55, "RF": 0.8}
    t, y = cpg.simulate(table, 3.0, 0.002, start="settled")
    lags, _ = cpg.measure_lags(t, y[:, cpg.LEG_NEURONS], frequency_hz=1.0)
    np.testing.assert_allclose(lags, [0.0, 0.3, 0.55, 0.8], atol=1e-9)


def test_explicit_start_array_is_used_as_given():
    start = np.linspace(0.1, 1.4, 14)
    t, y = cpg.simulate("trot", 0.1, 0.01, start=start)
    np.testing.assert_array_equal(y[0], start)


def test_measure_lags_estimates_frequency_when_not_given():
    t = np.linspace(0.0, 5.0, 5001)
    legs = np.column_stack([np.sin(2 * np.pi * 1.7 * t - 2 * np.pi * p) for p in (0.0, 0.25, 0.5, 0.75)])
    lags, amplitude = cpg.measure_lags(t, legs)
    np.testing.assert_allclose(lags, [0.0, 0.25, 0.5, 0.75], atol=1e-3)
    np.testing.assert_allclose(amplitude, 1.0, atol=1e-3)


# --- bad input ------------------------------------------------------------------------------


def test_unknown_gait_lists_the_valid_names():
    with pytest.raises(ValueError, match=r"unknown gait 'gallop'.*'canter'.*'trot'"):
        cpg.simulate("gallop", 1.0, 0.01)


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"LF": 0.0, "LH": 0.5, "RH": 0.0}, r"missing legs \['RF'\]"),
        ({"LF": 0.0, "LH": float("nan"), "RH": 0.0, "RF": 0.5}, r"phase of LH must be finite, got nan"),
        ({"LF": 0, "LH": 0.5, "RH": 0, "RF": 0.5, "XX": 1}, r"unknown keys \['XX'\]"),
        ({"LF": 0, "LH": "half", "RH": 0, "RF": 0.5}, r"phase of LH must be a number.*'half'"),
        ({"LF": 0, "LH": True, "RH": 0, "RF": 0.5}, r"phase of LH must be a number of cycles, got bool True"),
        (
            {"LF": 0, "LH": "0.5", "RH": 0, "RF": 0.5},
            r"phase of LH must be a number of cycles, got str '0.5'",
        ),
        ([0.0, 0.5, 0.0, 0.5], r"a gait must be a name \(one of \[.*'trot'.*\]\) or a mapping of \['LF'"),
    ],
)
def test_bad_phase_table_is_rejected_naming_the_value(table, match):
    with pytest.raises(ValueError, match=match):
        cpg.simulate(table, 1.0, 0.01)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"frequency_hz": 0.0}, r"frequency_hz must be a positive finite number, got 0.0"),
        ({"frequency_hz": float("inf")}, r"frequency_hz .* got inf"),
        ({"g": -1.0}, r"g must be a positive finite number, got -1.0"),
        ({"r0": float("nan")}, r"r0 .* got nan"),
        ({"dt": 0.0}, r"dt must be a positive finite number, got 0.0"),
        ({"dt": -0.01}, r"dt .* got -0.01"),
        ({"start": "warm"}, r"start must be one of \('cold', 'settled'\).*'warm'"),
        ({"start": np.zeros(13)}, r"14 finite values.*shape \(13,\)"),
        ({"method": "euler"}, r"method must be one of \('exact', 'rk45', 'radau'\), got 'euler'"),
        ({"zero_lag": "approx"}, r"zero_lag must be one of \('exact', 'seed'\), got 'approx'"),
        ({"frequency_hz": 1e300}, r"frequency_hz must be at most 10 Hz, got 1e\+300"),
        ({"g": 1e50}, r"g must be at most 1e\+06 1/s, got 1e\+50"),
        ({"duration": 1e20, "dt": 1e19}, r"dt=1e\+19 s spans 1e\+19 cycles at 1 Hz; a step may span at most"),
        ({"frequency_hz": True}, r"frequency_hz must be a positive finite number, got bool True"),
        ({"g": "5"}, r"g must be a positive finite number, got str '5'"),
        ({"duration": True}, r"duration must be a positive finite number, got bool True"),
        ({"start": ["a"] * 14}, r"an explicit start must be an array of real numbers, got dtype <U1"),
        ({"start": [True] * 14}, r"an explicit start must be an array of real numbers, got dtype bool"),
        ({"method": "rk45", "rtol": math.nan}, r"rtol must be a positive finite number, got nan"),
        ({"method": "radau", "atol": "1e-9"}, r"atol must be a positive finite number, got str '1e-9'"),
    ],
)
def test_bad_parameters_are_rejected_naming_the_value(kwargs, match):
    args = {"gait": "trot", "duration": 1.0, "dt": 0.01} | kwargs
    with pytest.raises(ValueError, match=match):
        cpg.simulate(**args)


def test_oscillator_at_rest_point_is_rejected():
    with pytest.raises(ValueError, match=r"\(y0, y1\) = \(0, 0\)"):
        cpg.simulate("trot", 1.0, 0.01, start=np.zeros(14))


def test_stepper_rejects_bad_steps_and_parameters():
    net = cpg.CPG("trot")
    with pytest.raises(ValueError, match="duration must be a positive"):
        net.advance(0.0, 10)
    with pytest.raises(ValueError, match="n_substeps must be a positive integer, got 0"):
        net.advance(0.02, 0)
    with pytest.raises(ValueError, match=r"unknown CPG parameters \['omega'\]"):
        net.set_params(omega=3.0)
    with pytest.raises(ValueError, match="frequency_hz must be a positive finite number, got -2"):
        net.set_params(frequency_hz=-2)
    with pytest.raises(ValueError, match=r"frequency_hz must be at most 10 Hz, got 1e\+300"):
        net.set_params(frequency_hz=1e300)
    with pytest.raises(ValueError, match="duration must be a positive finite number of seconds, got True"):
        net.advance(True, 10)
    with pytest.raises(ValueError, match="n_substeps must be a positive integer, got True"):
        net.advance(0.02, True)
    with pytest.raises(ValueError, match=r"delta_rad must be a finite angle in rad, got str '0\.5'"):
        net.shift_phase("0.5")
    with pytest.raises(ValueError, match=r"phase_rad must be a finite angle in rad, got nan"):
        net.reset(phase_rad=math.nan)
    with pytest.raises(ValueError, match=r"rtol must be a positive finite number, got nan"):
        cpg.CPG("trot", method="rk45", rtol=math.nan)
    with pytest.raises(ValueError, match=r"duration / n_substeps=5e\+19 s spans 5e\+19 cycles"):
        net.advance(1e20, 2)
    with pytest.raises(
        ValueError, match=r"chain_lags must be three lags in \[0, 1\) cycles, got \(True, 0\.0, 0\.0\)"
    ):
        cpg.CPGParams((True, 0.0, 0.0))


def test_the_highest_frequency_rate_and_step_stay_finite_and_on_the_limit_cycle():
    _, y = cpg.simulate("trot", 1.0, 0.001, frequency_hz=cpg.MAX_FREQUENCY_HZ, g=cpg.MAX_G_PER_S)
    assert np.all(np.isfinite(y))
    net = cpg.CPG("trot")
    legs = net.advance(cpg.MAX_STEP_CYCLES, 1)  # a million cycles at 1 Hz, in one step
    np.testing.assert_allclose(np.hypot(*net.state[:2]), 1.0, rtol=1e-8)
    assert np.all(np.abs(legs) <= 1.0 + 1e-8)


@pytest.mark.parametrize(
    ("t", "legs", "frequency_hz", "match"),
    [
        (np.linspace(0, 1, 100), np.full((100, 4), np.nan), 1.0, r"t and legs must be finite"),
        (np.linspace(1, 0, 100), np.zeros((100, 4)), 1.0, r"t must be strictly increasing"),
        (np.linspace(0, 1, 100), "abc", 1.0, r"legs must be an array of real numbers, got dtype <U3"),
        (np.linspace(0, 1, 2), np.zeros((2, 4)), 1.0, r"t must be one row of at least 3 sample times"),
        (np.linspace(0, 1, 100), np.zeros(100), 1.0, r"legs must be \(N, n_legs\)"),
        (
            np.linspace(0, 1, 100),
            np.zeros((100, 4)),
            "1",
            r"frequency_hz must be a positive finite number, got str '1'",
        ),
    ],
)
def test_measure_lags_refuses_samples_it_cannot_fit(t, legs, frequency_hz, match):
    with pytest.raises(ValueError, match=match):
        cpg.measure_lags(t, legs, frequency_hz)


def test_legs_are_in_chain_order():
    assert LEGS == ("LF", "LH", "RH", "RF")
    assert cpg.LEG_NEURONS == (0, 5, 9, 13)


@pytest.mark.parametrize(
    ("first", "second", "max_cycles"),
    [
        ("walk_lateral", "trot", 5.5),
        ("trot", "walk_diagonal", 9.0),
        ("trot", "pronk", 2.0),
        ("bound", "pace", 3.5),
    ],
)
def test_switch_settles_within_the_documented_number_of_cycles(first, second, max_cycles):
    cycles = cpg.switch_settling_cycles(first, second, substeps_per_cycle=100)
    assert 0.0 < cycles <= max_cycles
