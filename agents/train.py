"""Train residual (or direct) PPO on CPGQuad-v0 (also ``cpgquad-train``, or scripts/train.py in a checkout).

    python -m agents.train --gait trot
    python -m agents.train --gait trot --action-mode direct
    python -m agents.train --multi-gait trot pace bound
    python -m agents.train --config my_config.yaml --gait trot
    python -m agents.train --resume runs/CPGQuad-v0__ppo_residual_trot__0__20250101-120000

--config defaults to the shipped layered config, agents/configs/ppo_residual.yaml (package data,
so an installed wheel has it too; agents.config.DEFAULT_CONFIG).

Each run gets a folder under --run-root (its layout: agents/runs.py). Ctrl-C stops at the next env
step and saves a final checkpoint that --resume continues from; a second Ctrl-C abandons that
save (the checkpoint is written whole or not at all) and names the last whole checkpoint.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any

from agents.config import DEFAULT_CONFIG, ConfigError, load_config, resolve_config, with_overrides
from agents.residual_ppo import train
from agents.runs import CONFIG_FILE


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="layered config YAML (default: the shipped agents/configs/ppo_residual.yaml)",
    )
    parser.add_argument("--gait", default=None, help="gait to train (default: the config's env.gait)")
    parser.add_argument(
        "--multi-gait", nargs="+", default=None, metavar="GAIT", help="draw each episode's gait from these"
    )
    parser.add_argument(
        "--action-mode",
        choices=("residual", "direct"),
        default=None,
        help="residual on the CPG, or hip targets from scratch",
    )
    parser.add_argument(
        "--gait-weight",
        type=float,
        default=None,
        metavar="W",
        help="weight of the gait-keeping reward term (env.reward_weights.gait)",
    )
    parser.add_argument("--total-timesteps", type=int, default=None, help="env steps of the whole run")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument(
        "--checkpoint-every-steps", type=int, default=None, help="env steps between step checkpoints"
    )
    parser.add_argument("--n-envs", type=int, default=None)
    parser.add_argument(
        "--vec-env",
        choices=("auto", "dummy", "subproc", "native"),
        default=None,
        help="envs in this process, one process each, or native: all robots in one MuJoCo call",
    )
    parser.add_argument(
        "--run-root", default=None, help="folder for run folders (default: the config's train.run_root)"
    )
    parser.add_argument("--exp-name", default=None)
    parser.add_argument("--no-progress-bar", action="store_true", help="print log lines only")
    parser.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="RUN_DIR",
        help="continue this run from its latest checkpoint",
    )
    return parser.parse_args(argv)


def overrides_from(args: argparse.Namespace) -> dict[str, Any]:
    """Nested config overrides for the options given on the command line."""
    env: dict[str, Any] = {}
    train_: dict[str, Any] = {}
    if args.multi_gait is not None:
        env["multi_gait"] = args.multi_gait
    if args.action_mode is not None:
        env["action_mode"] = args.action_mode
    if args.n_envs is not None:
        env["n_envs"] = args.n_envs
    if args.gait_weight is not None:
        env["reward_weights"] = {"gait": args.gait_weight}
    if args.vec_env is not None:
        env["vec_env"] = args.vec_env
    for key in ("total_timesteps", "seed", "checkpoint_every_steps", "run_root", "exp_name"):
        if getattr(args, key) is not None:
            train_[key] = getattr(args, key)
    if args.no_progress_bar:
        train_["progress_bar"] = False
    return {name: section for name, section in (("env", env), ("train", train_)) if section}


def invocation(argv: list[str] | None = None) -> str | None:
    """The command line a run records in command.txt when this module or ``cpgquad-train`` is the
    program (``python -m agents.train ...``, not the installed file's path); None otherwise
    (:func:`agents.residual_ppo.train` then records ``sys.argv``, e.g. ``python scripts/train.py ...``)."""
    if argv is not None or not sys.argv:
        return None
    program = Path(sys.argv[0])
    if program.name == "cpgquad-train":
        return shlex.join(["cpgquad-train", *sys.argv[1:]])
    if program.suffix == ".py" and program.resolve() == Path(__file__).resolve():
        return shlex.join([Path(sys.executable).name, "-m", "agents.train", *sys.argv[1:]])
    return None


def main(argv: list[str] | None = None) -> int:
    """Resolve the config, train, and return the exit code."""
    args = parse_args(argv)
    overrides = overrides_from(args)
    command = invocation(argv)
    try:
        if args.resume is not None:
            if args.config is not None or args.gait is not None:
                raise ConfigError("--resume uses the run's own config.yaml; drop --config and --gait")
            config = with_overrides(load_config(args.resume / CONFIG_FILE), overrides)
            train(config, resume=args.resume, command=command)
        else:
            config = resolve_config(args.config or DEFAULT_CONFIG, gait=args.gait, overrides=overrides)
            train(config, command=command)
    except (ConfigError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


__all__ = ["invocation", "main", "overrides_from", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
