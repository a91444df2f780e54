"""Per-episode training statistics: every reward term's sum, the fall, and the gait verdict.

:class:`EpisodeStats` wraps one training env (inside Monitor, so its keys reach SB3's
``ep_info_buffer``) and, on an episode's last step, puts into ``info``:

* ``episode_reward_<term>``: the episode's sum of ``info["reward_<term>"]`` for every term in
  :data:`cpg_env.core.env.REWARD_NAMES` (the terms add up to the episode's return);
* ``episode_fell``: 1.0 if the env terminated the episode (a fall, or non-finite physics), else 0.0;
* ``episode_entrained``: 1.0 if the feet were entrained on the episode's starting gait table by
  the project's footfall metric, as :func:`cpg_env.lab.evaluation.score_episode` decides it (contacts
  debounced by ``DEFAULT_CONTACT_DEBOUNCE_S``, the first ``default_warmup_s(time limit)`` left
  out), else 0.0; nan in direct mode, which runs no CPG to be entrained on.

The env itself is left as it is: the wrapper only reads ``info``. The verdict costs one
:func:`cpg_env.lab.metrics.footfall_fidelity` call (vectorised numpy) per finished episode, and the
buffering a few list appends per step.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from cpg_env.core.env import REWARD_NAMES
from cpg_env.lab.metrics import (
    DEFAULT_CONTACT_DEBOUNCE_S,
    debounce_contacts,
    debounce_samples,
    footfall_fidelity,
)
from cpg_env.lab.rollout import default_warmup_s

REWARD_SUM_KEYS: tuple[str, ...] = tuple(f"episode_{name}" for name in REWARD_NAMES)
"""``info`` keys of the episode's per-term reward sums (``episode_reward_forward``, ...)."""
FELL_KEY = "episode_fell"
ENTRAINED_KEY = "episode_entrained"
EPISODE_STATS_KEYS: tuple[str, ...] = (*REWARD_SUM_KEYS, FELL_KEY, ENTRAINED_KEY)
"""Every key :class:`EpisodeStats` adds to the last step's ``info`` (Monitor's ``info_keywords``)."""


def footfall_entrained(
    t_s: Sequence[float] | np.ndarray,
    contacts: Sequence[Sequence[bool]] | np.ndarray,
    oscillator_phase_rad: Sequence[float] | np.ndarray,
    table: Mapping[str, float],
    control_dt_s: float,
    warmup_s: float,
    contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
) -> float:
    """1.0 if an episode's feet were entrained on ``table`` (score_episode's ``entrained``), else
    0.0; nan if there is no oscillator phase (direct mode)."""
    t = np.asarray(t_s, dtype=float)
    phase = np.asarray(oscillator_phase_rad, dtype=float)
    if not np.all(np.isfinite(phase)):
        return math.nan
    c = np.asarray(contacts, dtype=bool)
    k = debounce_samples(control_dt_s, contact_debounce_s)
    if k:
        c = debounce_contacts(c, k)
    steady = t >= t[0] + warmup_s
    # as episode_metrics: too short (an early fall) or no cycle to score on is not entrained
    if np.count_nonzero(steady) < 2 or np.ptp(np.unwrap(phase[steady])) <= 0:
        return 0.0
    try:
        fidelity = footfall_fidelity(t, c, phase, table, warmup_s=warmup_s)
    except ValueError:  # e.g. a phase that runs backwards: nothing the metric can score
        return 0.0
    return float(fidelity.entrained)


class EpisodeStats(gym.Wrapper):
    """Put the episode's reward-term sums, fall and gait verdict into the last step's ``info``
    (the keys in :data:`EPISODE_STATS_KEYS`; see the module docstring)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        base = env.unwrapped
        self._control_dt = float(base.dt)
        self._warmup_s = default_warmup_s(float(base.config.time_limit_s))

    def reset(self, **kwargs):
        """Reset and start the episode's buffers at the reset sample."""
        obs, info = self.env.reset(**kwargs)
        self._sums = dict.fromkeys(REWARD_NAMES, 0.0)
        self._table = dict(info["gait_table"])
        self._t = [float(info["t_s"])]
        self._contacts = [info["foot_contacts"]]
        self._phase = [info.get("oscillator_phase", math.nan)]
        return obs, info

    def step(self, action):
        """Step, summing the reward terms and buffering contacts and phase."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        sums = self._sums
        for name in REWARD_NAMES:
            sums[name] += info[name]
        if info.get("termination_reason") != "non_finite":  # that step's pose is not the episode's
            self._t.append(info["t_s"])
            self._contacts.append(info["foot_contacts"])
            self._phase.append(info.get("oscillator_phase", math.nan))
        if terminated or truncated:
            info.update(self.episode_stats(terminated))
        return obs, reward, terminated, truncated, info

    def episode_stats(self, terminated: bool) -> dict[str, Any]:
        """The episode's statistics so far (what the last step's ``info`` gets)."""
        stats: dict[str, Any] = {f"episode_{name}": value for name, value in self._sums.items()}
        stats[FELL_KEY] = float(bool(terminated))
        stats[ENTRAINED_KEY] = footfall_entrained(
            self._t, self._contacts, self._phase, self._table, self._control_dt, self._warmup_s
        )
        return stats


__all__ = [
    "ENTRAINED_KEY",
    "EPISODE_STATS_KEYS",
    "FELL_KEY",
    "REWARD_SUM_KEYS",
    "EpisodeStats",
    "footfall_entrained",
]
