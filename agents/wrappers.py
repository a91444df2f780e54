"""The per-env Gymnasium wrappers of residual-PPO training: a gait drawn at each reset, and the
episode's mean forward speed put into the last step's ``info`` for Monitor."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym

SPEED_KEY = "episode_mean_x_velocity_m_s"
"""The ``info`` key (and Monitor column) of an episode's mean forward speed."""


class GaitSampler(gym.Wrapper):
    """Draw each episode's gait uniformly from ``gaits`` at reset, from the env's own ``np_random``.

    A gait passed explicitly in ``reset(options={"gait": ...})`` wins over the draw.
    """

    def __init__(self, env: gym.Env, gaits: Sequence[str]) -> None:
        super().__init__(env)
        if not gaits:
            raise ValueError("GaitSampler needs at least one gait")
        self.gaits = tuple(gaits)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset on a gait drawn from ``np_random`` (seeded first when ``seed`` is given)."""
        options = dict(options or {})
        if options.get("gait") is None:
            if seed is not None:
                # The env seeds np_random inside reset(), after the gait must be known: reset once
                # to seed it, so that the draw below is reproducible from the seed.
                self.env.reset(seed=seed)
                seed = None
            options["gait"] = self.gaits[int(self.np_random.integers(len(self.gaits)))]
        return self.env.reset(seed=seed, options=options)


class EpisodeSpeed(gym.Wrapper):
    """Put the episode's mean forward speed (m/s) into the last step's ``info``, for Monitor."""

    def reset(self, **kwargs):
        """Reset and clear the running speed sum."""
        self._speed_sum, self._steps = 0.0, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        """Step, accumulating ``info["x_velocity"]``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if "x_velocity" in info:
            self._speed_sum += info["x_velocity"]
            self._steps += 1
        if terminated or truncated:
            info[SPEED_KEY] = self._speed_sum / self._steps if self._steps else 0.0
        return obs, reward, terminated, truncated, info


__all__ = ["SPEED_KEY", "EpisodeSpeed", "GaitSampler"]
