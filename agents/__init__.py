"""Learning agents for CPGQuad: residual PPO on the hand-tuned CPG gait (and PPO from scratch).

``agents.config`` holds the typed, YAML-loaded configuration; ``agents.residual_ppo`` trains and
loads policies (it imports torch, so it is loaded only when one of its names is asked for)::

    from agents import ResidualPolicyAgent
    agent = ResidualPolicyAgent.load("runs/<run folder>")
"""

from __future__ import annotations

from typing import Any

from agents.config import (
    Config,
    ConfigError,
    EnvConfig,
    PPOConfig,
    TrainConfig,
    load_config,
    resolve_config,
    to_yaml,
)

_LAZY = ("ResidualPolicyAgent", "load_policy", "train", "make_vec_env", "run_episode")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from agents import residual_ppo

        return getattr(residual_ppo, name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")


__all__ = [
    "Config",
    "ConfigError",
    "EnvConfig",
    "PPOConfig",
    "ResidualPolicyAgent",
    "TrainConfig",
    "load_config",
    "load_policy",
    "make_vec_env",
    "resolve_config",
    "run_episode",
    "to_yaml",
    "train",
]
