"""Kick the torso every 3 s from t = 4 s and count the CPG cycles until the footfalls are entrained
again, per gait and generator (:mod:`cpg_env.lab.recovery`); with ``--flat``, the footfall fidelity of
undisturbed episodes instead.

    python scripts/measure_recovery.py --seeds 10 --out runs/recovery
    python scripts/measure_recovery.py --flat --seeds 5
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/measure_recovery.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cpg_env.batch.tables import write_csv
from cpg_env.core.gaits import gait_names
from cpg_env.core.generators import GENERATORS
from cpg_env.lab.recovery import (
    KICK_DIRECTIONS,
    flat_fidelity_markdown,
    flat_fidelity_rows,
    recovery_markdown,
    recovery_rows,
    recovery_summary,
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gaits", nargs="+", default=None, help="default: trot pace bound pronk (--flat: all)")
    p.add_argument("--generators", nargs="+", default=["sine", "cpg", "cpg_reset", "cpg_feedback"],
                   choices=GENERATORS)  # fmt: skip
    p.add_argument("--kicks", nargs="+", type=float, default=[0.5, 1.0], help="kick sizes, m/s")
    p.add_argument("--direction", default="sideways", choices=KICK_DIRECTIONS)
    p.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1")
    p.add_argument("--duration", type=float, default=20.0, help="episode length, s")
    p.add_argument("--flat", action="store_true", help="undisturbed footfall fidelity instead of kicks")
    p.add_argument("--out", type=Path, default=None, help="folder for the CSV and markdown")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the measurement, print its table, write it to --out."""
    args = parse_args(argv)
    seeds = range(args.seeds)
    if args.flat:
        gaits = args.gaits or list(gait_names())
        rows = flat_fidelity_rows(gaits, args.generators, seeds, args.duration)
        table, name = flat_fidelity_markdown(rows), "flat_fidelity"
    else:
        gaits = args.gaits or ["trot", "pace", "bound", "pronk"]
        rows = recovery_rows(gaits, args.generators, args.kicks, seeds, args.duration, args.direction)
        table, name = recovery_markdown(recovery_summary(rows)), "recovery"
    print(table)
    if args.out is not None:
        write_csv(rows, args.out / f"{name}.csv")
        (args.out / f"{name}.md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
