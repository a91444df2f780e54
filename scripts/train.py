"""Train residual (or direct) PPO on CPGQuad-v0.

    python scripts/train.py --config configs/ppo_residual.yaml --gait trot
    python scripts/train.py --config configs/ppo_residual.yaml --gait trot --action-mode direct
    python scripts/train.py --config configs/ppo_residual.yaml --multi-gait trot pace bound
    python scripts/train.py --resume runs/CPGQuad-v0__ppo_residual_trot__0__20250101-120000

Each run gets a folder under --run-root (its layout: agents/runs.py). Ctrl-C stops at the next env
step and saves a final checkpoint that --resume continues from; a second Ctrl-C abandons that
save (the checkpoint is written whole or not at all) and names the last whole checkpoint.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    # `python scripts/train.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.config import ConfigError, load_config, resolve_config, with_overrides
from agents.residual_ppo import train
from agents.runs import CONFIG_FILE


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--config", type=Path, default=None, help="layered config YAML (default: configs/ppo_residual.yaml)"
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
        choices=("auto", "dummy", "subproc"),
        default=None,
        help="envs in this process, or one process each",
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


def main(argv: list[str] | None = None) -> int:
    """Resolve the config, train, and return the exit code."""
    args = parse_args(argv)
    overrides = overrides_from(args)
    try:
        if args.resume is not None:
            if args.config is not None or args.gait is not None:
                raise ConfigError("--resume uses the run's own config.yaml; drop --config and --gait")
            config = with_overrides(load_config(args.resume / CONFIG_FILE), overrides)
            train(config, resume=args.resume)
        else:
            config_path = (
                args.config or Path(__file__).resolve().parent.parent / "configs" / "ppo_residual.yaml"
            )
            config = resolve_config(config_path, gait=args.gait, overrides=overrides)
            train(config)
    except (ConfigError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
