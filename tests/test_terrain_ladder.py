"""The terrain ladder runs each (gait, terrain, seed) episode on its own ground and tabulates them."""

from __future__ import annotations

import pytest

from cpg_env.core.terrain import TerrainSettings
from cpg_env.lab.terrain_ladder import (
    measure_terrain,
    terrain_label,
    terrain_ladder,
    terrain_markdown,
    terrain_summary,
)


def test_ladder_is_flat_then_slopes_then_roughness():
    ladder = terrain_ladder((-5.0, 5.0), (0.02,))
    assert [terrain_label(t) for t in ladder] == ["flat", "slope -5°", "slope +5°", "rough 0.02 m"]
    with pytest.raises(ValueError, match=r"slope_deg must lie in \[-20, 20\] deg, got 45"):
        terrain_ladder((45.0,), ())


def test_each_episode_stands_on_its_rung_and_the_table_counts_them():
    ladder = (TerrainSettings("slope", slope_deg=10.0), TerrainSettings("rough", roughness_m=0.04))
    rows = measure_terrain(["pace"], ladder, seeds=[0, 1], episode_s=1.0)
    assert [(r["terrain"], r["seed"]) for r in rows] == [
        ("slope +10°", 0), ("slope +10°", 1), ("rough 0.04 m", 0), ("rough 0.04 m", 1)
    ]  # fmt: skip
    assert all(r["duration_s"] == pytest.approx(1.0) or r["fell"] for r in rows)
    summary = terrain_summary(rows)
    assert [(p["terrain"], p["n"]) for p in summary] == [("slope +10°", 2), ("rough 0.04 m", 2)]
    for point in summary:
        group = [r for r in rows if r["terrain"] == point["terrain"]]
        assert point["speed_m_s"] == pytest.approx(sum(r["speed_m_s"] for r in group) / 2)
        assert point["n_fell"] == sum(r["fell"] for r in group)
    table = terrain_markdown(summary)
    assert table.splitlines()[0] == "| gait | slope +10° | rough 0.04 m |"
    assert f"{summary[0]['n_fell']}/2 fell, {summary[0]['speed_m_s']:+.3f} m/s" in table.splitlines()[2]


def test_bad_ladder_arguments_are_refused():
    with pytest.raises(
        ValueError, match=r"terrains must be a non-empty sequence of TerrainSettings, got \('rough',\)"
    ):
        measure_terrain(["trot"], ("rough",), seeds=[0], episode_s=1.0)
    with pytest.raises(ValueError, match=r"episode_s must be a finite number > 0, got 0"):
        measure_terrain(["trot"], terrain_ladder((5.0,), ()), seeds=[0], episode_s=0)
