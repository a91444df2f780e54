"""Videos of episodes: a recorder that renders control steps, and one episode into an mp4."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from cpg_env.rollout import Agent, make_env, rollout


class FrameRecorder:
    """A :class:`cpg_env.rollout.Recorder` that renders every ``every``-th control step into a video writer."""

    def __init__(self, writer: Any, every: int = 2) -> None:
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        self.writer, self.every, self.n_frames = writer, int(every), 0
        self._step = 0

    def begin_episode(
        self, env: gym.Env, observation: np.ndarray, info: Mapping[str, Any], label: str
    ) -> None:
        """Render the reset pose."""
        self._step = 0
        self._grab(env)

    def record_step(
        self,
        env: gym.Env,
        observation: np.ndarray,
        action: np.ndarray,
        reward: float,
        info: Mapping[str, Any],
    ) -> None:
        """Render this step if it is on the frame grid."""
        self._step += 1
        if self._step % self.every == 0:
            self._grab(env)

    def end_episode(self, env: gym.Env) -> None:
        """Nothing to flush: frames go to the writer as they come."""

    def _grab(self, env: gym.Env) -> None:
        self.writer.append_data(env.render())
        self.n_frames += 1


def record_video(
    agent: Agent,
    env_kwargs: Mapping[str, Any],
    path: str | Path,
    seed: int = 0,
    *,
    every: int = 2,
    width: int = 480,
    height: int = 360,
) -> Path:
    """Render one episode from the env's tracking camera into an mp4 (real-time playback)."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    kwargs = dict(env_kwargs) | {"render_mode": "rgb_array", "width": width, "height": height}
    env = make_env(agent, kwargs)
    fps = 1.0 / (env.unwrapped.control_dt * every)
    try:
        with imageio.get_writer(path, fps=fps, macro_block_size=1) as writer:
            rollout(env, agent, seed, recorder=FrameRecorder(writer, every))
    finally:
        env.close()
    return path


__all__ = ["FrameRecorder", "record_video"]
