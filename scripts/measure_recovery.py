"""Kick the torso every few seconds and count the CPG cycles until the footfalls are entrained
again, per gait, generator and kick size (:mod:`cpg_env.lab.recovery`); with ``--flat``, the
footfall fidelity of undisturbed episodes instead.

    PYTHONPATH=. python scripts/measure_recovery.py --seeds 10 --out runs/recovery
    PYTHONPATH=. python scripts/measure_recovery.py --generators sine cpg --kicks 0 1.0 --every-s 4
    PYTHONPATH=. python scripts/measure_recovery.py --flat --seeds 5

Kick size 0 is the unkicked control: its episodes run without pushes and are scored at the times
the kicks would have come.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/measure_recovery.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cpg_env.batch.tables import write_csv
from cpg_env.core.gaits import check_gaits, gait_names
from cpg_env.core.generators import GENERATORS
from cpg_env.lab.episode_flags import EpisodeFlags
from cpg_env.lab.recovery import (
    FIRST_KICK_S,
    KICK_DIRECTIONS,
    KICK_EVERY_S,
    flat_fidelity_markdown,
    flat_fidelity_rows,
    recovery_markdown,
    recovery_rows,
    recovery_summary,
)

KICKED_GAITS = ("trot", "pace", "bound", "pronk")
FLAGS = EpisodeFlags(seeds=10, first_seed=0, episode_s=20.0, out=None)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line: gaits, generators, kick sizes, direction and timing, and the episode flags."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gaits", nargs="+", default=None,
                   help=f"default: {' '.join(KICKED_GAITS)} (--flat: all)")  # fmt: skip
    p.add_argument("--generators", nargs="+", default=["sine", "cpg", "cpg_reset", "cpg_feedback", "cpg_leg_feedback"],
                   choices=GENERATORS)  # fmt: skip
    p.add_argument("--kicks", nargs="+", type=float, default=[0.0, 0.5, 1.0, 1.5],
                   help="kick sizes, m/s; 0 is the unkicked control (default: %(default)s)")  # fmt: skip
    p.add_argument("--direction", default="sideways", choices=KICK_DIRECTIONS)
    p.add_argument("--first-kick-s", type=float, default=FIRST_KICK_S,
                   help="time of the first kick, s (default: %(default)s)")  # fmt: skip
    p.add_argument("--every-s", type=float, default=KICK_EVERY_S,
                   help="seconds between kicks, each scored up to the next (default: %(default)s)")  # fmt: skip
    p.add_argument("--flat", action="store_true", help="undisturbed footfall fidelity instead of kicks")
    FLAGS.add_to(p, out="folder for the CSV and markdown (default: print only)")
    args = FLAGS.check(p, p.parse_args(argv))
    bad = [f"--kicks {s:g} (must be >= 0)" for s in args.kicks if not s >= 0]
    if not args.first_kick_s >= 0:
        bad.append(f"--first-kick-s {args.first_kick_s:g} (must be >= 0)")
    if not args.every_s > 0:
        bad.append(f"--every-s {args.every_s:g} (must be > 0)")
    if bad:
        p.error("; ".join(bad))
    if args.gaits is not None:
        try:
            check_gaits(args.gaits)
        except ValueError as error:
            p.error(str(error))
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the measurement, print its table, write it and the rows to --out."""
    args = parse_args(argv)
    seeds = EpisodeFlags.seed_range(args)
    if args.flat:
        gaits = args.gaits or list(gait_names())
        rows = flat_fidelity_rows(gaits, args.generators, seeds, args.episode_s)
        table, name = flat_fidelity_markdown(rows), "flat_fidelity"
    else:
        gaits = args.gaits or list(KICKED_GAITS)
        rows = recovery_rows(
            gaits, args.generators, args.kicks, seeds, args.episode_s, args.direction,
            first_s=args.first_kick_s, every_s=args.every_s,
        )  # fmt: skip
        table, name = recovery_markdown(recovery_summary(rows)), "recovery"
    print(table)
    if args.out is not None:
        write_csv(rows, args.out / f"{name}.csv")
        (args.out / f"{name}.md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
