"""Measure why the gallops cover no ground: how far the torso turns as the footfalls split apart,
and what the left/right steering trim does to it (cpg_env.lab.turning).

    python scripts/diagnose_turning.py                     # ~1 min on 2 cores with --workers 2
    python scripts/diagnose_turning.py --splits 0 0.05 0.1 --trims -0.1 0 0.1 --seeds 2000

Prints two markdown tables (and writes every episode's row as CSV with --out): the bound's shipped
set on the bound's table split by --splits in the rotary and the transverse order, and each
gallop's shipped set with its trim set to each of --trims. Each line: mean over --seeds.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from cpg_env.batch.executor import add_executor_arguments, executor_from_args
from cpg_env.batch.tables import Column, count, markdown_table, mean_std, per_leg, write_csv
from cpg_env.core.mapping import MAPPING_FILE, load_mapping
from cpg_env.lab.turning import SPLIT_ORDERS, split_tasks, trim_tasks, turn_episode

COLUMNS = (
    Column("x-speed (m/s)", mean_std("mean_speed_m_s", 3)),
    Column("turns", mean_std("heading_change_turns", 2)),
    Column("entrained", count("entrained")),
    Column("fell", count("fell")),
    Column("lag err LH/RH/RF (cyc)", per_leg("lag_error", ("LH", "RH", "RF"))),
)


def main(argv: Sequence[str] | None = None) -> int:
    """Run both measurements, print, write."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mapping-yaml", type=Path, default=MAPPING_FILE, help="where the sets come from")
    p.add_argument("--splits", nargs="+", type=float, default=[0.0, 0.025, 0.05, 0.1])
    p.add_argument("--trims", nargs="+", type=float, default=[-0.2, -0.1, 0.0, 0.1, 0.2])
    p.add_argument("--gallops", nargs="+", default=["rotary_gallop", "transverse_gallop"])
    p.add_argument("--seeds", nargs="+", type=int, default=[2000, 2001])
    p.add_argument("--episode-s", type=float, default=20.0)
    p.add_argument("--out", type=Path, help="write every episode's row to this CSV")
    add_executor_arguments(p, workers=1)
    args = p.parse_args(argv)

    bound = load_mapping("bound", args.mapping_yaml)
    splits = [
        t
        for order in SPLIT_ORDERS
        for t in split_tasks(bound, "bound", order, args.splits, args.seeds, args.episode_s)
    ]
    trims = [
        t
        for gait in args.gallops
        for t in trim_tasks(
            gait, load_mapping(gait, args.mapping_yaml), args.trims, args.seeds, args.episode_s
        )
    ]
    with executor_from_args(args) as executor:
        rows = executor.map(turn_episode, splits + trims)
    split_rows, trim_rows = rows[: len(splits)], rows[len(splits) :]
    print(
        f"The bound's set on its table with the pairs split apart (seeds {args.seeds}, {args.episode_s:g} s):\n"
    )
    print(markdown_table(split_rows, COLUMNS, group_keys=("label", "split")))
    print("\nEach gallop's set with the left/right steering trim (rad):\n")
    print(markdown_table(trim_rows, COLUMNS, group_keys=("label", "trim_rad")))
    if args.out is not None:
        write_csv(rows, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
