"""A trained residual policy as a user holds it: the PPO model with its saved observation
normalisation and its run's config, acting on raw env observations."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from agents.config import Config
from agents.envs import make_env
from cpg_env.core.env_config import WORLD_SETTINGS


class ResidualPolicyAgent:
    """A trained policy that acts on raw env observations (it applies the saved normalisation).

    ``agents.runs.load_agent("runs/<run>")`` (or a checkpoint or shipped policy folder), then
    ``action, _ = agent.predict(obs)`` for an observation from a plain ``gym.make`` env.
    """

    def __init__(
        self, model: PPO, obs_normalizer: VecNormalize | None = None, config: Config | None = None
    ) -> None:
        self.model = model
        self.obs_normalizer = obs_normalizer
        if obs_normalizer is not None:
            obs_normalizer.training = False  # evaluation never moves the statistics
        self.config = config

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training."""
        if self.obs_normalizer is None:
            return np.asarray(obs)
        return self.obs_normalizer.normalize_obs(np.asarray(obs))

    def predict(
        self,
        obs: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """(action, state) for one raw observation or a batch of them."""
        return self.model.predict(self.normalize_obs(obs), state, episode_start, deterministic)

    # Picklable, so that a process pool or Ray can run it: a VecNormalize loaded on its own (no
    # venv) lacks what its own __getstate__ deletes, so its statistics travel as a plain dict.
    _VENV_ONLY = ("venv", "class_attributes", "returns")

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        if self.obs_normalizer is not None:
            stats = vars(self.obs_normalizer)
            state["obs_normalizer"] = {k: v for k, v in stats.items() if k not in self._VENV_ONLY}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        stats = state.get("obs_normalizer")
        if isinstance(stats, dict):
            normalizer = VecNormalize.__new__(VecNormalize)
            normalizer.__dict__.update(stats)
            normalizer.venv = None
            state = state | {"obs_normalizer": normalizer}
        self.__dict__.update(state)

    def task_env_kwargs(self) -> dict[str, Any]:
        """The env settings the policy is tied to (gait, mapping, drive, reward...) without the world
        it trained in (:data:`~cpg_env.core.env_config.WORLD_SETTINGS`: kicks, body, ground), for an
        evaluation agent that is judged in the world the evaluation sets; {} without a config."""
        if self.config is None:
            return {}
        return {k: v for k, v in self.config.env.env_kwargs().items() if k not in WORLD_SETTINGS}

    def make_env(self, **env_overrides: Any) -> gym.Env:
        """A raw env as in training (``env_overrides`` replace keyword arguments, e.g. ``gait``)."""
        if self.config is None:
            raise ValueError("this agent was loaded without its run's config.yaml; build the env yourself")
        return make_env(self.config.env, **env_overrides)


__all__ = ["ResidualPolicyAgent"]
