"""Tune the hip mapping (offsets, scales, the hind footfall delay and optionally the frequency)
per gait and/or shared, for the most speed among the candidates that stay entrained.

    python scripts/tune_mapping.py --tune-frequency --shared --write configs/mapping.yaml
    python scripts/tune_mapping.py --gaits trot bound --budget 60 --episode-s 5    # a quick look

Each set is searched on seeds 0..--seeds-1 with --episode-s episodes (see cpg_env.tuning for the
objective: entrainment is a constraint), then validated on --validation-seeds fresh seeds (1000,
1001, ...) of 20 s. Writes
``summary.csv``, ``summary.md``, ``convergence.csv`` and ``command.txt`` into --out; with --write,
merges the tuned sets (and their figures) into that mapping.yaml, keeping the entries not tuned.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from cpg_env.gaits import gait_names
from cpg_env.generators import GENERATORS
from cpg_env.mapping import HipMapping
from cpg_env.tuning import (
    METHODS,
    SearchSpace,
    TuningConfig,
    run_tuning,
    write_outputs,
)

DEFAULTS = TuningConfig(gaits=gait_names())
"""The library's defaults, which the command line's are."""
GHOSTDOG = HipMapping()
FIRST_VALIDATION_SEED = DEFAULTS.validation_seeds[0]
"""--validation-seeds n validates on seeds FIRST_VALIDATION_SEED, +1, ... (never a search seed)."""


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--gaits", nargs="+", choices=gait_names(), default=list(gait_names()), help="gaits to tune"
    )
    p.add_argument(
        "--seeds", type=int, default=DEFAULTS.search_seeds, help="search seeds per candidate (0..n-1)"
    )
    p.add_argument(
        "--episode-s", type=float, default=DEFAULTS.episode_s, help="search episode length (simulated s)"
    )
    p.add_argument("--budget", type=int, default=DEFAULTS.budget, help="candidate evaluations per gait")
    p.add_argument("--tune-frequency", action="store_true", help="search the CPG frequency too")
    p.add_argument(
        "--frequency-hz",
        type=float,
        default=DEFAULTS.space.fixed_frequency_hz,
        help="the frequency when not tuned (and the search's starting frequency)",
    )
    p.add_argument(
        "--offset-bounds",
        nargs=2,
        type=float,
        default=DEFAULTS.space.offset_rad,
        metavar=("LOW", "HIGH"),
        help="hip offset bounds (rad)",
    )
    p.add_argument(
        "--scale-bounds",
        nargs=2,
        type=float,
        default=DEFAULTS.space.scale_rad,
        metavar=("LOW", "HIGH"),
        help="hip scale bounds (rad); a low > 0 makes every leg swing",
    )
    p.add_argument(
        "--delay-bounds",
        nargs=2,
        type=float,
        default=DEFAULTS.space.delay_cycles,
        metavar=("LOW", "HIGH"),
        help="bounds of the hind legs' footfall delay (cycles) that the chain lags compensate",
    )
    p.add_argument(
        "--frequency-bounds",
        nargs=2,
        type=float,
        default=DEFAULTS.space.frequency_hz,
        metavar=("LOW", "HIGH"),
        help="frequency bounds (Hz), with --tune-frequency",
    )
    p.add_argument("--shared", action="store_true", help="also tune one set shared by all --gaits")
    p.add_argument("--shared-only", action="store_true", help="tune only the shared set")
    p.add_argument(
        "--shared-budget",
        type=int,
        default=DEFAULTS.shared_budget,
        help="candidate evaluations for the shared set",
    )
    p.add_argument(
        "--shared-seeds",
        type=int,
        default=DEFAULTS.shared_search_seeds,
        help="search seeds per gait for the shared set",
    )
    p.add_argument("--method", choices=METHODS, default=DEFAULTS.method, help="optimiser")
    p.add_argument(
        "--generator",
        choices=GENERATORS,
        default=DEFAULTS.generator,
        help="the rhythm generator to tune for (cpg_reset: the CPG with phase resetting at LF touchdown)",
    )
    p.add_argument(
        "--restarts",
        type=int,
        default=DEFAULTS.restarts,
        help="independent searches per set, sharing its budget",
    )
    p.add_argument("--seed", type=int, default=DEFAULTS.seed, help="optimiser seed")
    p.add_argument("--workers", type=int, default=DEFAULTS.workers, help="processes scoring candidates")
    p.add_argument(
        "--validation-seeds",
        type=int,
        default=len(DEFAULTS.validation_seeds),
        help=f"fresh seeds ({FIRST_VALIDATION_SEED}, {FIRST_VALIDATION_SEED + 1}, ...) to validate on",
    )
    p.add_argument(
        "--validation-episode-s",
        type=float,
        default=DEFAULTS.validation_episode_s,
        help="validation episode length",
    )
    p.add_argument(
        "--start",
        nargs=5,
        type=float,
        metavar=("FRONT_OFF", "FRONT_SCALE", "HIND_OFF", "HIND_SCALE", "HIND_DELAY"),
        help="the search's start mapping (default GhostDog's: "
        f"{GHOSTDOG.front_offset_rad:g} {GHOSTDOG.front_scale_rad:g} "
        f"{GHOSTDOG.hind_offset_rad:g} {GHOSTDOG.hind_scale_rad:g} {GHOSTDOG.hind_delay_cycles:g})",
    )
    p.add_argument("--write", type=Path, metavar="MAPPING_YAML", help="merge the tuned sets into this file")
    p.add_argument(
        "--keep-better",
        action="store_true",
        help="with --write, keep an existing entry whose search (same objective) scored higher",
    )
    p.add_argument("--out", type=Path, default=Path("results/tuning"), help="folder for the summaries")
    args = p.parse_args(argv)
    if min(args.seeds, args.shared_seeds, args.validation_seeds, args.budget, args.shared_budget) < 1:
        p.error("--seeds, --shared-seeds, --validation-seeds, --budget and --shared-budget must be >= 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Tune, validate, write."""
    args = parse_args(argv)
    config = TuningConfig(
        gaits=tuple(args.gaits),
        per_gait=not args.shared_only,
        shared=args.shared or args.shared_only,
        space=SearchSpace(
            offset_rad=tuple(args.offset_bounds),
            scale_rad=tuple(args.scale_bounds),
            delay_cycles=tuple(args.delay_bounds),
            frequency_hz=tuple(args.frequency_bounds),
            tune_frequency=args.tune_frequency,
            fixed_frequency_hz=args.frequency_hz,
        ),
        budget=args.budget,
        shared_budget=args.shared_budget,
        search_seeds=args.seeds,
        shared_search_seeds=args.shared_seeds,
        episode_s=args.episode_s,
        method=args.method,
        restarts=args.restarts,
        seed=args.seed,
        workers=args.workers,
        validation_seeds=tuple(range(FIRST_VALIDATION_SEED, FIRST_VALIDATION_SEED + args.validation_seeds)),
        validation_episode_s=args.validation_episode_s,
        start=HipMapping(*args.start) if args.start else None,
        generator=args.generator,
    )
    command = shlex.join(["python", "scripts/tune_mapping.py", *(sys.argv[1:] if argv is None else argv)])
    start = time.perf_counter()
    shown: list[str] = []

    def progress(name: str, evaluations: int, best: float) -> None:
        if shown and shown[-1] != name:
            print()
        shown.append(name)
        print(
            f"\r[{time.perf_counter() - start:6.0f} s] {name:<18} {evaluations:4d} evaluations, best {best:+.3f}",
            end="",
            flush=True,
        )

    sets = run_tuning(config, progress)
    print()
    paths = write_outputs(sets, args.out, command, args.write, args.keep_better)
    print(paths["md"].read_text())
    print(f"wrote {', '.join(str(p) for p in paths.values())} in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
