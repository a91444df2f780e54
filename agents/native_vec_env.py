"""The native vector env (:class:`cpg_env.core.vector_env.CPGQuadVectorEnv`) as a Stable-Baselines3 VecEnv.

``env.vec_env: native`` (``python -m agents.train --vec-env native``) trains on it. It stands in
for the per-env stack of :func:`agents.residual_ppo.make_env_fn` behind a ``DummyVecEnv``::

    CPGQuad-v0 -> [GaitSampler] -> [TerrainCurriculum] -> EpisodeSpeed -> EpisodeStats -> Monitor
    -> DummyVecEnv

and hands SB3 the same numbers for the same seeds: observations, float32 rewards (as
DummyVecEnv stores them), dones, ``terminal_observation`` and ``TimeLimit.truncated``, and at an
episode's end the ``episode`` entry Monitor writes, with the info keywords the training logs
read (the mean speed, the gait and :data:`agents.episode_stats.EPISODE_STATS_KEYS`). Those per-episode figures are the wrappers'
rules applied to the vector env's arrays: the return and length (Monitor), the mean forward speed
(:class:`agents.residual_ppo.EpisodeSpeed`), each reward term's sum, the fall and the gait
verdict (:class:`agents.episode_stats.EpisodeStats`, whose :func:`footfall_entrained` decides it).

One difference from DummyVecEnv: ``infos[i]`` is empty while env i's episode runs (building N
dicts a step would cost more than the step's Python); at its end it holds that step's whole info,
as the single env gives it. Every step's batched info is :attr:`NativeVecEnv.last_infos`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from agents.config import ConfigError, EnvConfig
from agents.curriculum import TerrainCurriculum
from agents.episode_stats import ENTRAINED_KEY, EPISODE_STATS_KEYS, FELL_KEY, EpisodeStats, footfall_entrained
from agents.wrappers import SPEED_KEY, EpisodeSpeed, GaitSampler
from cpg_env import ENV_ID
from cpg_env.core.env import REWARD_NAMES, CPGQuadEnv
from cpg_env.core.vector_env import CPGQuadVectorEnv, info_row
from cpg_env.lab.rollout import default_warmup_s


class NativeVecEnv(VecEnv):
    """``n_envs`` envs of ``env_cfg`` in one :class:`CPGQuadVectorEnv`, behind SB3's VecEnv API
    (see the module docstring); ``num_threads`` is the vector env's (default: every CPU)."""

    def __init__(self, env_cfg: EnvConfig, n_envs: int, num_threads: int | None = None) -> None:
        if env_cfg.env_id != ENV_ID:
            raise ConfigError(f"env.vec_env 'native' runs {ENV_ID} only, got env.env_id {env_cfg.env_id!r}")
        envs: list[gym.Env] = []
        for _ in range(n_envs):
            env: gym.Env = CPGQuadEnv(env_cfg.settings())
            env = GaitSampler(env, env_cfg.multi_gait) if env_cfg.multi_gait else env
            envs.append(TerrainCurriculum(env) if env_cfg.terrain_curriculum else env)
        # disabled autoreset: each step's infos are all steps' (none is a reset's), and the envs
        # that ended are reset right after, as DummyVecEnv resets them
        self.vector_env = CPGQuadVectorEnv.from_envs(
            envs,
            max_episode_steps=env_cfg.max_episode_steps,
            autoreset_mode=AutoresetMode.DISABLED,
            num_threads=num_threads,
        )
        vector_env = self.vector_env
        super().__init__(n_envs, vector_env.single_observation_space, vector_env.single_action_space)
        self.last_infos: dict[str, Any] = {}
        """The vector env's batched infos of the last step (or reset)."""
        self._actions: np.ndarray | None = None
        self._t_start = time.time()  # Monitor's clock: from when the env was made
        self._control_dt = vector_env.control_dt
        self._warmup_s = [default_warmup_s(float(base.config.time_limit_s)) for base in vector_env._bases]
        steps = env_cfg.max_episode_steps + 1  # an episode's samples: its reset's, then one a step
        self._trace_t = np.zeros((n_envs, steps))
        self._trace_contacts = np.zeros((n_envs, steps, 4), dtype=bool)
        self._trace_phase = np.full((n_envs, steps), math.nan)
        self._samples = np.zeros(n_envs, dtype=np.intp)
        self._returns = np.zeros(n_envs)
        self._lengths = np.zeros(n_envs, dtype=np.int64)
        self._speed_sums = np.zeros(n_envs)
        self._speed_steps = np.zeros(n_envs, dtype=np.int64)
        self._term_sums = {name: np.zeros(n_envs) for name in REWARD_NAMES}
        self._tables: list[dict[str, float]] = [{} for _ in range(n_envs)]
        self._rows = np.arange(n_envs)

    # --- SB3's VecEnv -------------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        """Reset every env (seeded once by :meth:`seed`, as DummyVecEnv does); return the observations."""
        options = self._options[0]
        if any(o != options for o in self._options):
            raise ValueError(
                "NativeVecEnv resets every env with the same options; got different ones per env"
            )
        obs, infos = self.vector_env.reset(seed=list(self._seeds), options=options or None)
        self._start_episodes(np.ones(self.num_envs, dtype=bool), infos)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the actions for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env, reset those that ended; return SB3's (obs, rewards, dones, infos)."""
        obs, rewards, terminated, truncated, infos = self.vector_env.step(self._actions)
        self.last_infos = infos
        dones = terminated | truncated
        self._record_step(rewards, infos)
        sb3_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            ended = np.flatnonzero(dones).tolist()
            for i in ended:
                info = info_row(infos, i)
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                info["terminal_observation"] = obs[i].copy()
                episode = self._episode(i, info, bool(terminated[i]))
                # the wrappers' keys on the last step's info, and Monitor's entry
                info |= {key: episode[key] for key in (SPEED_KEY, *EPISODE_STATS_KEYS)}
                info["episode"] = episode
                sb3_infos[i] = info
            reset_obs, reset_infos = self.vector_env.reset(options={"reset_mask": dones.copy()})
            obs[dones] = reset_obs[dones]
            self._start_episodes(dones, reset_infos)
        return obs, rewards.astype(np.float32), dones, sb3_infos

    def close(self) -> None:
        """Close the vector env."""
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Each env's attribute (through its wrappers)."""
        return [self.vector_env.envs[i].get_wrapper_attr(attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Refused: the vector env holds each env's settings in its batches, taken at reset."""
        raise AttributeError(
            f"NativeVecEnv cannot set {attr_name!r} on its envs: the vector env batches their settings; "
            "make a new one with the settings you want"
        )

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        """Each env's method called (through its wrappers)."""
        return [
            self.vector_env.envs[i].get_wrapper_attr(method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Whether each env is wrapped in ``wrapper_class``; Monitor and EpisodeStats are (their
        episode entries are written here)."""
        stood_in = issubclass(wrapper_class, Monitor | EpisodeStats | EpisodeSpeed)
        return [
            stood_in or _has_wrapper(self.vector_env.envs[i], wrapper_class)
            for i in self._get_indices(indices)
        ]

    # --- the wrappers' bookkeeping ------------------------------------------------------------

    def _start_episodes(self, rows: np.ndarray, infos: dict[str, Any]) -> None:
        """Start the marked envs' episode figures at their reset sample (EpisodeStats.reset)."""
        self._samples[rows], self._returns[rows], self._lengths[rows] = 1, 0.0, 0
        self._speed_sums[rows], self._speed_steps[rows] = 0.0, 0
        for sums in self._term_sums.values():
            sums[rows] = 0.0
        self._trace_t[rows, 0] = infos["t_s"][rows]
        self._trace_contacts[rows, 0] = infos["foot_contacts"][rows]
        if "oscillator_phase" in infos:
            self._trace_phase[rows, 0] = infos["oscillator_phase"][rows]
        for i in np.flatnonzero(rows).tolist():
            self.reset_infos[i] = info_row(infos, i)
            self._tables[i] = dict(self.reset_infos[i]["gait_table"])

    def _record_step(self, rewards: np.ndarray, infos: dict[str, Any]) -> None:
        """Add a step to every env's episode figures (Monitor's, EpisodeSpeed's, EpisodeStats')."""
        self._returns += rewards
        self._lengths += 1
        for name, sums in self._term_sums.items():
            sums += infos[name]
        moved = infos.get("_x_velocity")
        if moved is not None:  # a non-finite step has no speed, and its pose is not the episode's
            self._speed_sums[moved] += infos["x_velocity"][moved]
            self._speed_steps[moved] += 1
            rows, at = self._rows[moved], self._samples[moved]
            self._trace_t[rows, at] = infos["t_s"][moved]
            self._trace_contacts[rows, at] = infos["foot_contacts"][moved]
            if "oscillator_phase" in infos:
                self._trace_phase[rows, at] = infos["oscillator_phase"][moved]
            self._samples[moved] += 1

    def _episode(self, i: int, info: dict[str, Any], terminated: bool) -> dict[str, Any]:
        """Monitor's ``episode`` entry of env i's episode, with the training's info keywords."""
        steps = int(self._speed_steps[i])
        n = int(self._samples[i])
        episode = {
            "r": round(float(self._returns[i]), 6),
            "l": int(self._lengths[i]),
            "t": round(time.time() - self._t_start, 6),
            SPEED_KEY: float(self._speed_sums[i]) / steps if steps else 0.0,
            "gait": info["gait"],
        }
        episode |= {f"episode_{name}": float(sums[i]) for name, sums in self._term_sums.items()}
        episode[FELL_KEY] = float(terminated)
        episode[ENTRAINED_KEY] = footfall_entrained(
            self._trace_t[i, :n],
            self._trace_contacts[i, :n],
            self._trace_phase[i, :n],
            self._tables[i],
            self._control_dt,
            self._warmup_s[i],
        )
        return episode

    def _get_indices(self, indices: VecEnvIndices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else list(indices)


def _has_wrapper(env: gym.Env, wrapper_class: type[gym.Wrapper]) -> bool:
    layer = env
    while isinstance(layer, gym.Wrapper):
        if isinstance(layer, wrapper_class):
            return True
        layer = layer.env
    return False


__all__ = ["NativeVecEnv"]
