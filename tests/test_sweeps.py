"""Parameter sweeps: rows per episode, g only acts in transients, r0 scales the stride, plots and the script."""

import math

import numpy as np
import pytest

from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.mapping import MAPPING_FILE, HipMapping
from cpg_env.lab.sweeps import (
    CSV_COLUMNS,
    check_sweep,
    summarize_sweep,
    sweep,
    sweep_markdown,
    write_sweep_csv,
)
from cpg_env.viz.plots import sweep_figure

FIXED_TROT = {"mapping": HipMapping(0.3449, 0.8583, 0.5025, 0.2894, -0.2427), "frequency_hz": 1.8231}
"""A tuned trot (entrained at 0.81 m/s), pinned so the energy tests do not move with mapping.yaml."""


def test_one_row_per_gait_value_and_seed_in_order():
    mass_kg = CPGQuadEnv().robot.total_mass_kg
    rows = sweep(["trot", "pace"], "frequency_hz", [0.8, 1.2], seeds=[0, 1], episode_s=1.0)
    assert [(r["gait"], r["value"], r["seed"]) for r in rows] == [
        (g, v, s) for g in ("trot", "pace") for v in (0.8, 1.2) for s in (0, 1)
    ]
    for row in rows:
        assert set(CSV_COLUMNS) <= set(row)
        assert row["frequency_hz"] == row["value"]
        assert row["energy_j"] > 0
        assert row["duration_s"] == pytest.approx(1.0)
        if row["distance_m"] > 0:
            assert row["cost_of_transport"] == pytest.approx(
                row["energy_j"] / (mass_kg * 9.81 * row["distance_m"]), rel=0.01
            )
        else:
            assert math.isinf(row["cost_of_transport"])


def test_g_only_matters_in_transients():
    # Settled on its limit cycle, the CPG never lets the convergence rate act: identical episodes.
    rows = sweep(
        ["trot"], "g", [0.5, 5.0, 50.0], seeds=[0], episode_s=2.0, env_kwargs={"cpg_start": "settled"}
    )
    speeds = [r["speed_m_s"] for r in rows]
    assert max(speeds) - min(speeds) < 1e-6


def test_g_sweep_starts_cold_so_a_slow_oscillator_spends_less_energy_growing():
    # From the seed's cold start the hips swing at amplitude ~ r(t), which reaches r0 at rate g.
    slow, fast = sweep(["trot"], "g", [0.5, 20.0], seeds=[0], episode_s=2.0, env_kwargs=FIXED_TROT)
    assert slow["energy_j"] < 0.7 * fast["energy_j"]


def test_r0_scales_the_hip_amplitude_and_so_the_energy():
    rows = sweep(["trot"], "r0", [0.25, 1.0], seeds=[0], episode_s=2.0, env_kwargs=FIXED_TROT)
    small, full = rows
    assert small["energy_j"] < 0.6 * full["energy_j"]


def test_pool_gives_the_serial_rows():
    args = (["bound"], "frequency_hz", [1.0, 1.5], [0], 1.0)
    np.testing.assert_equal(sweep(*args, workers=2), sweep(*args, workers=1))  # nan == nan here


@pytest.mark.parametrize(
    ("param", "values", "named"),
    [
        ("omega", [1.0], "'omega'"),
        ("r0", [1.0, -0.5], "-0.5"),
        ("g", [math.nan], "nan"),
        ("frequency_hz", [], "at least one"),
    ],
)
def test_bad_sweeps_raise_naming_the_value(param, values, named):
    with pytest.raises(ValueError, match=named):
        check_sweep(param, values)


def test_unknown_gait_raises_naming_it():
    with pytest.raises(ValueError, match="'amble'"):
        sweep(["amble"], "r0", [1.0])


def fake_rows():
    rows = []
    for value, speeds, cots in ((1.0, [0.1, 0.3], [2.0, 4.0]), (2.0, [-0.1, 0.2], [math.inf, 3.0])):
        for seed, (v, c) in enumerate(zip(speeds, cots, strict=True)):
            rows.append(
                {
                    "gait": "trot",
                    "param": "frequency_hz",
                    "value": value,
                    "seed": seed,
                    "frequency_hz": value,
                    "speed_m_s": v,
                    "distance_m": v * 10,
                    "duration_s": 10.0,
                    "fell": seed == 1 and value == 2.0,
                    "termination_reason": "",
                    "energy_j": 1.0,
                    "cost_of_transport": c,
                    "entrained": value == 1.0 or seed == 0,
                    "legs_entrained": 4 if value == 1.0 or seed == 0 else 2,
                    "max_abs_lag_error_cycles": 0.02,
                }
            )
    return rows


def test_summary_is_mean_and_std_over_seeds_leaving_out_infinite_cot():
    first, second = summarize_sweep(fake_rows())
    assert (first.value, first.speed_mean_m_s, first.speed_std_m_s) == (
        1.0,
        pytest.approx(0.2),
        pytest.approx(0.1),
    )
    assert first.cot_mean == pytest.approx(3.0) and first.cot_std == pytest.approx(1.0)
    assert second.n_no_progress == 1 and second.cot_mean == pytest.approx(3.0) and second.cot_std == 0.0
    assert second.n_fell == 1
    assert (first.n_entrained, second.n_entrained) == (2, 1)
    assert "| trot | 2 | 0.050 ± 0.150 | 1/2 | 3.00 ± 0.00 | 1/2 | 1 |" in sweep_markdown(
        [first, second], "frequency_hz"
    )


def test_figure_and_csv_are_written(tmp_path):
    points = summarize_sweep(fake_rows())
    fig = sweep_figure(points, "frequency_hz", 10.0)
    assert "ω = 2πf" in fig.get_suptitle()
    assert [len(ax.child_axes) for ax in fig.axes] == [1, 1]  # both panels carry an ω axis on top
    fig.savefig(tmp_path / "sweep.png")
    assert (tmp_path / "sweep.png").stat().st_size > 10_000
    path = write_sweep_csv(fake_rows(), tmp_path / "sweep.csv")
    assert path.read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    assert "transients" in sweep_figure(points, "g").get_suptitle()
    assert "scale · r0" in sweep_figure(points, "r0").get_suptitle()


def test_sweep_script_writes_csv_md_and_png(tmp_path, load_script):
    script = load_script("sweep_params")
    before = MAPPING_FILE.read_text()
    argv = [
        "--gaits",
        "trot",
        "--param",
        "r0",
        "--values",
        "0.5",
        "1.0",
        "--seeds",
        "2",
        "--episode-s",
        "1",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
    ]
    assert script.main(argv) == 0
    for name in ("sweep_r0.csv", "sweep_r0.md", "sweep_r0.png", "command.txt"):
        assert (tmp_path / name).is_file()
    assert len((tmp_path / "sweep_r0.csv").read_text().splitlines()) == 1 + 2 * 2
    assert np.isfinite(float((tmp_path / "sweep_r0.csv").read_text().splitlines()[1].split(",")[5]))
    assert MAPPING_FILE.read_text() == before
