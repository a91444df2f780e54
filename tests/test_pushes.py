"""Kicked episodes (cpg_env/lab/pushes.py): the schedule, falls and the recovery count."""

import math

import pytest

from cpg_env.lab.baselines import CPGBaseline
from cpg_env.lab.pushes import push_episode, push_markdown, sideways_kicks


def test_sideways_kicks_go_left_then_right_every_interval_before_the_end():
    kicks = sideways_kicks(0.5, first_s=4.0, every_s=3.0, episode_s=20.0)["kicks"]
    assert [k["time_s"] for k in kicks] == [4.0, 7.0, 10.0, 13.0, 16.0, 19.0]
    assert [k["dv_xy_m_s"] for k in kicks[:2]] == [[0.0, 0.5], [0.0, -0.5]]


def test_a_kick_the_open_loop_cannot_take_is_a_fall_soon_after_it():
    row = push_episode(CPGBaseline(), "trot", 1.5, seed=0, first_s=4.0, every_s=3.0, episode_s=8.0)
    assert row["fell"] and 4.0 < row["fall_time_s"] < 5.0
    assert row["kicks_given"] == 1 and math.isnan(row["recovery_cycles"][0]) and row["kicks_recovered"] == 0


def test_unkicked_the_open_loop_trot_stands_and_is_entrained_at_every_would_be_kick():
    row = push_episode(CPGBaseline(), "trot", 0.0, seed=0, first_s=4.0, every_s=3.0, episode_s=10.0)
    assert not row["fell"] and math.isnan(row["fall_time_s"])
    assert row["kicks_given"] == 2 and row["kicks_recovered"] == 2
    table = push_markdown([row])
    assert "| cpg | trot | 0.0 | 0/1 |" in table and "2/2" in table


def test_a_small_kick_is_stood_and_counted_with_its_cycles_to_re_entrain():
    row = push_episode(CPGBaseline(), "bound", 0.5, seed=1, first_s=2.0, every_s=3.0, episode_s=8.0)
    assert not row["fell"] and row["kicks_given"] == 2
    assert all(c >= 0 for c in row["recovery_cycles"] if not math.isnan(c))
    assert row["kicks_recovered"] == sum(c <= 2 for c in row["recovery_cycles"])


def test_the_script_writes_the_table_and_the_rows(load_script, tmp_path, capsys):
    script = load_script("measure_pushes")
    argv = [
        "--gaits",
        "pronk",
        "--sizes",
        "0",
        "1.5",
        "--seeds",
        "1",
        "--episode-s",
        "8",
        "--out",
        str(tmp_path),
    ]
    assert script.main(argv) == 0
    table = (tmp_path / "pushes_cpg.md").read_text()
    assert table.strip() == capsys.readouterr().out.strip()
    assert "| cpg | pronk | 0.0 | 0/1 |" in table and "| cpg | pronk | 1.5 | 1/1 |" in table
    assert len((tmp_path / "pushes_cpg.csv").read_text().splitlines()) == 3


def test_the_script_refuses_a_zero_interval_naming_it(load_script, capsys):
    with pytest.raises(SystemExit):
        load_script("measure_pushes").parse_args(["--every-s", "0"])
    assert "--every-s 0" in capsys.readouterr().err
