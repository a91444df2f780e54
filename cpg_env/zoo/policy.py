"""The residual policy for RL Baselines3 Zoo runs (``policy: cpg_env.zoo.policy.ResidualMlpPolicy``)."""

from __future__ import annotations

import torch
from stable_baselines3.common.policies import ActorCriticPolicy


class ResidualMlpPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` whose action head starts at zero weights and bias.

    The initial mean action is then exactly the zero residual (the hand-tuned gait), as with the
    project's ``ppo.zero_init_action_mean``; ortho init (gain 0.01) would leave it a few
    hundredths off. Zero weights still get gradients (dL/dW = g h^T), so the head learns. A saved
    model's weights replace these at load, so loading needs only this class to be importable.
    """

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        with torch.no_grad():
            self.action_net.weight.zero_()
            self.action_net.bias.zero_()
