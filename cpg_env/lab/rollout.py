"""The one episode loop: run an agent in CPGQuad-v0 and record every control step.

Every agent is anything with SB3's ``predict(obs, state, episode_start, deterministic)``: the
baselines in :mod:`agents.analysis.baselines` and trained PPO policies alike. An agent may carry
``env_kwargs`` (the generator and action mode it only makes sense with), merged into the env's.

One control step gives one sample. Each episode's trace starts with the reset state at t = 0, so
distances are measured from where the robot stood and the hip targets include the first step.
Scoring the traces is :mod:`cpg_env.lab.evaluation`'s job.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

import cpg_env
from cpg_env.lab.metrics import EpisodeTrace

DEFAULT_WARMUP_S = 2.0
"""Start-up time left out of the gait statistics (duty, stride, phases)."""


def default_warmup_s(episode_s: float) -> float:
    """The start-up time left out of an episode's gait statistics: ``DEFAULT_WARMUP_S``, or a
    quarter of a shorter episode (so that three quarters are always scored)."""
    return min(DEFAULT_WARMUP_S, episode_s / 4)


AGENT_FIXED_KEYS: tuple[str, ...] = ("generator", "action_mode")
"""Env settings an agent's ``env_kwargs`` pins: the caller may repeat them but not change them."""


class Agent(Protocol):
    """What evaluation needs from an agent: SB3's predict."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The action for an observation, and the (recurrent) state to pass back next time."""


class Recorder(Protocol):
    """A hook that sees every control step of a rollout (e.g. a Rerun logger or a frame grabber)."""

    def begin_episode(
        self, env: gym.Env, observation: np.ndarray, info: Mapping[str, Any], label: str
    ) -> None:
        """Called after reset, with the unwrapped env."""

    def record_step(
        self,
        env: gym.Env,
        observation: np.ndarray,
        action: np.ndarray,
        reward: float,
        info: Mapping[str, Any],
    ) -> None:
        """Called after every env.step, including the last."""

    def end_episode(self, env: gym.Env) -> None:
        """Called once the episode has ended."""


@dataclass(frozen=True)
class RolloutExtras:
    """What a rollout records besides the :class:`EpisodeTrace` that metrics consume."""

    hip_targets_rad: np.ndarray
    """(N, 4) hip servo targets (LEGS order) at each sample, the last substep's of each step."""
    x_velocity_m_s: np.ndarray
    """(N,) forward speed over the control step ending at each sample (0 at reset)."""
    gait_per_sample: tuple[str, ...]
    """The generator's gait name at each sample (changes when a schedule switches gait)."""
    episode_reward: float
    """Sum of the rewards over the episode."""
    gait: str
    """The gait the episode started in."""
    gait_table: dict[str, float]
    """That gait's target phase table, leg -> phase after LF in cycles."""
    gait_min_duty: float
    """That gait's ``min_duty`` (:attr:`cpg_env.core.gaits.Gait.min_duty`; 0 for an unnamed table)."""
    frequency_hz: float
    """The frequency the episode started at."""
    generator: str | None
    """The env's rhythm generator (one of cpg_env.core.generators.GENERATORS; None in direct mode, which runs none)."""
    termination_reason: str | None
    """Why the env terminated the episode, or None if it ran to its time limit."""
    control_dt_s: float
    """Time between samples."""


@dataclass(frozen=True)
class NamedAgent:
    """Any SB3-shaped policy (e.g. a trained PPO) with a name and the env settings it needs."""

    policy: Agent
    name: str
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    """Settings the policy was trained with; generator and action_mode are pinned, others default."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The wrapped policy's action."""
        return self.policy.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )


def agent_name(agent: Agent) -> str:
    """An agent's ``name`` attribute, else its class name."""
    return str(getattr(agent, "name", type(agent).__name__))


def merged_env_kwargs(agent: Agent, env_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The agent's ``env_kwargs`` overlaid with the caller's, refusing to change a pinned setting."""
    pinned = dict(getattr(agent, "env_kwargs", None) or {})
    caller = dict(env_kwargs or {})
    for key in AGENT_FIXED_KEYS:
        if key in pinned and key in caller and caller[key] != pinned[key]:
            raise ValueError(
                f"{agent_name(agent)} needs {key}={pinned[key]!r} but env_kwargs asks for {caller[key]!r}"
            )
    return pinned | caller


def make_env(agent: Agent, env_kwargs: Mapping[str, Any] | None = None) -> gym.Env:
    """``gym.make("CPGQuad-v0")`` with the agent's and the caller's settings."""
    # The passive checker is for env development (tests/test_env.py runs it); here it would only
    # repeat its warnings once per episode batch.
    return cpg_env.make(disable_env_checker=True, **merged_env_kwargs(agent, env_kwargs))


def rollout(
    env: gym.Env,
    agent: Agent,
    seed: int,
    options: Mapping[str, Any] | None = None,
    recorder: Recorder | None = None,
    label: str | None = None,
) -> tuple[EpisodeTrace, RolloutExtras]:
    """Run one episode to its end (the env truncates itself) and record every control step.

    ``label`` names the episode for the recorder; by default ``"<agent>/<gait>/seed<seed>"``.
    """
    base = env.unwrapped
    robot = base.robot
    obs, info = env.reset(seed=int(seed), options=dict(options) if options else None)
    if recorder is not None:
        recorder.begin_episode(base, obs, info, label or f"{agent_name(agent)}/{info['gait']}/seed{seed}")

    start_gait, start_table = str(info["gait"]), dict(info["gait_table"])
    # direct mode runs no generator: no frequency or phase (nan), so nothing is counted in cycles
    start_frequency_hz = float(info.get("frequency_hz", math.nan))
    # The reset sample: no work done yet and nothing moved over a previous step.
    t_s, x_m, y_m, power_w, speed = [0.0], [info["x_position"]], [info["y_position"]], [0.0], [0.0]
    contacts, hips, gaits = [info["foot_contacts"]], [info["hip_targets"]], [start_gait]
    phases = [info.get("oscillator_phase", math.nan)]
    rpy = [robot.roll_pitch_yaw()]
    episode_reward, fell, reason = 0.0, False, None

    state, episode_start = None, np.ones(1, dtype=bool)
    while True:
        action, state = agent.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        episode_reward += float(reward)
        if recorder is not None:
            recorder.record_step(base, obs, np.asarray(action), float(reward), info)
        reason = info.get("termination_reason")
        if reason == "non_finite":
            # The env reset its physics to stand; this step's pose is not the robot's.
            fell = True
            break
        t_s.append(float(info["t_s"]))
        x_m.append(float(info["x_position"]))
        y_m.append(float(info["y_position"]))
        power_w.append(float(info["mechanical_power_w"]))
        speed.append(float(info["x_velocity"]))
        contacts.append(info["foot_contacts"])
        phases.append(info.get("oscillator_phase", math.nan))
        hips.append(info["hip_targets"])
        gaits.append(str(info["gait"]))
        rpy.append(robot.roll_pitch_yaw())
        fell = fell or bool(info.get("fallen", False))
        if terminated or truncated:
            fell = fell or bool(terminated)
            break
    if recorder is not None:
        recorder.end_episode(base)

    rp = np.asarray(rpy, dtype=float)
    trace = EpisodeTrace(
        t_s=np.asarray(t_s),
        x_m=np.asarray(x_m),
        y_m=np.asarray(y_m),
        power_w=np.asarray(power_w),
        contacts=np.asarray(contacts, dtype=bool),
        roll_rad=rp[:, 0],
        pitch_rad=rp[:, 1],
        oscillator_phase_rad=np.asarray(phases, dtype=float),
        fell=fell,
        yaw_rad=rp[:, 2],
    )
    extras = RolloutExtras(
        hip_targets_rad=np.asarray(hips, dtype=float),
        x_velocity_m_s=np.asarray(speed),
        gait_per_sample=tuple(gaits),
        episode_reward=episode_reward,
        gait=start_gait,
        gait_table=start_table,
        gait_min_duty=base.episode_gait.min_duty,
        frequency_hz=start_frequency_hz,
        generator=base.generator_kind,
        termination_reason=reason,
        control_dt_s=float(base.dt),
    )
    return trace, extras


__all__ = [
    "AGENT_FIXED_KEYS",
    "DEFAULT_WARMUP_S",
    "Agent",
    "NamedAgent",
    "Recorder",
    "RolloutExtras",
    "agent_name",
    "default_warmup_s",
    "make_env",
    "merged_env_kwargs",
    "rollout",
]
