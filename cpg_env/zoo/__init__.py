"""Where the RL Baselines3 Zoo recipes lived before they moved to :mod:`agents.zoo` (they train
SB3 policies, which is the agents' job, not the env's).

Kept so that saved work still runs: rl-zoo3 command lines with ``--conf-file cpg_env.zoo`` (it
reads ``hyperparams``), ``python -m cpg_env.zoo``, and models that name
``cpg_env.zoo.policy.ResidualMlpPolicy``. Every name is looked up in ``agents.zoo``.
"""

from typing import Any

from agents import zoo as _zoo


def __getattr__(name: str) -> Any:
    return getattr(_zoo, name)
