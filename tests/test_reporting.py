"""The results tables and CSV files: cells, columns, grouped and per-row tables, and the project's tables."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from cpg_env.batch.tables import (
    MISSING,
    Column,
    cell,
    column,
    count,
    formatted,
    from_row,
    group_rows,
    markdown_table,
    mean_std,
    per_leg,
    value,
    values,
    write_csv,
)
from cpg_env.lab.benchmark import BENCHMARK_COLUMNS
from cpg_env.lab.metrics import LEGS
from cpg_env.lab.transitions import transitions_markdown, transitions_summary_markdown

ROWS = [
    {"gait": "trot", "agent": "cpg", "speed": 0.1, "fell": True},
    {"gait": "trot", "agent": "cpg", "speed": 0.3, "fell": False},
    {"gait": "pace", "agent": "sine", "speed": -0.1, "fell": False},
]
COLUMNS = (Column("speed", mean_std("speed", 3)), Column("fell", count("fell")))


# --- cells -------------------------------------------------------------------------------------


def test_cell_rounds_floats_and_marks_what_was_not_measured():
    assert cell(0.12345) == "0.123" and cell(0.12345, 1) == "0.1" and cell(np.float32(2.5)) == "2.500"
    assert cell(math.nan) == MISSING and cell(None) == MISSING
    assert cell(True) == "yes" and cell(np.bool_(False)) == "no"
    assert cell(3) == "3" and cell("trot") == "trot"


def test_values_reads_a_missing_key_or_none_as_nan():
    found = values([{"x": 1}, {"x": None}, {}, {"x": True}], "x")
    assert found.dtype == float
    np.testing.assert_array_equal(found, [1.0, math.nan, math.nan, 1.0])


def test_mean_std_over_a_group():
    rows = [{"x": 1.0}, {"x": 3.0}, {"x": math.nan}]
    assert mean_std("x")(rows) == "2.00 ± 1.00"  # nan left out, population std
    assert mean_std("x", 3)(rows[:1]) == "1.000"  # one value: no spread to show
    assert mean_std("x")([{"x": math.nan}, {}]) == MISSING
    assert mean_std("x")([]) == MISSING


def test_mean_std_counts_infinities_instead_of_averaging_them():
    assert mean_std("x")([{"x": 5.0}, {"x": math.inf}, {"x": 7.0}]) == "6.00, inf ×1"
    assert mean_std("x")([{"x": math.inf}, {"x": -math.inf}, {"x": math.nan}]) == "inf ×2"


def test_count_shows_how_many_rows_are_true():
    assert count("fell")(ROWS) == "1/3"
    assert count("ok")([{"ok": 1.0}, {"ok": math.nan}, {"ok": 1.0}, {}]) == "2/4"  # unmeasured is not true
    assert count("ok")([]) == "0/0"


def test_per_leg_shows_each_legs_mean_and_marks_a_leg_without_figures():
    rows = [{"d_LF": 0.5, "d_LH": 0.25, "d_RF": math.inf}, {"d_LF": 0.7, "d_LH": math.nan}]
    assert per_leg("d", LEGS)(rows) == "0.60/0.25/–/–"
    assert per_leg("d", ("LF",), decimals=1)(rows) == "0.6"


def test_row_formats_use_the_first_row_of_a_group():
    rows = [{"a": 1.0, "b": 2, "name": "x"}, {"a": 9.0, "b": 9, "name": "y"}]
    assert value("a", 1)(rows) == "1.0" and value("missing")(rows) == MISSING and value("a")([]) == MISSING
    assert formatted("a", "+.2f")(rows) == "+1.00" and formatted("a", ".2f")([{"a": math.nan}]) == "nan"
    assert from_row(lambda r: f"{r['name']}:{r['b']}")(rows) == "x:2"
    assert column("A", "a").header == "A" and column("A", "a", 2).format(rows) == "1.00"


# --- tables ------------------------------------------------------------------------------------


def test_group_rows_keeps_first_seen_order():
    groups = group_rows([*ROWS, {"gait": "trot", "agent": "sine"}], ("gait", "agent"))
    assert list(groups) == [("trot", "cpg"), ("pace", "sine"), ("trot", "sine")]
    assert [len(g) for g in groups.values()] == [2, 1, 1]


def test_a_table_has_a_line_per_row_or_per_group():
    per_row = markdown_table(ROWS, (column("gait", "gait"), *COLUMNS)).splitlines()
    assert per_row == [
        "| gait | speed | fell |",
        "|---|---|---|",
        "| trot | 0.100 | 1/1 |",
        "| trot | 0.300 | 0/1 |",
        "| pace | -0.100 | 0/1 |",
    ]
    grouped = markdown_table(ROWS, COLUMNS, group_keys=("gait", "agent")).splitlines()
    assert grouped == [
        "| gait | agent | speed | fell |",
        "|---|---|---|---|",
        "| trot | cpg | 0.200 ± 0.100 | 1/2 |",
        "| pace | sine | -0.100 | 0/1 |",
    ]
    assert markdown_table([], COLUMNS) == "| speed | fell |\n|---|---|"


def test_benchmark_table_has_a_line_per_gait_and_agent_and_shows_infinite_cot():
    rows = [
        {"gait": "trot", "agent": "cpg", "mean_speed_m_s": 0.1, "cost_of_transport": 5.0, "fell": 0.0, "entrained": 1.0},
        {"gait": "trot", "agent": "cpg", "mean_speed_m_s": 0.3, "cost_of_transport": math.inf, "fell": 1.0, "entrained": 0.0},
        {"gait": "pace", "agent": "sine", "mean_speed_m_s": -0.1, "cost_of_transport": math.inf, "fell": 0.0, "entrained": 0.0},
    ]  # fmt: skip
    rows[0] |= {f"touchdowns_per_cycle_{leg}": 1.0 for leg in LEGS}
    rows[1] |= {f"touchdowns_per_cycle_{leg}": 2.0 for leg in LEGS}
    table = markdown_table(rows, BENCHMARK_COLUMNS, group_keys=("gait", "agent")).splitlines()
    assert len(table) == 2 + 2
    assert table[0].startswith(
        "| gait | agent | speed (m/s) | turns | fell | entrained | touchdowns/cycle LF/LH/RH/RF |"
    )
    # no heading recorded in these rows: the turns cell says so instead of a number
    assert table[2].startswith("| trot | cpg | 0.200 ± 0.100 | – | 1/2 | 1/2 | 1.50/1.50/1.50/1.50 |")
    assert "5.00, inf ×1" in table[2]
    assert "| inf ×1 |" in table[3] and "| 0/1 | –/–/–/– |" in table[3]


def test_benchmark_table_does_not_count_entrainment_without_a_cpg_cycle():
    # direct hip targets run no CPG: no cycle to count footfalls on, so "–", not "0/2"
    direct = [{"gait": "trot", "agent": "direct", "cycles": math.nan, "entrained": 0.0}] * 2
    cpg = [{"gait": "trot", "agent": "cpg", "cycles": 12.0, "entrained": 1.0}] * 2
    entrained = next(c for c in BENCHMARK_COLUMNS if c.header == "entrained")
    assert entrained.format(direct) == MISSING
    assert entrained.format(cpg) == "2/2"
    assert entrained.format([*cpg, *direct]) == "2/4"


def test_transition_tables_keep_their_headers_and_cells():
    row = {
        "agent": "sine", "switch": 1, "time_s": 5.0, "from": "walk_lateral 1.4 Hz", "to": "trot 1.85 Hz",
        "max_hip_step_at_switch_rad": 0.25, "max_hip_step_ordinary_rad": 0.05, "jump_ratio": 5.0,
        "fell": False, "fell_at_s": math.nan, "speed_before_m_s": 0.1, "speed_after_m_s": 0.2,
        "cycles_to_entrain": math.nan, "segment_speed_before_m_s": 0.3, "segment_speed_after_m_s": 0.4,
    }  # fmt: skip
    header, rule, line = transitions_markdown([row]).splitlines()
    assert header == (
        "| agent | switch | t (s) | from | to | max hip step at switch (rad) | max ordinary step (rad) | ratio | "
        "fell | fell at (s) | speed 1 s before (m/s) | speed 1 s after (m/s) | cycles until entrained | "
        "speed, segment before (m/s) | speed, segment after (m/s) |"
    )
    assert rule == "|" + "---|" * 15
    assert line == (
        "| sine | 1 | 5.000 | walk_lateral 1.4 Hz | trot 1.85 Hz | 0.250 | 0.050 | 5.000 | no | – | 0.100 | "
        "0.200 | – | 0.300 | 0.400 |"
    )
    summary = {
        "agent": "cpg", "switch": 2, "from": "trot 1.85 Hz", "to": "transverse_gallop 2.2 Hz", "time_s": 10.0,
        "episodes": 2, "reached": 2, "fell_after": 1, "entrained_after": 0, "entrained_within": 0,
        "max_hip_step_at_switch_rad": (0.1, 0.01), "max_hip_step_ordinary_rad": (0.05, 0.0),
        "speed_before_m_s": (0.4, 0.1), "speed_after_m_s": (math.nan, math.nan),
        "cycles_to_entrain": (math.nan, math.nan), "segment_speed_before_m_s": (0.5, 0.0),
        "segment_speed_after_m_s": (math.nan, math.nan),
    }  # fmt: skip
    header, rule, line = transitions_summary_markdown([summary]).splitlines()
    assert header == (
        "| agent | switch | from → to | max hip step at switch (rad) | max ordinary step (rad) | "
        "falls after the switch | speed 1 s before (m/s) | speed 1 s after (m/s) | entrained before the next "
        "switch | entrained within 3 cycles | cycles until entrained | speed, segment before (m/s) | "
        "speed, segment after (m/s) |"
    )
    assert rule == "|" + "---|" * 13
    assert line == (
        "| cpg | 2 | trot 1.85 Hz → transverse_gallop 2.2 Hz at 10 s | 0.100 ± 0.010 | 0.050 ± 0.000 | 1/2 | "
        "0.400 ± 0.100 | – | 0/2 | 0/2 | – | 0.500 ± 0.000 | – |"
    )


# --- csv ---------------------------------------------------------------------------------------


def test_write_csv_round_trips_every_key_in_first_seen_order(tmp_path):
    rows = [{"agent": "cpg", "seed": 0, "distance_m": 1.0 / 3.0}, {"agent": "sine", "fell": True, "seed": 1}]
    path = write_csv(rows, tmp_path / "sub" / "rows.csv")
    assert path == tmp_path / "sub" / "rows.csv"
    with path.open() as f:
        reader = csv.DictReader(f)
        back = list(reader)
    assert reader.fieldnames == ["agent", "seed", "distance_m", "fell"]
    assert len(back) == 2
    assert float(back[0]["distance_m"]) == 1.0 / 3.0  # repr round-trips a float exactly
    assert back[0]["fell"] == "" and back[1]["distance_m"] == ""  # a missing column is left empty
    assert back[1] == {"agent": "sine", "seed": "1", "distance_m": "", "fell": "True"}


def test_write_csv_with_columns_keeps_their_order_and_refuses_other_keys(tmp_path):
    path = write_csv([{"b": 2, "a": 1}], tmp_path / "cols.csv", columns=("a", "b", "c"))
    assert path.read_text().splitlines() == ["a,b,c", "1,2,"]
    with pytest.raises(ValueError, match="extra"):
        write_csv([{"a": 1, "extra": 2}], tmp_path / "bad.csv", columns=("a",))
