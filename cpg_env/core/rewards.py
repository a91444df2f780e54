"""CPGQuad-v0's reward: its terms by name, each with its sign, and their sum (see ``CPGQuadEnv``)."""

from __future__ import annotations

import math

import numpy as np

from cpg_env.core.contacts import DEFAULT_CONTACT_DEBOUNCE_S
from cpg_env.core.env_config import RewardWeights
from cpg_env.core.gait_keeping import FootfallScore
from cpg_env.core.gaits import Gait

REWARD_NAMES: tuple[str, ...] = tuple(
    f"reward_{name}" for name in ("forward", "healthy", "energy", "action", "drift", "yaw", "gait")
)
"""The reward's terms, in the order they are added."""


class Reward:
    """A control step's reward terms from :class:`RewardWeights`, and the gait-keeping score's
    state (:class:`FootfallScore`, kept only when its weight is paid: at 0 nothing is computed)."""

    def __init__(self, weights: RewardWeights, target_speed: float | None, control_dt: float) -> None:
        self.weights, self.target_speed = weights, target_speed
        self.footfall = FootfallScore(control_dt, DEFAULT_CONTACT_DEBOUNCE_S) if weights.gait != 0.0 else None

    def reset(self, gait: Gait, phase: float, contacts: np.ndarray) -> None:
        """Start scoring the footfalls against ``gait``'s table."""
        if self.footfall is not None:
            self.footfall.reset(gait.phases, phase, contacts, gait.min_duty)

    def switch(self, gait: Gait) -> None:
        """Score the footfalls against ``gait``'s table from now (a schedule switched to it)."""
        if self.footfall is not None:
            self.footfall.set_table(gait.phases, gait.min_duty)

    def __call__(
        self,
        x_velocity: float,
        y_velocity: float,
        power_w: float,
        action: np.ndarray,
        healthy: bool,
        heading: float,
        contacts: np.ndarray,
        phase: float,
    ) -> tuple[float, dict[str, float]]:
        """The reward and its terms (by :data:`REWARD_NAMES`), which add up to it exactly."""
        w = self.weights
        if self.target_speed is None:
            forward = w.forward * x_velocity
        else:
            forward = w.forward * math.exp(-(((x_velocity - self.target_speed) / w.tracking_sigma_m_s) ** 2))
        terms = {
            "reward_forward": forward,
            "reward_healthy": w.healthy if healthy else 0.0,
            "reward_energy": -w.energy * power_w,
            "reward_action": -w.action * float(action @ action),
            "reward_drift": -w.drift * y_velocity**2,
            "reward_yaw": -w.yaw * heading**2,
        }
        if self.footfall is None:
            reward = sum(terms.values())
            terms["reward_gait"] = 0.0  # (not added: the sum stays bit-identical to the six terms')
            return reward, terms
        terms["reward_gait"] = w.gait * self.footfall.update(contacts, phase)
        return sum(terms.values()), terms


__all__ = ["REWARD_NAMES", "Reward"]
