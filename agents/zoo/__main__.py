"""``python -m agents.zoo {train,enjoy,record_video} [rl_zoo3 arguments]``.

Imports :mod:`cpg_env` (which registers ``CPGQuad-v0`` and sets ``MUJOCO_GL=egl`` where there is no
display), then runs rl_zoo3's own entry point with the remaining arguments. ``--env`` defaults
to ``CPGQuad-v0``, and ``train``'s ``--conf-file`` to this package's hyperparameters. This also
covers ``record_video``, which has no ``--gym-packages`` option of its own.
"""

from __future__ import annotations

import importlib
import runpy
import sys

import cpg_env
from agents.zoo import INSTALL_HINT

COMMANDS: dict[str, str] = {
    "train": "rl_zoo3.train",
    "enjoy": "rl_zoo3.enjoy",
    "record_video": "rl_zoo3.record_video",
}
"""Command -> rl_zoo3 module; ``train`` and ``enjoy`` have a function of that name, ``record_video``
runs as a script."""

USAGE = f"""usage: python -m agents.zoo {{{",".join(COMMANDS)}}} [rl_zoo3 arguments]

Runs rl_zoo3's train / enjoy / record_video with {cpg_env.ENV_ID} registered. Defaults added
unless given: --env {cpg_env.ENV_ID}; for train, --conf-file agents.zoo (agents/zoo/ppo.yml).
`python -m agents.zoo train --help` shows rl_zoo3's own options. Needs: {INSTALL_HINT}"""


def _has_option(args: list[str], *names: str) -> bool:
    return any(arg == name or arg.startswith(name + "=") for arg in args for name in names)


def with_defaults(command: str, args: list[str]) -> list[str]:
    """``args`` with ``--env CPGQuad-v0`` (and, for ``train``, ``--conf-file agents.zoo``) added
    where the caller did not give them."""
    args = list(args)
    if not _has_option(args, "--env"):
        args = ["--env", cpg_env.ENV_ID, *args]
    if command == "train" and not _has_option(args, "-conf", "--conf-file"):
        args = [*args, "--conf-file", "agents.zoo"]
    return args


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE)
        raise SystemExit(0 if argv else 2)
    command, args = argv[0], argv[1:]
    if command not in COMMANDS:
        raise SystemExit(f"unknown command {command!r}; use one of {', '.join(COMMANDS)}\n\n{USAGE}")
    module_name = COMMANDS[command]
    try:
        module = importlib.import_module(module_name) if command != "record_video" else None
        if module is None:
            importlib.import_module("rl_zoo3.utils")  # what record_video imports, checked up front
    except ModuleNotFoundError as error:
        missing = error.name or "a dependency"
        if missing.split(".")[0] == "rl_zoo3":
            missing = "rl_zoo3"
        raise SystemExit(
            f"python -m agents.zoo {command} needs RL Baselines3 Zoo (rl_zoo3) and its dependencies; "
            f"{missing} is not installed: {INSTALL_HINT}"
        ) from error
    sys.argv = [f"python -m agents.zoo {command}", *with_defaults(command, args)]
    if module is None:
        runpy.run_module(module_name, run_name="__main__", alter_sys=True)
    else:
        getattr(module, command)()


if __name__ == "__main__":
    main()
