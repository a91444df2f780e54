"""Learning agents for CPGQuad: residual PPO on the hand-tuned CPG gait (and PPO from scratch).

Needs the ``rl`` extra (torch, stable-baselines3): ``pip install "cpgquad[rl]"``; the figures of
``agents.analysis`` need ``viz`` too.

``agents.config`` holds the typed, YAML-loaded configuration; ``agents.residual_ppo`` trains
policies and ``agents.runs`` lays out their run folders and loads them (both import torch, so they
are loaded only when one of their names is asked for)::

    from agents import load_agent
    agent = load_agent("runs/<run folder>")  # or a checkpoint folder, or agents/pretrained/<gait>
"""

from __future__ import annotations

from typing import Any

from cpg_env.core.extras import require_installed

# the whole package trains or loads SB3 policies (the rl extra): say so on import, not at the first
# torch import deep inside a training run
require_installed(
    "torch", "stable_baselines3", extra="rl", needed_by="agents (training and loading policies)"
)

from agents.config import (  # noqa: E402
    Config,
    ConfigError,
    EnvConfig,
    EvalConfig,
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
    "EvalConfig",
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
