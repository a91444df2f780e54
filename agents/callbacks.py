"""Checkpoint files and the training callbacks (checkpoints, progress bar, progress.csv).

A checkpoint is a pair of files in ``<run>/checkpoints/``: ``<tag>.zip`` (the SB3 model) and
``<tag>_vecnormalize.pkl`` (the observation/reward statistics). Tags are ``latest`` and
``step_<num_timesteps:09d>``. Every file is written to a temporary file in the same folder,
fsynced and moved into place with ``os.replace``, so a crash never leaves a half-written
``latest.zip``: it is the previous checkpoint or the new one.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import pickle
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize
from tqdm.auto import tqdm

CHECKPOINT_DIR = "checkpoints"
LATEST = "latest"
VECNORMALIZE_SUFFIX = "_vecnormalize.pkl"
PROGRESS_FILE = "progress.csv"
PROGRESS_COLUMNS: tuple[str, ...] = (
    "timesteps",
    "episodes",
    "ep_reward_mean",
    "ep_length_mean",
    "forward_speed_mean_m_s",
    "wall_time_s",
    "env_steps_per_s",
)
SPEED_KEY = "episode_mean_x_velocity_m_s"
"""Key of an episode's mean forward speed in ``info`` and in SB3's ``ep_info_buffer`` entries."""


# --- checkpoint files -----------------------------------------------------------------------


def step_tag(num_timesteps: int) -> str:
    """The tag of the step-numbered checkpoint at ``num_timesteps``."""
    return f"step_{num_timesteps:09d}"


def checkpoint_files(checkpoint_dir: Path, tag: str) -> tuple[Path, Path]:
    """(model zip, VecNormalize pickle) of checkpoint ``tag``."""
    return checkpoint_dir / f"{tag}.zip", checkpoint_dir / f"{tag}{VECNORMALIZE_SUFFIX}"


def _fsync_dir(directory: Path) -> None:
    # The rename itself lives in the directory entry; without this a power cut can undo it.
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_temp(path: Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Write a fsynced temporary file next to ``path`` (same filesystem, so renaming is atomic)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with open(fd, "wb") as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return Path(tmp)


def atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Replace ``path`` by what ``write`` writes, all or nothing."""
    tmp = write_temp(path, write)
    os.replace(tmp, path)
    _fsync_dir(path.parent)


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold Ctrl-C back for a few syscalls, so that a checkpoint's two renames happen together."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def save_checkpoint(
    model: BaseAlgorithm, vec_normalize: VecNormalize, checkpoint_dir: Path, tags: tuple[str, ...]
) -> list[Path]:
    """Save the model and its VecNormalize statistics under each tag, atomically; return the zips.

    Both files of a tag are written to temporary files first; only then are they renamed into
    place, so an exception while writing leaves every existing checkpoint as it was.
    """
    checkpoint_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for tag in tags:
        zip_path, vecnorm_path = checkpoint_files(checkpoint_dir, tag)
        temps: list[tuple[Path, Path]] = []
        try:
            # Both files carry the step count, so a pair torn by a kill between the two renames is
            # told apart from a whole one (checkpoint_is_whole) and never resumed from.
            vec_normalize.cpgquad_num_timesteps = int(model.num_timesteps)
            # VecNormalize.save is pickle.dump(self) to a path; dumping to our file keeps it atomic.
            temps.append((write_temp(vecnorm_path, lambda f: pickle.dump(vec_normalize, f)), vecnorm_path))
            temps.append((write_temp(zip_path, model.save), zip_path))
        except BaseException:
            for tmp, _ in temps:
                tmp.unlink(missing_ok=True)
            raise
        with _sigint_deferred():
            for tmp, final in temps:
                os.replace(tmp, final)
        _fsync_dir(checkpoint_dir)
        written.append(zip_path)
    return written


def checkpoint_is_whole(model: BaseAlgorithm, vec_normalize: VecNormalize) -> bool:
    """Whether a loaded (model, statistics) pair was saved together (a pair saved before the step
    count was recorded has none and is taken as whole)."""
    saved = getattr(vec_normalize, "cpgquad_num_timesteps", None)
    return saved is None or saved == model.num_timesteps


def remove_orphan_temps(checkpoint_dir: Path) -> list[Path]:
    """Delete the temporary files a killed save left in ``checkpoint_dir``; return them."""
    orphans = sorted(checkpoint_dir.glob(".*.tmp")) if checkpoint_dir.is_dir() else []
    for path in orphans:
        path.unlink(missing_ok=True)
    return orphans


def load_vec_normalize(path: Path) -> VecNormalize:
    """Unpickle saved VecNormalize statistics without an env, frozen for evaluation.

    Only load files you wrote: this is ``pickle``.
    """
    with open(path, "rb") as file:
        vec_normalize = pickle.load(file)
    if not isinstance(vec_normalize, VecNormalize):
        raise ValueError(f"{path} does not hold VecNormalize statistics (got {type(vec_normalize).__name__})")
    vec_normalize.training = False
    vec_normalize.norm_reward = False
    return vec_normalize


# --- callbacks ------------------------------------------------------------------------------


class CheckpointCallback(BaseCallback):
    """Every ``every_steps`` env steps, save ``latest`` and a step-numbered checkpoint.

    Saves at the start of a rollout, right after the update, so that a checkpoint's weights
    have been trained on exactly its ``num_timesteps`` steps.
    """

    def __init__(self, checkpoint_dir: Path, vec_normalize: VecNormalize, every_steps: int) -> None:
        super().__init__()
        self.checkpoint_dir = checkpoint_dir
        self.vec_normalize = vec_normalize
        self.every_steps = every_steps
        self._next_save = every_steps

    def _on_training_start(self) -> None:
        self._next_save = (self.num_timesteps // self.every_steps + 1) * self.every_steps

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next_save:
            save_checkpoint(
                self.model, self.vec_normalize, self.checkpoint_dir, (LATEST, step_tag(self.num_timesteps))
            )
            self._next_save = (self.num_timesteps // self.every_steps + 1) * self.every_steps

    def _on_step(self) -> bool:
        return True


class ProgressCallback(BaseCallback):
    """Progress bar, a periodic env-steps-per-second line, TensorBoard extras and progress.csv."""

    def __init__(
        self,
        run_dir: Path,
        total_timesteps: int,
        log_every_steps: int,
        progress_bar: bool = True,
        label: str = "",
        print_fn: Callable[[str], None] = tqdm.write,
    ) -> None:
        super().__init__()
        self.csv_path = run_dir / PROGRESS_FILE
        self.total_timesteps = total_timesteps
        self.log_every_steps = log_every_steps
        self.show_bar = progress_bar
        self.label = label
        self.print_fn = print_fn
        self._bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self._start_time = time.perf_counter()
        self._start_steps = self.num_timesteps
        self._log_time, self._log_steps = self._start_time, self.num_timesteps
        self._next_log = (self.num_timesteps // self.log_every_steps + 1) * self.log_every_steps
        # A resumed run's learning curve continues the wall clock of the sessions before it.
        self._wall_offset_s = _last_wall_time(self.csv_path)
        if self.show_bar:
            self._bar = tqdm(
                total=self.total_timesteps,
                initial=self.num_timesteps,
                unit="step",
                desc=self.label,
                mininterval=1.0,
            )

    def _on_step(self) -> bool:
        if self._bar is not None:
            self._bar.update(self.training_env.num_envs)
        if self.num_timesteps >= self._next_log:
            now = time.perf_counter()
            sps = (self.num_timesteps - self._log_steps) / max(now - self._log_time, 1e-9)
            reward, _, speed = self._episode_stats()
            self.print_fn(
                f"[{self.label}] {self.num_timesteps:,}/{self.total_timesteps:,} steps | {sps:,.0f} env steps/s | "
                f"ep_reward {reward:.2f} | forward speed {speed:.3f} m/s"
            )
            self._log_time, self._log_steps = now, self.num_timesteps
            self._next_log = (self.num_timesteps // self.log_every_steps + 1) * self.log_every_steps
        return True

    def _on_rollout_end(self) -> None:
        elapsed = time.perf_counter() - self._start_time
        sps = (self.num_timesteps - self._start_steps) / max(elapsed, 1e-9)
        reward, length, speed = self._episode_stats()
        self.logger.record("rollout/ep_forward_speed_mean_m_s", speed)
        self.logger.record("time/env_steps_per_s", sps)
        if self._bar is not None:
            self._bar.set_postfix(sps=f"{sps:,.0f}", rew=f"{reward:.1f}", v=f"{speed:.2f}", refresh=False)
        row = {
            "timesteps": self.num_timesteps,
            "episodes": len(self.model.ep_info_buffer or ()),
            "ep_reward_mean": reward,
            "ep_length_mean": length,
            "forward_speed_mean_m_s": speed,
            "wall_time_s": round(self._wall_offset_s + elapsed, 3),
            "env_steps_per_s": round(sps, 1),
        }
        new_file = not self.csv_path.exists()
        with open(self.csv_path, "a", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=PROGRESS_COLUMNS)
            if new_file:
                writer.writeheader()
            writer.writerow(row)

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def _episode_stats(self) -> tuple[float, float, float]:
        """Mean return, length and forward speed over SB3's window of recent episodes (NaN if none)."""
        episodes = list(self.model.ep_info_buffer or ())
        if not episodes:
            return math.nan, math.nan, math.nan
        speeds = [ep[SPEED_KEY] for ep in episodes if SPEED_KEY in ep]
        return (
            float(np.mean([ep["r"] for ep in episodes])),
            float(np.mean([ep["l"] for ep in episodes])),
            float(np.mean(speeds)) if speeds else math.nan,
        )


def _last_wall_time(csv_path: Path) -> float:
    if not csv_path.exists():
        return 0.0
    with open(csv_path, newline="") as file:
        rows = list(csv.DictReader(file))
    try:
        return float(rows[-1]["wall_time_s"]) if rows else 0.0
    except (KeyError, ValueError):
        return 0.0


__all__ = [
    "CHECKPOINT_DIR",
    "LATEST",
    "PROGRESS_COLUMNS",
    "PROGRESS_FILE",
    "SPEED_KEY",
    "CheckpointCallback",
    "ProgressCallback",
    "atomic_write",
    "checkpoint_files",
    "load_vec_normalize",
    "save_checkpoint",
    "step_tag",
]
