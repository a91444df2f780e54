"""Tune the hip mapping per gait and/or shared: the most speed among candidates that stay entrained.

``cpgquad tune`` (or scripts/tune_mapping.py in a checkout) searches the offsets, scales, the hind
footfall delay and optionally the frequency.

    cpgquad tune --tune-frequency --shared --write cpg_env/configs/mapping.yaml
    cpgquad tune --gaits trot bound --budget 60 --episode-s 5    # a quick look
    cpgquad tune --gaits trot --ray auto       # score candidates on a running Ray cluster

The flags are generated (with tyro) from :class:`cpg_env.tuning.tuner.TuningConfig` and
:class:`cpg_env.tuning.search_space.SearchSpace`, whose field docstrings are the help: ``--help`` lists
them. Each set is searched on seeds 0..--seeds-1 with --episode-s episodes (see cpg_env.tuning.objective for the
objective: entrainment is a constraint), then validated on --validation-seeds fresh seeds (1000,
1001, ...) of 20 s. Writes
``summary.csv``, ``summary.md``, ``convergence.csv`` and ``command.txt`` into --out; with --write,
merges the tuned sets (and their figures) into that mapping.yaml, keeping the entries not tuned.
"""

from __future__ import annotations

import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import tyro

from cpg_env.batch.executor import RayNotInstalledError
from cpg_env.cli import invoked_as
from cpg_env.core.gaits import gait_names
from cpg_env.tuning.report import write_outputs
from cpg_env.tuning.tuner import TuningConfig, run_tuning


@dataclass(frozen=True)
class TuneMapping:
    """Tune the hip mapping per gait and/or shared, validate it, and write the summaries."""

    tuning: TuningConfig = field(default_factory=lambda: TuningConfig(gaits=gait_names()))
    """What to tune and how (every flag but the three below)."""
    out: Path = Path("results/tuning")
    """Folder for the summaries."""
    write: Path | None = None
    """Merge the tuned sets (and their figures) into this mapping.yaml."""
    keep_better: bool = False
    """With --write, keep an existing entry whose search (same objective) scored higher."""


def parse_args(argv: Sequence[str] | None) -> TuneMapping:
    """The command line, generated from the dataclasses (``--tuning.space.offset-rad`` is ``--offset-bounds``)."""
    return tyro.cli(
        TuneMapping,
        args=argv,
        description=__doc__.split("\n\n")[0],
        config=(tyro.conf.OmitArgPrefixes,),
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Tune, validate, write."""
    args = parse_args(argv)
    config = args.tuning
    command = shlex.join([*invoked_as(["cpgquad", "tune"]), *(sys.argv[1:] if argv is None else argv)])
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

    try:
        sets = run_tuning(config, progress)
    except RayNotInstalledError as err:
        raise SystemExit(f"--ray: {err}") from err
    print()
    paths = write_outputs(sets, args.out, command, args.write, args.keep_better)
    print(paths["md"].read_text())
    print(f"wrote {', '.join(str(p) for p in paths.values())} in {time.perf_counter() - start:.0f} s")
    return 0
