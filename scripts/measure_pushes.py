"""Fall rate and recovery of an open-loop generator under sideways kicks (:mod:`cpg_env.lab.pushes`).

    PYTHONPATH=. python scripts/measure_pushes.py --seeds 5 --out results/pushes

Kicks of each size along world y, left then right, every ``--every-s`` seconds from
``--first-kick-s``; prints a markdown table (one line per gait and kick size) and writes it with
the per-episode CSV under ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/measure_pushes.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cpg_env.batch.tables import write_csv
from cpg_env.core.gaits import check_gaits
from cpg_env.lab.baselines import CPGBaseline, SineBaseline
from cpg_env.lab.episode_flags import EpisodeFlags
from cpg_env.lab.pushes import push_markdown, push_rows

AGENTS = {"cpg": CPGBaseline, "sine": SineBaseline}
FLAGS = EpisodeFlags(seeds=5, first_seed=0, episode_s=20.0, out=Path("results/pushes"))


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line: gaits, kick sizes, kick timing, generator and the shared episode flags."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gaits", nargs="+", default=["trot", "pace", "bound", "pronk"])
    parser.add_argument(
        "--sizes", nargs="+", type=float, default=[0.0, 0.5, 1.0, 1.5], help="kick sizes, m/s"
    )
    parser.add_argument("--first-kick-s", type=float, default=4.0, help="time of the first kick (default: 4)")
    parser.add_argument("--every-s", type=float, default=3.0, help="seconds between kicks (default: 3)")
    parser.add_argument("--generator", choices=sorted(AGENTS), default="cpg", help="open loop (default: cpg)")
    FLAGS.add_to(parser)
    args = FLAGS.check(parser, parser.parse_args(argv))
    bad = [f"--sizes {s:g}" for s in args.sizes if not s >= 0] + [
        f"--{name} {getattr(args, name.replace('-', '_')):g}"
        for name in ("first-kick-s", "every-s")
        if not getattr(args, name.replace("-", "_")) > 0
    ]
    if bad:
        parser.error("; ".join(bad) + " (must be >= 0 for sizes, > 0 for times)")
    check_gaits(args.gaits)
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the kicked episodes, print the table, write it and the rows under ``--out``."""
    args = parse_args(argv)
    rows = push_rows(
        AGENTS[args.generator](),
        args.gaits,
        args.sizes,
        EpisodeFlags.seed_range(args),
        first_s=args.first_kick_s,
        every_s=args.every_s,
        episode_s=args.episode_s,
    )
    table = push_markdown(rows)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"pushes_{args.generator}.md").write_text(table + "\n")
    write_csv([row | {"recovery_cycles": " ".join(f"{c:g}" for c in row["recovery_cycles"])} for row in rows],
              args.out / f"pushes_{args.generator}.csv")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
