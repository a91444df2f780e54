"""Gymnasium wrappers for your own training and evaluation loops.

:class:`RerunLogger` records every episode of a CPGQuad env to a Rerun ``.rrd`` file, with the
same entities as ``scripts/benchmark_gaits.py --rerun`` (see :mod:`cpg_env.viz.rerun_log`)::

    import gymnasium as gym
    import cpg_env
    from cpg_env.viz.wrappers import RerunLogger

    env = RerunLogger(gym.make("CPGQuad-v0", gait="trot"), "runs/my_episodes.rrd")
    obs, info = env.reset(seed=0)
    for _ in range(500):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            obs, info = env.reset()
    env.close()  # writes the last, unfinished, episode and closes the file

Then ``rerun runs/my_episodes.rrd``. Each ``reset`` starts a new episode under its own entity
prefix (``episode_0000/...``, ``episode_0001/...``) on the ``sim_time`` timeline.

In a vector env, wrap each sub-env with its own file (or its own ``prefix`` in one shared
``recording`` when the sub-envs run in one process, as in ``SyncVectorEnv``)::

    envs = gym.vector.AsyncVectorEnv(
        [lambda i=i: RerunLogger(gym.make("CPGQuad-v0"), f"runs/env{i}.rrd") for i in range(4)]
    )

The vector env resets a sub-env when its episode ends, which starts that sub-env's next episode.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from cpg_env.core.extras import require
from cpg_env.viz.rerun_log import RerunRecorder

rr = require("rerun", extra="rerun", needed_by="cpg_env.viz.wrappers (Rerun recordings)")


class RerunLogger(gym.Wrapper):
    """Log each episode of ``env`` (a CPGQuad env, wrapped or not) to a Rerun recording.

    ``path``: the ``.rrd`` file to write (its folder is made); or pass ``recording``, an open
    ``rr.RecordingStream``, to log into it instead (e.g. several sub-envs of one process into
    one file, each with its own ``prefix``). Episode ``n`` (counted from 0, one per ``reset``)
    goes under ``<prefix>_<n:04d>/``. The steps are buffered and sent when the episode ends
    (terminated, truncated, the next ``reset`` or ``close``), so an episode is in the file
    once it is over; ``close()`` flushes and closes the file.

    What is logged per step is :class:`cpg_env.viz.rerun_log.RerunRecorder`'s: body poses, legs,
    feet by contact, head, floor, joints and hip targets, CPG neurons, contacts, every reward
    term and the total, forward speed, roll and pitch, and the action as stepped
    (``policy/action``).
    """

    def __init__(
        self,
        env: gym.Env,
        path: str | Path | None = None,
        *,
        prefix: str = "episode",
        recording: rr.RecordingStream | None = None,
        application_id: str = "cpgquad",
    ) -> None:
        super().__init__(env)
        self.recorder = RerunRecorder(path, application_id=application_id, recording=recording)
        self.prefix = prefix.strip("/")
        self.episodes = 0
        """Episodes started so far (the next one's number)."""
        self._in_episode = False
        self._closed = False

    @property
    def path(self) -> Path | None:
        """The ``.rrd`` file written (None when logging into a given ``recording``)."""
        return self.recorder.path

    @property
    def episode_labels(self) -> list[str]:
        """The entity prefixes of the episodes written so far."""
        return list(self.recorder.episodes)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset the env and start logging a new episode (ending the one before, if any)."""
        self._end_episode()
        obs, info = self.env.reset(seed=seed, options=options)
        label = f"{self.prefix}_{self.episodes:04d}"
        self.episodes += 1
        self.recorder.begin_episode(self.env.unwrapped, obs, info, label)
        self._in_episode = True
        return obs, info

    def step(self, action):
        """Step the env and buffer the step (the episode is sent once it ends)."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._in_episode:
            stepped = np.array(action, dtype=float, copy=True)
            self.recorder.record_step(self.env.unwrapped, obs, stepped, float(reward), info)
            if terminated or truncated:
                self._end_episode()
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        """Send the episode in progress, close the recording, then the env."""
        if not self._closed:
            self._closed = True
            self._end_episode()
            self.recorder.close()
        super().close()

    def _end_episode(self) -> None:
        if self._in_episode:
            self._in_episode = False
            self.recorder.end_episode(self.env.unwrapped)


__all__ = ["RerunLogger"]
