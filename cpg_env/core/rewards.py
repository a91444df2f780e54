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

    def forward(self, x_velocity: float) -> float:
        """The forward term: ``forward * v_x``, or with a target speed the tracking kernel's."""
        w = self.weights
        if self.target_speed is None:
            return w.forward * x_velocity
        return w.forward * math.exp(-(((x_velocity - self.target_speed) / w.tracking_sigma_m_s) ** 2))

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
        terms = {
            "reward_forward": self.forward(x_velocity),
            "reward_healthy": w.healthy if healthy else 0.0,
            "reward_energy": -w.energy * power_w,
            # ndarray.dot: the BLAS ddot of action @ action (the same bits) at half its dispatch cost
            "reward_action": -w.action * float(action.dot(action)),
            "reward_drift": -w.drift * y_velocity**2,
            "reward_yaw": -w.yaw * heading**2,
        }
        if self.footfall is None:
            reward = sum(terms.values())
            terms["reward_gait"] = 0.0  # (not added: the sum stays bit-identical to the six terms')
            return reward, terms
        terms["reward_gait"] = w.gait * self.footfall.update(contacts, phase)
        return sum(terms.values()), terms


class RewardBatch:
    """Many envs' :class:`Reward` in batched form, for the native vector env: each term is the
    same IEEE operation on each env's numbers as there (``-w * x`` is the negated weight times x),
    with the squares and the dot products on Python floats and numpy's 1-D product, which a
    batched numpy square or product may round differently; a tracked speed's kernel and the
    footfall score come from each env's own :class:`Reward`, and each env's terms are summed by
    Python's ``sum`` in their order, as there."""

    def __init__(self, rewards: list[Reward]) -> None:
        self.rewards = rewards
        signs = {"forward": 1.0, "healthy": 1.0, "energy": -1.0, "action": -1.0, "drift": -1.0, "yaw": -1.0}
        self._weights = {
            name: np.array([getattr(r.weights, name) * sign for r in rewards]) for name, sign in signs.items()
        }
        self._tracking = [i for i, r in enumerate(rewards) if r.target_speed is not None]
        self._footfall = [i for i, r in enumerate(rewards) if r.footfall is not None]
        self._pays_gait = [r.footfall is not None for r in rewards]

    def __call__(
        self,
        x_velocity: np.ndarray,
        y_velocity: np.ndarray,
        power_w: np.ndarray,
        actions: np.ndarray,
        healthy: np.ndarray,
        heading: list[float],
        contacts: np.ndarray,
        phase: list[float],
        paid: np.ndarray,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Every env's reward and its terms (arrays by :data:`REWARD_NAMES`); the envs ``paid``
        leaves out (a non-finite step) get 0 and leave their footfall score untouched."""
        w, fine = self._weights, paid.tolist()
        terms = {
            "reward_forward": w["forward"] * x_velocity,
            "reward_healthy": np.where(healthy, w["healthy"], 0.0),
            "reward_energy": w["energy"] * power_w,
            "reward_action": w["action"] * np.array([float(a @ a) for a in actions]),
            "reward_drift": w["drift"] * np.array([v**2 for v in y_velocity.tolist()]),
            "reward_yaw": w["yaw"] * np.array([h**2 for h in heading]),
            "reward_gait": np.zeros(len(self.rewards)),
        }
        for i in self._tracking:
            if fine[i]:
                terms["reward_forward"][i] = self.rewards[i].forward(float(x_velocity[i]))
        for i in self._footfall:
            if fine[i]:
                terms["reward_gait"][i] = self.rewards[i].weights.gait * self.rewards[i].footfall.update(
                    contacts[i], phase[i]
                )
        if not paid.all():
            for values in terms.values():
                values[~paid] = 0.0
        rows = zip(*(terms[name].tolist() for name in REWARD_NAMES), strict=True)
        # without a gait-keeping term the sum is the six terms', not plus 0.0, as in Reward
        rewards = [
            sum(row) if gait else sum(row[:-1]) for row, gait in zip(rows, self._pays_gait, strict=True)
        ]
        return np.array(rewards), terms


__all__ = ["REWARD_NAMES", "Reward", "RewardBatch"]
