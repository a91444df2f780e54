"""Every constant residual posture on a kick rung, held all episode or taken after each kick
(:mod:`cpg_env.lab.kick_postures`): what a residual could do against kicks at best.

    PYTHONPATH=. python scripts/kick_postures.py --gait trot --kick 1.5 --seeds 5 --episode-s 12
    PYTHONPATH=. python scripts/kick_postures.py --gait trot --kick 1.5 --react-s 1.0

Prints the postures that stood most often (front offset, hind offset, front scale, hind scale, as
shares of the residual's range), the zero posture (the open loop), and the best held posture's
speed on flat ground, which is what holding it costs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/kick_postures.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cpg_env.batch.executor import executor_or
from cpg_env.batch.tables import write_csv
from cpg_env.core.gaits import gait_names
from cpg_env.lab.episode_flags import EpisodeFlags
from cpg_env.lab.kick_postures import kick_postures, posture_summary

FLAGS = EpisodeFlags(seeds=5, first_seed=3000, episode_s=12.0, out=None)


def main(argv: list[str] | None = None) -> int:
    """Run the postures and print the summary."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gait", choices=gait_names(), default="trot")
    p.add_argument("--kick", type=float, default=1.5, help="kick size, m/s (default: %(default)s)")
    p.add_argument(
        "--react-s", type=float, default=None, help="take the posture only this long after each kick"
    )
    p.add_argument("--top", type=int, default=8, help="postures printed (default: %(default)s)")
    p.add_argument("--workers", type=int, default=2, help="local processes (default: %(default)s)")
    FLAGS.add_to(p)
    args = FLAGS.check(p, p.parse_args(argv))
    seeds = FLAGS.seed_range(args)
    with executor_or(None, args.workers) as executor:
        rows = kick_postures(args.gait, args.kick, seeds, args.episode_s, args.react_s, executor=executor)
        summary = posture_summary(rows)
        how = "held all episode" if args.react_s is None else f"for {args.react_s:g} s after each kick"
        print(
            f"{args.gait}, kicks of {args.kick:g} m/s, {len(seeds)} seeds x {args.episode_s:g} s, posture {how}:"
        )
        zero = next(r for r in summary if r["posture"] == (0.0, 0.0, 0.0, 0.0))
        for r in [*summary[: args.top], zero]:
            label = "  (zero: the open loop)" if r is zero else ""
            print(f"  {r['posture']}: stood {r['stood']}/{r['episodes']}, {r['speed_m_s']:.3f} m/s{label}")
        if args.react_s is None:
            best = summary[0]["posture"]
            flat = posture_summary(
                kick_postures(args.gait, 0.0, seeds, args.episode_s, postures=[best, zero["posture"]])
            )
            for r in flat:
                print(
                    f"  on flat ground {r['posture']}: {r['speed_m_s']:.3f} m/s, stood {r['stood']}/{r['episodes']}"
                )
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_csv(rows, args.out / "kick_postures.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
