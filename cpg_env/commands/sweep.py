"""Sweep the CPG's frequency (ω = 2πf), r0 or g for some gaits: speed and cost of transport curves
(``cpgquad sweep``, or scripts/sweep_params.py in a checkout).

    cpgquad sweep --gaits trot bound --param frequency_hz --values 0.6 0.9 1.2 1.5 1.8 2.1
    cpgquad sweep --gaits trot pace --param all --seeds 3 --episode-s 20   # the default sweep
    cpgquad sweep --param frequency_hz --ray auto    # on a running Ray cluster

Each (gait, value, seed) is one open-loop episode with the gait's mapping from cpg_env/configs/mapping.yaml
(and its tuned frequency, unless frequency is swept). Writes, per parameter, ``sweep_<param>.csv``
(one row per episode), ``sweep_<param>.md`` (mean ± std per gait and value) and
``sweep_<param>.png`` (speed and CoT curves, error bars = std over seeds) into --out.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from cpg_env.batch.executor import Executor, add_executor_arguments, executor_from_args
from cpg_env.cli import invoked_as
from cpg_env.core.gaits import gait_names
from cpg_env.lab.episode_flags import EpisodeFlags
from cpg_env.lab.sweeps import (
    DEFAULT_VALUES,
    PARAM_NOTES,
    SWEEP_PARAMS,
    summarize_sweep,
    sweep,
    sweep_markdown,
    write_sweep_csv,
)
from cpg_env.viz.plots import save_figure, sweep_figure

FLAGS = EpisodeFlags(seeds=3, episode_s=20.0, out=Path("results/sweeps"), first_seed_flag=False)
"""A sweep runs seeds 0..n-1 (no --first-seed)."""


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--gaits", nargs="+", choices=gait_names(), default=["trot", "pace"], help="gaits to sweep"
    )
    p.add_argument("--param", choices=[*SWEEP_PARAMS, "all"], default="all", help="parameter to sweep")
    p.add_argument(
        "--values",
        nargs="+",
        type=float,
        help="values to sweep (default: sweeps.DEFAULT_VALUES; not with --param all)",
    )
    FLAGS.add_to(p, seeds="seeds per value (0..n-1)")
    add_executor_arguments(p, workers=2)  # --workers N, --ray [ADDRESS]
    args = FLAGS.check(p, p.parse_args(argv))
    if args.param == "all" and args.values:
        p.error("--values needs a single --param")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Sweep, summarise, plot."""
    args = parse_args(argv)
    params = list(SWEEP_PARAMS) if args.param == "all" else [args.param]
    args.out.mkdir(parents=True, exist_ok=True)
    command = shlex.join([*invoked_as(["cpgquad", "sweep"]), *(sys.argv[1:] if argv is None else argv)])
    (args.out / "command.txt").write_text(command + "\n")
    with executor_from_args(args) as executor:
        for param in params:
            _sweep_one(args, param, command, executor)
    return 0


def _sweep_one(args: argparse.Namespace, param: str, command: str, executor: Executor) -> None:
    """Sweep one parameter on ``executor``; write its csv, md and png."""
    start = time.perf_counter()
    values = args.values or DEFAULT_VALUES[param]
    rows = sweep(args.gaits, param, values, EpisodeFlags.seed_range(args), args.episode_s, executor=executor)
    points = summarize_sweep(rows)
    write_sweep_csv(rows, args.out / f"sweep_{param}.csv")
    table = f"# {param} sweep\n\n{PARAM_NOTES[param]}.\n\nCommand: `{command}`\n\n" + sweep_markdown(
        points, param
    )
    (args.out / f"sweep_{param}.md").write_text(table)
    figure = save_figure(sweep_figure(points, param, args.episode_s), args.out / f"sweep_{param}.png")
    print(table)
    print(f"wrote {figure} and its csv/md in {time.perf_counter() - start:.0f} s\n")
