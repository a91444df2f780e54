"""Distil the shipped per-gait policies into one policy for every gait (DAgger; agents/distill.py).

``cpgquad distill``, or scripts/distill_multi_gait.py in a checkout.

    cpgquad distill
    cpgquad distill --rounds 4 --episodes-per-gait 2 --run-root runs
    cpgquad compare-multi-gait runs/CPGQuad-v0__distilled_multi-...  --first-seed 4000

Each gait's teacher is its policy in --pretrained-dir; a gait without one is taught the zero
residual (the hand-tuned CPG). The student is a run folder like a training run's.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from agents.config import DEFAULT_CONFIG, ConfigError, resolve_config
from agents.distill import DistillSettings, distill
from agents.pretrained import MULTI_GAIT, PRETRAINED_DIR, list_pretrained
from agents.runs import load_agent
from cpg_env.cli import invoked_as
from cpg_env.core.gaits import gait_names


def main(argv: Sequence[str] | None = None) -> int:
    """Distil and print the run folder; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gaits", nargs="+", default=list(gait_names()), help="gaits of the student")
    p.add_argument("--pretrained-dir", type=Path, default=PRETRAINED_DIR, help="where the teachers are")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    p.add_argument("--net-arch", type=int, nargs="+", default=[256, 256], help="the student's hidden layers")
    p.add_argument("--rounds", type=int, default=DistillSettings.rounds)
    p.add_argument("--episodes-per-gait", type=int, default=DistillSettings.episodes_per_gait)
    p.add_argument("--epochs", type=int, default=DistillSettings.epochs)
    p.add_argument("--seed", type=int, default=DistillSettings.seed)
    p.add_argument("--run-root", default="runs", help="folder for the run folder")
    args = p.parse_args(argv)
    try:
        overrides = {
            "env": {"multi_gait": args.gaits},
            "ppo": {"net_arch": args.net_arch},
            "train": {"exp_name": "distilled", "run_root": args.run_root, "seed": args.seed},
        }
        config = resolve_config(args.config, overrides=overrides)
        shipped = {g: path for g, path in list_pretrained(args.pretrained_dir).items() if g != MULTI_GAIT}
        teachers = {g: load_agent(shipped[g]) if g in shipped else None for g in args.gaits}
        settings = DistillSettings(
            rounds=args.rounds, episodes_per_gait=args.episodes_per_gait, epochs=args.epochs, seed=args.seed
        )
        print(f"teachers: {', '.join(g + (' (CPG)' if t is None else '') for g, t in teachers.items())}")
        run = distill(
            config,
            teachers,
            settings,
            command=shlex.join(
                [*invoked_as(["cpgquad", "distill"]), *(sys.argv[1:] if argv is None else argv)]
            ),
        )
    except (ConfigError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {run}")
    return 0
