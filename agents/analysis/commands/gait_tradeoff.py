"""Speed against footfall fidelity over the gait-keeping reward's weight.

``cpgquad gait-tradeoff``, or scripts/gait_tradeoff.py in a checkout.

    for w in 0 0.5 1 2; do
        cpgquad train --gait trot --gait-weight $w --exp-name g$w --run-root runs/tradeoff
    done
    cpgquad gait-tradeoff runs/tradeoff/CPGQuad-v0__* --out results/tradeoff

Groups the runs by the gait they were trained on, evaluates every run and the hand-tuned CPG on
the same seeds (deterministic actions) and writes tradeoff.md (a table per gait, also printed),
tradeoff.csv (one row per episode) and tradeoff.png (speed gain against the episodes that kept
the gait, a line per gait through its weights).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from agents.analysis.gait_tradeoff import tradeoff_figure, tradeoff_markdown, tradeoff_rows, tradeoff_summary
from agents.config import ConfigError
from agents.runs import load_agent
from cpg_env.batch.tables import write_csv
from cpg_env.lab.episode_flags import EpisodeFlags
from cpg_env.viz.plots import save_figure

FLAGS = EpisodeFlags(seeds=10, first_seed=100, episode_s=20.0, out=Path("results/tradeoff"))


def main(argv: Sequence[str] | None = None) -> int:
    """Evaluate, write the outputs, print the table; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR", help="residual runs of one gait")
    FLAGS.add_to(p, seeds="evaluation seeds per run")
    args = FLAGS.check(p, p.parse_args(argv))
    seeds = EpisodeFlags.seed_range(args)
    try:
        by_gait: dict[str, list[Path]] = {}
        for run in args.runs:
            by_gait.setdefault(load_agent(run).config.env.gait, []).append(run)
        rows = []
        with tqdm(total=(len(args.runs) + len(by_gait)) * args.seeds, desc="tradeoff", unit="ep") as bar:
            for runs in by_gait.values():
                rows += tradeoff_rows(runs, seeds, args.episode_s, on_episode=lambda _: bar.update())
    except (ConfigError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    summaries = {gait: tradeoff_summary([r for r in rows if r["gait"] == gait]) for gait in by_gait}
    text = "\n\n".join(f"## {gait}\n\n{tradeoff_markdown(summary)}" for gait, summary in summaries.items())
    args.out.mkdir(parents=True, exist_ok=True)
    header = (
        "# Speed against footfall fidelity over the gait-reward weight\n\n"
        f"{args.seeds} seeds ({seeds.start}–{seeds.stop - 1}) × {args.episode_s:g} s, deterministic actions.\n\n"
    )
    (args.out / "tradeoff.md").write_text(header + text + "\n")
    write_csv(rows, args.out / "tradeoff.csv")
    save_figure(tradeoff_figure(summaries), args.out / "tradeoff.png")
    print(text)
    print(f"wrote {args.out}/", file=sys.stderr)
    return 0
