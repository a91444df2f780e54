"""Measure why the diagonal walk stays slow: run its table with the lateral walk's set (0.43 m/s
on its own table) and the hind delay swept, and see where the hind feet land (cpg_env.lab.turning).

    python scripts/diagnose_walks.py --workers 2              # ~5 s
    python scripts/diagnose_walks.py --set-from trot --delays -0.2 0 0.2 --seeds 2000 2001

Prints one markdown table, a line per delay (mean over --seeds): x-speed, the verdict, and the
hind feet's touchdowns per cycle and lag errors. A lag error near +-0.5 with one touchdown per cycle
is a hind foot locked half a cycle off the table: in the other walk's order.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from cpg_env.batch.executor import add_executor_arguments, executor_from_args
from cpg_env.batch.tables import Column, count, markdown_table, mean_std, per_leg, write_csv
from cpg_env.core.gaits import check_gaits
from cpg_env.core.mapping import MAPPING_FILE, load_mapping
from cpg_env.lab.turning import delay_tasks, turn_episode

COLUMNS = (
    Column("x-speed (m/s)", mean_std("mean_speed_m_s", 3)),
    Column("entrained", count("entrained")),
    Column("fell", count("fell")),
    Column("touchdowns/cycle LH/RH", per_leg("touchdowns_per_cycle", ("LH", "RH"))),
    Column("lag err LH/RH/RF (cyc)", per_leg("lag_error", ("LH", "RH", "RF"))),
)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the sweep, print, write."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mapping-yaml", type=Path, default=MAPPING_FILE, help="where the set comes from")
    p.add_argument("--gait", default="walk_diagonal", help="the table run")
    p.add_argument("--set-from", default="walk_lateral", help="the gait whose set runs it")
    p.add_argument("--delays", nargs="+", type=float, default=[-0.4, -0.2, -0.028, 0.2, 0.4])
    p.add_argument("--seeds", nargs="+", type=int, default=[2000, 2001])
    p.add_argument("--episode-s", type=float, default=20.0)
    p.add_argument("--out", type=Path, help="write every episode's row to this CSV")
    add_executor_arguments(p, workers=1)
    args = p.parse_args(argv)
    try:
        gait, set_from = check_gaits([args.gait, args.set_from])
    except ValueError as error:
        p.error(str(error))  # exits 2, naming the bad gait and the valid ones
    tasks = delay_tasks(
        gait, load_mapping(set_from, args.mapping_yaml), set_from, args.delays, args.seeds, args.episode_s
    )
    with executor_from_args(args) as executor:
        rows = executor.map(turn_episode, tasks)
    print(
        f"{gait}'s table on {set_from}'s set, hind delay swept (seeds {args.seeds}, {args.episode_s:g} s):\n"
    )
    print(markdown_table(rows, COLUMNS, group_keys=("label", "hind_delay_cycles")))
    if args.out is not None:
        write_csv(rows, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
