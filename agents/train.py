"""Train residual (or direct) PPO on CPGQuad-v0 (also ``cpgquad-train``, or scripts/train.py in a checkout).

    python -m agents.train --gait trot
    python -m agents.train --gait trot --action-mode direct
    python -m agents.train --multi-gait trot pace bound
    python -m agents.train --config my_config.yaml --gait trot
    python -m agents.train --resume runs/CPGQuad-v0__ppo_residual_trot__0__20250101-120000
    python -m agents.train --gait trot --eval-every-steps 25000 --eval-seeds 200 201 202 203

--config defaults to the shipped layered config, agents/configs/ppo_residual.yaml (package data,
so an installed wheel has it too; agents.config.DEFAULT_CONFIG).

Each run gets a folder under --run-root (its layout: agents/runs.py). Ctrl-C stops at the next env
step and saves a final checkpoint that --resume continues from, and exits with 130; a second
Ctrl-C, whenever it comes, abandons that save (or skips it, if it had not begun), names the last
whole checkpoint and exits with 130 too. No file is torn either way: a checkpoint is written whole
or not at all.

The run evaluates its policy deterministically at step 0 and every --eval-every-steps steps (0: never)
on --eval-seeds, logs eval/* scalars and keeps the best checkpoint in <run>/best/ (the rule:
agents.config_schema.EvalConfig).

--vec-env is a matter of speed only: both kinds hand the policy float32 rewards, so the same
seed trains the same weights, bit for bit, with either.
"""

from __future__ import annotations

import argparse
import shlex
import signal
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
    parser.add_argument(
        "--variant",
        choices=("flat", "robust"),
        default=None,
        help="robust: train with pushes, a randomised body and a terrain curriculum (the config's robust layer)",
    )
    parser.add_argument(
        "--init-from",
        default=None,
        metavar="RUN|CHECKPOINT|pretrained|none",
        help="start from this policy (fine-tuning): a run or checkpoint folder, 'pretrained' for the "
        "shipped flat policy of the gait, or 'none' for a fresh policy (default: the config's train.init_from)",
    )
    parser.add_argument("--total-timesteps", type=int, default=None, help="env steps of the whole run")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument(
        "--checkpoint-every-steps", type=int, default=None, help="env steps between step checkpoints"
    )
    parser.add_argument(
        "--eval-every-steps",
        type=int,
        default=None,
        metavar="N",
        help="evaluate deterministically every N env steps and at step 0 (0: never; default: eval.every_steps)",
    )
    parser.add_argument(
        "--eval-seeds",
        type=int,
        nargs="+",
        default=None,
        metavar="SEED",
        help="the evaluation episodes' seeds",
    )
    parser.add_argument("--n-envs", type=int, default=None)
    parser.add_argument(
        "--vec-env",
        choices=("auto", "dummy", "subproc", "native"),
        default=None,
        help="envs in this process, one process each, or native: all robots in one MuJoCo call "
        "(speed only: the same seed trains the same weights)",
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
    for key in ("total_timesteps", "seed", "checkpoint_every_steps", "run_root", "exp_name", "variant"):
        if getattr(args, key) is not None:
            train_[key] = getattr(args, key)
    if args.init_from is not None:
        train_["init_from"] = None if args.init_from == "none" else args.init_from
    if args.no_progress_bar:
        train_["progress_bar"] = False
    eval_: dict[str, Any] = {}
    if args.eval_every_steps is not None:
        eval_["every_steps"] = args.eval_every_steps
    if args.eval_seeds is not None:
        eval_["seeds"] = args.eval_seeds
    sections = (("env", env), ("train", train_), ("eval", eval_))
    return {name: section for name, section in sections if section}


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


def _interrupt_once(signum: int, frame: object) -> None:
    """Ctrl-C before training starts: KeyboardInterrupt, and Ctrl-C ignored from then on (the
    program is on its way out with 130; a second press must not make that a traceback)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Resolve the config, train, and return the exit code (130 after Ctrl-C).

    As the program (``argv`` None: ``python -m agents.train``, ``cpgquad-train``), a run stopped
    by Ctrl-C leaves Ctrl-C ignored on the way out, so that no further press, even during the
    interpreter's shutdown, turns exit code 130 into a traceback.
    """
    program = argv is None
    previous = signal.getsignal(signal.SIGINT)
    if program and previous is signal.default_int_handler:
        signal.signal(signal.SIGINT, _interrupt_once)
    interrupted = False
    try:
        args = parse_args(argv)
        overrides = overrides_from(args)
        command = invocation(argv)
        if args.resume is not None:
            if args.config is not None or args.gait is not None:
                raise ConfigError("--resume uses the run's own config.yaml; drop --config and --gait")
            config = with_overrides(load_config(args.resume / CONFIG_FILE), overrides)
            train(config, resume=args.resume, command=command, exit_after_ctrl_c=program)
        else:
            config = resolve_config(args.config or DEFAULT_CONFIG, gait=args.gait, overrides=overrides)
            train(config, command=command, exit_after_ctrl_c=program)
    except (ConfigError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        interrupted = True
        if program:  # (the handlers above have done so already; a KeyboardInterrupt raised by code has not)
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        return 130
    finally:
        if program and not interrupted:
            signal.signal(signal.SIGINT, previous)
    return 0


__all__ = ["invocation", "main", "overrides_from", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
