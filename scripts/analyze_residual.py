"""What a residual policy learned: its mean action held constant, its phase-binned mean replayed
open loop, and how much of each action dimension's spread the CPG phase explains.

    python scripts/analyze_residual.py agents/pretrained/trot
    python scripts/analyze_residual.py agents/pretrained/multi_gait --gait pace --seeds 10

Writes analysis.md (also printed), analysis.csv (one row per episode) and phase_schedule.png into
--out (default results/analysis/<policy folder name>[_<gait>]).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tqdm import tqdm

from agents.analysis.residual_analysis import analyse_residual, analysis_figure, analysis_markdown
from agents.config import ConfigError
from agents.runs import load_agent
from cpg_env.batch.tables import write_csv
from cpg_env.viz.plots import save_figure


def main(argv: Sequence[str] | None = None) -> int:
    """Analyse, write the outputs, print the tables; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", type=Path, metavar="POLICY", help="a shipped policy folder or a run folder")
    p.add_argument(
        "--gait", default=None, help="gait to analyse (default: the policy's; needed for multi-gait)"
    )
    p.add_argument("--seeds", type=int, default=10, help="evaluation seeds")
    p.add_argument("--first-seed", type=int, default=100, help="seeds are first, first + 1, ...")
    p.add_argument("--episode-s", type=float, default=20.0, help="episode length in simulated seconds")
    p.add_argument("--bins", type=int, default=20, help="phase bins of the open-loop schedule")
    p.add_argument("--out", type=Path, default=None, help="output folder")
    args = p.parse_args(argv)
    if args.seeds < 1 or args.episode_s <= 0 or args.bins < 1:
        p.error("--seeds and --bins must be >= 1 and --episode-s > 0")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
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


if __name__ == "__main__":
    raise SystemExit(main())
