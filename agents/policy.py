"""The residual policy's one rule: the action head starts at zero, so the first mean action is
exactly the zero residual (the hand-tuned gait); as a function for the project's PPO and as the
policy class rl-zoo3 runs name (``policy: agents.policy.ResidualMlpPolicy``)."""

from __future__ import annotations

import torch
from stable_baselines3.common.policies import ActorCriticPolicy


def zero_action_head(policy: ActorCriticPolicy) -> None:
    """Zero the action head's weights and bias.

    Ortho init (gain 0.01) would leave the mean a few hundredths off zero, which is a biased
    residual on every step; zero weights still get gradients (dL/dW = g h^T), so the head learns.
    """
    with torch.no_grad():
        policy.action_net.weight.zero_()
        policy.action_net.bias.zero_()


class ResidualMlpPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` whose action head starts at zero weights and bias
    (:func:`zero_action_head`), as the project's ``ppo.zero_init_action_mean`` does. A saved
    model's weights replace these at load, so loading needs only this class to be importable."""

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        zero_action_head(self)
