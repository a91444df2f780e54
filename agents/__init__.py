"""Learning agents for CPGQuad: residual PPO on the hand-tuned CPG gait (and PPO from scratch).

``agents.config`` holds the typed, YAML-loaded configuration; ``agents.residual_ppo`` trains
policies and ``agents.runs`` lays out their run folders and loads them (both import torch, so they
are loaded only when one of their names is asked for)::

    from agents import load_agent
    agent = load_agent("runs/<run folder>")  # or a checkpoint folder, or agents/pretrained/<gait>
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

_LAZY = {
    "ResidualPolicyAgent": "residual_ppo",
    "train": "residual_ppo",
    "make_vec_env": "residual_ppo",
    "load_agent": "runs",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"agents.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")


__all__ = [
    "Config",
    "ConfigError",
    "EnvConfig",
    "PPOConfig",
    "ResidualPolicyAgent",
    "TrainConfig",
    "load_agent",
    "load_config",
    "make_vec_env",
    "resolve_config",
    "to_yaml",
    "train",
]
