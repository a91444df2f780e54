"""What a residual policy learned, replayed open loop (``cpgquad analyze-residual``).

Its mean action held constant, its phase-binned mean replayed open loop, and how much of each
action dimension's spread the CPG phase explains (scripts/analyze_residual.py in a checkout).

    cpgquad analyze-residual agents/pretrained/trot
    cpgquad analyze-residual agents/pretrained/multi_gait --gait pace --seeds 10

Writes analysis.md (also printed), analysis.csv (one row per episode) and phase_schedule.png into
--out (default results/analysis/<policy folder name>[_<gait>]).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from agents.analysis.residual_analysis import analyse_residual, analysis_figure, analysis_markdown
from agents.config import ConfigError
from agents.runs import load_agent
from cpg_env.batch.tables import write_csv
from cpg_env.lab.episode_flags import EpisodeFlags
from cpg_env.viz.plots import save_figure

FLAGS = EpisodeFlags(seeds=10, first_seed=100, episode_s=20.0, out=None)


def main(argv: Sequence[str] | None = None) -> int:
    """Analyse, write the outputs, print the tables; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", type=Path, metavar="POLICY", help="a shipped policy folder or a run folder")
    p.add_argument(
        "--gait", default=None, help="gait to analyse (default: the policy's; needed for multi-gait)"
    )
    FLAGS.add_to(
        p, seeds="evaluation seeds", out="output folder (default: results/analysis/<policy>[_<gait>])"
    )
    p.add_argument("--bins", type=int, default=20, help="phase bins of the open-loop schedule")
    args = FLAGS.check(p, p.parse_args(argv))
    if args.bins < 1:
        p.error(f"--bins {args.bins} (must be >= 1)")
    seeds = EpisodeFlags.seed_range(args)
    out = args.out or Path("results/analysis") / (
        args.policy.resolve().name + (f"_{args.gait}" if args.gait else "")
    )
    try:
        policy = load_agent(args.policy)
        with tqdm(total=4 * args.seeds, desc="analyse", unit="ep") as bar:
            analysis = analyse_residual(
                policy, args.gait, seeds, args.episode_s, args.bins, on_episode=lambda _: bar.update()
            )
    except (ConfigError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    text = analysis_markdown(analysis)
    out.mkdir(parents=True, exist_ok=True)
    header = (
        f"# What the residual learned: {analysis.gait} ({args.policy})\n\n"
        f"{args.seeds} seeds ({seeds.start}–{seeds.stop - 1}) × {args.episode_s:g} s, deterministic actions; "
        f"{args.bins} phase bins.\n\n"
    )
    (out / "analysis.md").write_text(header + text + "\n")
    write_csv(analysis.rows, out / "analysis.csv")
    save_figure(analysis_figure(analysis), out / "phase_schedule.png")
    print(text)
    print(f"wrote {out}/", file=sys.stderr)
    return 0
