"""Fall rate and forward speed of the open-loop CPG gaits on slopes and rough ground.

    PYTHONPATH=. python scripts/measure_terrain.py --seeds 5 --episode-s 20 --out results/terrain

Writes the per-episode rows (terrain.csv) and the gait-by-terrain table (terrain.md); the logic
is :mod:`cpg_env.lab.terrain_ladder`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cpg_env.batch.tables import write_csv
from cpg_env.lab.terrain_ladder import (
    DEFAULT_GAITS,
    DEFAULT_ROUGHNESS_M,
    DEFAULT_SLOPES_DEG,
    measure_terrain,
    terrain_ladder,
    terrain_markdown,
    terrain_summary,
)


def main(argv: list[str] | None = None) -> int:
    """Run the ladder and write its rows and table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gaits", nargs="+", default=list(DEFAULT_GAITS))
    parser.add_argument("--slopes-deg", nargs="*", type=float, default=list(DEFAULT_SLOPES_DEG))
    parser.add_argument("--roughness-m", nargs="*", type=float, default=list(DEFAULT_ROUGHNESS_M))
    parser.add_argument("--seeds", type=int, default=5, help="episodes per (gait, terrain): seeds 0..n-1")
    parser.add_argument("--episode-s", type=float, default=20.0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("results/terrain"))
    args = parser.parse_args(argv)
    rows = measure_terrain(
        args.gaits,
        terrain_ladder(args.slopes_deg, args.roughness_m),
        range(args.seeds),
        args.episode_s,
        args.workers,
    )
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "terrain.csv")
    table = terrain_markdown(terrain_summary(rows))
    (args.out / "terrain.md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
