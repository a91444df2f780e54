"""The training envs of residual PPO, as a run's config describes them: one raw env, its monitored
factory, and the vectorised set (in this process, in subprocesses, or the native vector env),
every one handing SB3 float32 rewards, then VecNormalize.

The wrapper stack, innermost first::

    CPGQuad-v0 -> [GaitSampler] -> [TerrainCurriculum] -> EpisodeSpeed -> EpisodeStats -> Monitor
    -> DummyVecEnv | Float32RewardSubprocVecEnv (env.vec_env) -> VecNormalize

or, with ``env.vec_env: native``, every env in one :class:`cpg_env.core.vector_env.CPGQuadVectorEnv`
behind :class:`agents.native_vec_env.NativeVecEnv` (which keeps the wrappers' episode figures)
-> VecNormalize.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

import cpg_env  # registers CPGQuad-v0 (also in subprocess workers); cpg_env.make builds the envs
from agents.config import Config, EnvConfig
from agents.curriculum import TerrainCurriculum
from agents.episode_stats import EPISODE_STATS_KEYS, EpisodeStats
from agents.native_vec_env import NativeVecEnv
from agents.wrappers import SPEED_KEY, EpisodeSpeed, GaitSampler


def make_env(env_cfg: EnvConfig, **env_overrides: Any) -> gym.Env:
    """One raw env as the config describes it (``env_overrides`` replace its keyword arguments).

    Multi-gait configs draw the gait at each reset, unless ``gait`` is given here.
    """
    # (its TimeLimit truncates where the env does: 1000 steps only for 20 s of 20 ms steps)
    env = cpg_env.make(env_cfg.env_id, **(env_cfg.env_kwargs() | env_overrides))
    if env_cfg.multi_gait and "gait" not in env_overrides:
        env = GaitSampler(env, env_cfg.multi_gait)
    return env


def make_env_fn(env_cfg: EnvConfig, ignore_sigint: bool = False) -> Callable[[], gym.Env]:
    """A picklable factory of one monitored training env."""

    def factory() -> gym.Env:
        if ignore_sigint:
            # Ctrl-C reaches the whole process group; the workers must outlive it so that the
            # main process can save its final checkpoint and then close them cleanly.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        env = make_env(env_cfg)
        if env_cfg.terrain_curriculum:  # training's own draw of each episode's ground
            env = TerrainCurriculum(env)
        return Monitor(
            EpisodeStats(EpisodeSpeed(env)),
            info_keywords=(SPEED_KEY, "gait", *EPISODE_STATS_KEYS),
        )

    return factory


class Float32RewardSubprocVecEnv(SubprocVecEnv):
    """SB3's SubprocVecEnv, handing rewards on as float32, as DummyVecEnv does.

    DummyVecEnv stores each step's rewards in a float32 buffer; SubprocVecEnv stacks the envs'
    float64 rewards. The two then differ by up to ~1e-6, and VecNormalize's return statistics,
    the advantages and so the trained weights with them, so the same seed would train another
    policy in processes than in one. Rounding here, where the rewards meet, makes them one.
    """

    def step_wait(self):
        """The envs' step results, with the rewards as float32."""
        obs, rewards, dones, infos = super().step_wait()
        return obs, rewards.astype(np.float32), dones, infos


def make_vec_env(env_cfg: EnvConfig, n_envs: int | None = None, seed: int | None = 0) -> VecEnv:
    """``n_envs`` monitored envs (in processes as ``env_cfg.vec_env`` says), env i seeded with ``seed + i``;
    float32 rewards either way, so that the choice moves no trained weight."""
    n_envs = env_cfg.n_envs if n_envs is None else n_envs
    if env_cfg.vec_env == "native":
        venv: VecEnv = NativeVecEnv(env_cfg, n_envs)
    elif env_cfg.vec_env == "subproc" or (env_cfg.vec_env == "auto" and n_envs > 1):
        venv = Float32RewardSubprocVecEnv([make_env_fn(env_cfg, ignore_sigint=True) for _ in range(n_envs)])
    else:
        venv = DummyVecEnv([make_env_fn(env_cfg) for _ in range(n_envs)])
    if seed is not None:
        venv.seed(seed)  # SB3 gives env i the seed seed + i at the next reset
    return venv


def normalize(venv: VecEnv, config: Config) -> VecNormalize:
    """Wrap ``venv`` in fresh VecNormalize statistics as the config asks."""
    return VecNormalize(
        venv,
        norm_obs=config.env.norm_obs,
        norm_reward=config.env.norm_reward,
        clip_obs=config.env.clip_obs,
        gamma=config.ppo.gamma,
    )


__all__ = ["Float32RewardSubprocVecEnv", "make_env", "make_env_fn", "make_vec_env", "normalize"]
