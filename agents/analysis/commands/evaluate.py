"""Compare a residual-PPO run with the hand-tuned CPG, the sine gait and (optionally) PPO from scratch
(``cpgquad evaluate``, or scripts/evaluate.py in a checkout).

    cpgquad evaluate runs/CPGQuad-v0__ppo_residual_trot__0__<time>
    cpgquad evaluate runs/<residual run> --direct runs/<direct run> --install-pretrained
    cpgquad evaluate agents/pretrained/trot --seeds 3 --episode-s 8
    cpgquad evaluate runs/<residual run> --direct runs/<direct run> --checkpoint-curve

Evaluates every agent on the same gait and seeds (100, 101, ...) and writes into --out (default
results/evaluate/<run name>/): comparison.md (the table and the target lines, also printed),
comparison.csv (one row per episode), residuals.csv, learning_curves.png, residuals.png and footfalls.png
(the first seed's footfall diagram of the residual policy, the CPG and PPO from scratch).
--checkpoint-curve also evaluates every saved step checkpoint of the runs, deterministically on the
first --checkpoint-seeds seeds, into checkpoint_curve.csv, a comparison.md section and markers on
learning_curves.png (progress.csv's curve is of stochastic training episodes).
--install-pretrained then copies the run, with its comparison.md, to agents/pretrained/<gait>/.
--rerun FILE.rrd logs every agent's first-seed episode to a Rerun recording.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from tqdm import tqdm

from agents.analysis.checkpoint_curve import DEFAULT_CHECKPOINT_SEEDS, checkpoint_curves
from agents.analysis.comparison import DEFAULT_SEEDS, RESIDUAL, compare
from agents.analysis.report import comparison_markdown, write_outputs
from agents.config import ConfigError
from agents.pretrained import PRETRAINED_DIR, install_pretrained
from agents.runs import step_checkpoints
from cpg_env.core.gaits import gait_names
from cpg_env.lab.episode_flags import EpisodeFlags

FLAGS = EpisodeFlags(seeds=len(DEFAULT_SEEDS), first_seed=DEFAULT_SEEDS.start, episode_s=20.0, out=None)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument(
        "run_dir", type=Path, metavar="RUN_DIR", help="residual-PPO run (or a shipped policy folder)"
    )
    p.add_argument(
        "--direct", type=Path, metavar="RUN_DIR", help="a PPO-from-scratch run (action_mode direct)"
    )
    p.add_argument("--gait", choices=gait_names(), help="gait to evaluate (default: the run's)")
    FLAGS.add_to(p, out="output folder (default: results/evaluate/<run name>)")
    p.add_argument(
        "--install-pretrained",
        action="store_true",
        help="copy the run and its report to agents/pretrained/<gait>/ (or --pretrained-dir)",
    )
    p.add_argument(
        "--pretrained-dir", type=Path, default=PRETRAINED_DIR, help="where --install-pretrained copies to"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    p.add_argument(
        "--checkpoint-curve",
        action="store_true",
        help="also evaluate each saved step checkpoint deterministically (learning curve by checkpoint)",
    )
    p.add_argument(
        "--checkpoint-seeds",
        type=int,
        default=DEFAULT_CHECKPOINT_SEEDS,
        help="seeds per checkpoint for --checkpoint-curve (--first-seed, --first-seed + 1, ...)",
    )
    p.add_argument(
        "--rerun", type=Path, metavar="FILE.rrd", help="log each agent's first-seed episode to a Rerun file"
    )
    args = FLAGS.check(p, p.parse_args(argv))
    if args.checkpoint_seeds < 1:
        p.error(f"--checkpoint-seeds {args.checkpoint_seeds} (must be >= 1)")
    if args.out is None:
        args.out = Path("results") / "evaluate" / args.run_dir.resolve().name
    return args


def ticker(bar: tqdm) -> Callable[[dict], None]:
    """An on_episode callback that advances ``bar`` and names the episode just done."""

    def tick(row: dict) -> None:
        bar.set_postfix_str(f"{row['agent']} seed {row['seed']}")
        bar.update()

    return tick


def main(argv: Sequence[str] | None = None) -> int:
    """Run the comparison, write its outputs and print the report; returns the exit code."""
    args = parse_args(argv)
    started = time.perf_counter()
    n_agents = 3 + (args.direct is not None)
    try:
        # Count the checkpoints first: a run without any fails before the comparison, not after.
        runs = [run for run in (args.run_dir, args.direct) if run is not None]
        n_checkpoints = sum(len(step_checkpoints(run)) for run in runs) if args.checkpoint_curve else 0
        recorder = None
        if args.rerun is not None:
            from cpg_env.viz.rerun_log import RerunRecorder

            recorder = RerunRecorder(args.rerun)
        try:
            with tqdm(total=n_agents * args.seeds, desc="evaluate", unit="ep") as bar:
                result = compare(
                    args.run_dir,
                    direct_run=args.direct,
                    gait=args.gait,
                    seeds=EpisodeFlags.seed_range(args),
                    episode_s=args.episode_s,
                    on_episode=ticker(bar),
                    recorder=recorder,
                )
        finally:
            if recorder is not None:  # a failed comparison still leaves a readable .rrd
                recorder.close()
        if recorder is not None:
            print(f"wrote {args.rerun} ({len(recorder.episodes)} episodes)", file=sys.stderr)
        checkpoints = None
        if args.checkpoint_curve:
            with tqdm(total=n_checkpoints * args.checkpoint_seeds, desc="checkpoints", unit="ep") as bar:
                checkpoints = checkpoint_curves(result, args.checkpoint_seeds, on_episode=ticker(bar))
    except (ConfigError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    paths = write_outputs(result, args.out, plots=not args.no_plots, checkpoints=checkpoints)
    print(comparison_markdown(result, checkpoints))
    if args.install_pretrained:
        try:
            # a per-gait run installs under --gait (default: its own gait), a multi-gait run as
            # multi_gait whichever gait it was just compared on
            multi = result.trained_on[RESIDUAL].startswith("multi-")
            installed = install_pretrained(
                args.run_dir,
                None if multi else args.gait,
                dest=args.pretrained_dir,
                comparison_md=paths["markdown"],
            )
        except (FileNotFoundError, ValueError) as error:
            print(f"error: --install-pretrained: {error}", file=sys.stderr)
            return 2
        print(f"installed {args.run_dir} as {installed}", file=sys.stderr)
    print(f"wrote {args.out}/ in {time.perf_counter() - started:.1f} s", file=sys.stderr)
    return 0
