"""Train a grid of train.py configurations (gaits × seeds × hyperparameter values) as Ray Tune trials.

    python scripts/train_grid.py --gaits trot pace --seeds 0 1 --set ppo.learning_rate=1e-4,3e-4
    python scripts/train_grid.py --gaits trot --seeds 0 1 2 --total-timesteps 200000 --ray auto
    python scripts/train_grid.py --name grid-lr --gaits trot --seeds 0 --set ppo.n_steps=512,1024   # rerun: resumes

Each trial is one train.py run (agents/residual_ppo.train) in its ordinary run folder under
``--run-root/<name>/``; a trial whose worker dies is restarted by Tune and resumes from its newest
checkpoint, and rerunning with the same ``--name`` resumes the whole grid. Needs the Ray extra
(``pip install "cpgquad[ray]"``); the arguments are checked before Ray is looked for. Each trial
holds --cpus-per-trial CPUs (default: its env.n_envs, or what the cluster's largest node has
where that is fewer); asking for more than any node has fails at once on a fresh local cluster,
and after --schedule-timeout-s on a running one. Ends with one table across trials, also written
to ``<run-root>/<name>/summary.md``; the exit code is 1 unless every trial is "done" (finished,
with steps trained). The grid's logic is agents/grid.py.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.config import DEFAULT_CONFIG, ConfigError
from agents.grid import (
    DEFAULT_SCHEDULE_TIMEOUT_S,
    GridSpec,
    default_name,
    grid_markdown,
    grid_trials,
    parse_sets,
    run_grid,
)
from cpg_env.batch.executor import RayNotInstalledError
from cpg_env.core.gaits import gait_names


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="layered config YAML, as train.py's")
    p.add_argument(
        "--gaits", nargs="+", choices=gait_names(), default=["trot"], help="one trial set per gait"
    )
    p.add_argument("--seeds", nargs="+", type=int, default=[0], help="train.seed values")
    p.add_argument(
        "--set",
        dest="sets",
        nargs="+",
        default=[],
        metavar="SECTION.KEY=V1,V2",
        help="hyperparameter values to cross (e.g. ppo.learning_rate=1e-4,3e-4 ppo.n_epochs=5,10)",
    )
    p.add_argument("--total-timesteps", type=int, help="train.total_timesteps of every trial")
    p.add_argument("--name", default=None, help="the grid's folder under --run-root (default: grid-<time>)")
    p.add_argument("--run-root", type=Path, default=Path("runs"), help="folder for the grid's folder")
    p.add_argument(
        "--cpus-per-trial",
        type=float,
        help="Ray CPUs each trial holds (default: the config's env.n_envs, at most the largest node's CPUs)",
    )
    p.add_argument("--max-failures", type=int, default=3, help="restarts of a trial whose worker died")
    p.add_argument(
        "--schedule-timeout-s",
        type=float,
        default=DEFAULT_SCHEDULE_TIMEOUT_S,
        help="on a running cluster, fail after this long with no trial able to start (default: %(default)s)",
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default="local",
        metavar="ADDRESS",
        help="'auto' or the address of a running Ray cluster (default: a fresh local one)",
    )
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the grid and print its summary."""
    args = parse_args(argv)
    overrides = {"train": {"progress_bar": False}}
    if args.total_timesteps is not None:
        overrides["train"]["total_timesteps"] = args.total_timesteps
    try:
        spec = GridSpec(args.name or default_name(), str(args.run_root), str(args.config), overrides)
        trials = grid_trials(args.gaits, args.seeds, parse_sets(args.sets))
        print(f"{len(trials)} trial(s) in {spec.grid_root}")
        rows = run_grid(
            spec,
            trials,
            address=args.ray,
            cpus_per_trial=args.cpus_per_trial,
            max_failures=args.max_failures,
            schedule_timeout_s=args.schedule_timeout_s,
        )
    except (ConfigError, FileNotFoundError, RayNotInstalledError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    table = grid_markdown(rows)
    (spec.grid_root / "summary.md").write_text(f"# Training grid {spec.name}\n\n{table}\n")
    print(table)
    for row in rows:
        if row["status"] == "error":
            print(f"{row['trial']}: {row['error']}", file=sys.stderr)
        elif row["status"] != "done":
            print(f"{row['trial']}: {row['status']}: no step checkpoint in {row['run_dir']}", file=sys.stderr)
    return 0 if all(row["status"] == "done" for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
