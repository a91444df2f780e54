"""The open-loop agents, shaped like SB3 policies so one evaluation loop runs every agent.

A zero residual leaves the env's open-loop gait untouched, so each baseline is just "zeros" plus
the generator it needs (:class:`ZeroResidual` itself takes the env's own generator: the tuner's
and the sweeps' open loop):

- :class:`SineBaseline`: the seed's procedural gait, ``theta_i = A sin(2 pi f t + phi_i)``
  (``generator="sine"``);
- :class:`CPGBaseline`: the seed's hand-tuned CPG network (``generator="cpg"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cpg_env.lab.rollout import Agent, NamedAgent, agent_name

RESIDUAL_ACTION_DIM = 8
"""Length of CPGQuad-v0's residual action (4 offset shifts, 4 scale factors)."""


class ZeroResidual:
    """An agent that always sends a zero residual, so the env's generator alone drives the hips."""

    name: str = "zero_residual"
    generator: str | None = None
    """The generator this agent pins; None runs the env's own (whatever the caller names)."""

    def __init__(self, action_dim: int = RESIDUAL_ACTION_DIM, name: str | None = None) -> None:
        if action_dim < 1:
            raise ValueError(f"action_dim must be >= 1, got {action_dim}")
        self.action_dim = int(action_dim)
        if name is not None:
            self.name = str(name)

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The env settings this agent is only meaningful with (a fresh dict each call)."""
        pinned = {"action_mode": "residual"}
        return pinned if self.generator is None else {"generator": self.generator} | pinned

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Zeros of shape (action_dim,) for one observation, (n, action_dim) for a batch of n."""
        obs = np.asarray(observation)
        # SB3's convention: a 1-D observation is one env, a 2-D one is a batch (VecEnv).
        shape = (self.action_dim,) if obs.ndim <= 1 else (obs.shape[0], self.action_dim)
        return np.zeros(shape, dtype=np.float32), state

    def __repr__(self) -> str:
        return f"{type(self).__name__}(generator={self.generator!r})"


class SineBaseline(ZeroResidual):
    """The procedural sine gait: the env's ``generator="sine"`` with a zero residual."""

    name = "sine"
    generator = "sine"


class CPGBaseline(ZeroResidual):
    """The hand-tuned CPG: the env's ``generator="cpg"`` with a zero residual."""

    name = "cpg"
    generator = "cpg"


def agent_title(agent: Agent, generator: str | None) -> str:
    """Who drove an episode, for the titles of its video and footfall diagram.

    A zero residual (a baseline, also inside a :class:`~cpg_env.lab.rollout.NamedAgent`) is the
    open-loop gait of the ``generator`` the episode ran: ``"sine table (generator sine)"`` or
    ``"hand-tuned CPG (generator cpg)"`` (or ``cpg_reset``); any other agent
    is ``"trained policy <name>"`` (a run's policy is named after its run folder), unless it
    carries a ``title`` of its own.
    """
    policy = agent.policy if isinstance(agent, NamedAgent) else agent
    if isinstance(policy, ZeroResidual):
        if generator is None:  # (a zero residual pins residual mode, which always runs one)
            return "zero action (no generator)"
        kind = "sine table" if generator == "sine" else "hand-tuned CPG"
        return f"{kind} (generator {generator})"
    title = getattr(agent, "title", None)
    return str(title) if title else f"trained policy {agent_name(agent)}"


__all__ = ["RESIDUAL_ACTION_DIM", "CPGBaseline", "SineBaseline", "ZeroResidual", "agent_title"]
