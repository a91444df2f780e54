"""The multi-gait policy against each gait's own policy and the hand-tuned CPG, on the same seeds.

``cpgquad compare-multi-gait``, or scripts/compare_multi_gait.py in a checkout.

    cpgquad compare-multi-gait                              # agents/pretrained/multi_gait
    cpgquad compare-multi-gait runs/<multi-gait run> --seeds 10 --out results/multi_gait

Writes multi_gait.md (the table and target lines, also printed) and multi_gait.csv (one row per
episode) into --out.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from agents.analysis.multi_gait import multi_gait_markdown, multi_gait_rows, multi_gait_summary
from agents.config import ConfigError
from agents.pretrained import MULTI_GAIT, PRETRAINED_DIR
from agents.runs import load_agent
from cpg_env.batch.tables import write_csv
from cpg_env.lab.episode_flags import EpisodeFlags

FLAGS = EpisodeFlags(seeds=10, first_seed=100, episode_s=20.0, out=Path("results/multi_gait"))


def main(argv: Sequence[str] | None = None) -> int:
    """Evaluate, write the outputs, print the table; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument(
        "policy", nargs="?", type=Path, default=PRETRAINED_DIR / MULTI_GAIT, help="multi-gait policy"
    )
    p.add_argument("--gaits", nargs="+", default=None, help="gaits to compare on (default: the policy's)")
    p.add_argument(
        "--pretrained-dir", type=Path, default=PRETRAINED_DIR, help="where the per-gait policies are"
    )
    FLAGS.add_to(p, seeds="evaluation seeds per agent and gait")
    args = FLAGS.check(p, p.parse_args(argv))
    seeds = EpisodeFlags.seed_range(args)
    try:
        multi = load_agent(args.policy)
        gaits = args.gaits or list(multi.config.env.multi_gait)
        with tqdm(total=3 * len(gaits) * args.seeds, desc="multi-gait", unit="ep") as bar:
            rows = multi_gait_rows(
                multi, gaits, seeds, args.episode_s, args.pretrained_dir, on_episode=lambda _: bar.update()
            )
    except (ConfigError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    text = multi_gait_markdown(multi_gait_summary(rows, gaits))
    args.out.mkdir(parents=True, exist_ok=True)
    header = (
        f"# Multi-gait policy vs per-gait policies ({args.policy})\n\n"
        f"{args.seeds} seeds ({seeds.start}–{seeds.stop - 1}) × {args.episode_s:g} s per gait and agent, "
        "deterministic actions. 'kept' counts episodes with every foot entrained, no fall and no flight "
        "in the walks; 'score' is the footfall score (1: every foot once a cycle at the table's lag).\n\n"
    )
    (args.out / "multi_gait.md").write_text(header + text + "\n")
    write_csv(rows, args.out / "multi_gait.csv")
    print(text)
    print(f"wrote {args.out}/", file=sys.stderr)
    return 0
