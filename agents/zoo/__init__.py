"""RL Baselines3 Zoo (``rl_zoo3``) support for ``CPGQuad-v0``: hyperparameters and a launcher.

``pip install "cpgquad[zoo]"``, then::

    python -m agents.zoo train --algo ppo --env CPGQuad-v0 -f logs
    python -m agents.zoo enjoy --algo ppo --env CPGQuad-v0 -f logs --no-render -n 1000
    python -m agents.zoo record_video --algo ppo --env CPGQuad-v0 -f logs -n 1000

``python -m agents.zoo`` imports :mod:`cpg_env` (registering the env, and choosing headless EGL
rendering where there is no display) and hands the rest of the command line to rl_zoo3's own
``train``, ``enjoy`` or ``record_video``; ``train`` reads this package's hyperparameters
(:data:`HYPERPARAMS_FILE`, ``ppo.yml``) unless ``--conf-file`` is given. With rl_zoo3's own
entry point, pass them yourself: ``python -m rl_zoo3.train --algo ppo --env CPGQuad-v0
--gym-packages cpg_env --conf-file agents.zoo`` (a module name: rl_zoo3 reads its
``hyperparams``) or ``--conf-file <HYPERPARAMS_FILE>``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cpg_env.core.extras import install_hint

HYPERPARAMS_FILE = Path(__file__).with_name("ppo.yml")
"""The rl_zoo3 hyperparameters file (``CPGQuad-v0:`` key): residual PPO with the project's defaults."""

INSTALL_HINT = install_hint("zoo")


def load_hyperparams() -> dict[str, Any]:
    """The hyperparameters file as rl_zoo3 reads it: ``{"CPGQuad-v0": {...}}``, a fresh copy each call."""
    from cpg_env.core.yaml_loader import read_yaml_file

    return read_yaml_file(HYPERPARAMS_FILE, "zoo hyperparameters file")


def __getattr__(name: str) -> Any:
    # ``--conf-file agents.zoo``: rl_zoo3 reads ``module.hyperparams`` and then edits that dict,
    # so every read gets its own copy.
    if name == "hyperparams":
        return load_hyperparams()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
