"""Speed against footfall fidelity over the gait-keeping reward's weight.

    for w in 0 0.5 1 2; do
        python scripts/train.py --gait trot --gait-weight $w --exp-name g$w --run-root runs/tradeoff
    done
    python scripts/gait_tradeoff.py runs/tradeoff/CPGQuad-v0__* --out results/tradeoff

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

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tqdm import tqdm

from agents.analysis.gait_tradeoff import tradeoff_figure, tradeoff_markdown, tradeoff_rows, tradeoff_summary
from agents.config import ConfigError
from agents.runs import load_agent
from cpg_env.batch.tables import write_csv
from cpg_env.viz.plots import save_figure


def main(argv: Sequence[str] | None = None) -> int:
    """Evaluate, write the outputs, print the table; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR", help="residual runs of one gait")
    p.add_argument("--seeds", type=int, default=10, help="evaluation seeds per run")
    p.add_argument("--first-seed", type=int, default=100, help="seeds are first, first + 1, ...")
    p.add_argument("--episode-s", type=float, default=20.0, help="episode length in simulated seconds")
    p.add_argument("--out", type=Path, default=Path("results/tradeoff"), help="output folder")
    args = p.parse_args(argv)
    if args.seeds < 1 or args.episode_s <= 0:
        p.error("--seeds must be >= 1 and --episode-s > 0")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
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


if __name__ == "__main__":
    raise SystemExit(main())
