"""The training callbacks: checkpoints, progress bar and progress.csv, periodic evaluation and the
best checkpoint, and Ctrl-C as a stop request.

How a checkpoint is written, and where, is agents/runs.py's; what an evaluation measures and the
rule that keeps the best, agents/training_eval.py's.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import KVWriter
from stable_baselines3.common.vec_env import VecNormalize
from tqdm.auto import tqdm

from agents.agent import ResidualPolicyAgent
from agents.config import Config
from agents.episode_stats import ENTRAINED_KEY, FELL_KEY
from agents.runs import BEST_DIR, PROGRESS_FILE, save_checkpoint, sigint_deferred
from agents.training_eval import (
    BEST_RECORD_FILE,
    EVALUATION_COLUMNS,
    EVALUATIONS_FILE,
    Evaluation,
    evaluate_policy,
    frozen_statistics,
    read_best,
)
from agents.wrappers import SPEED_KEY
from cpg_env.core.env import REWARD_NAMES

REWARD_SCALARS: dict[str, str] = {
    name.replace("reward_", "reward/", 1): f"episode_{name}" for name in REWARD_NAMES
}
"""Logger key (``reward/forward``, ... ``reward/gait``) -> the EpisodeStats ``info`` key it averages:
each term's per-episode sum, over SB3's window of recent episodes."""
EPISODE_SCALARS: tuple[str, ...] = (
    *REWARD_SCALARS,
    "reward/total",
    "rollout/fall_rate",
    "rollout/entrained_rate",
)
"""The per-episode scalars ProgressCallback logs (TensorBoard and progress.csv) at each rollout's end:
``reward/<term>`` (they add up to ``reward/total``, the mean episode return), the share of
episodes that terminated on a fall, and the share whose feet were entrained on the gait table
(agents.episode_stats; absent in direct mode, which runs no CPG)."""

PROGRESS_COLUMNS: tuple[str, ...] = (
    "timesteps",
    "episodes",
    "ep_reward_mean",
    "ep_length_mean",
    "forward_speed_mean_m_s",
    "wall_time_s",
    "env_steps_per_s",
    *EPISODE_SCALARS,
)
"""Key of an episode's mean forward speed in ``info`` and in SB3's ``ep_info_buffer`` entries."""


# --- callbacks ------------------------------------------------------------------------------


class CheckpointCallback(BaseCallback):
    """Every ``every_steps`` env steps, save a checkpoint (agents.runs.save_checkpoint).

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
            save_checkpoint(self.model, self.vec_normalize, self.checkpoint_dir)
            self._next_save = (self.num_timesteps // self.every_steps + 1) * self.every_steps

    def _on_step(self) -> bool:
        return True


class EvalCallback(BaseCallback):
    """Every ``config.eval.every_steps`` env steps, and at the session's first step, evaluate the
    policy deterministically (:func:`agents.training_eval.evaluate_policy`) and keep the best
    checkpoint by the rule of :class:`agents.config_schema.EvalConfig`.

    Evaluates at the start of a rollout, as checkpoints are saved, so that the weights evaluated
    are those of a checkpoint saved at the same step, and once more at the end of training when
    an evaluation is due (not after a Ctrl-C: the run is stopping). The observations are
    normalised by a frozen copy of training's statistics as they stand
    (:func:`agents.training_eval.frozen_statistics`), so that evaluating moves neither them nor
    the training's random state: the trained weights are the same with and without it.

    Each evaluation's ``eval/*`` scalars go to SB3's logger at the evaluation's step, written out
    at once (the logger's other pending values are left for its own dump), and its row to the
    run's evaluations.csv. A new best is saved to ``best/`` with its VecNormalize statistics and
    its evaluation (``evaluation.yaml``), all or nothing (:func:`agents.runs.save_checkpoint`).
    A resumed session drops evaluations.csv's rows past the checkpoint it starts from (as
    progress.csv's), skips the evaluation at its first step if that step's row survives, and
    compares against the ``best/`` the run has (even one a killed session saved after that
    checkpoint: it is a policy evaluated by the rule).
    """

    def __init__(
        self,
        run_dir: Path,
        config: Config,
        vec_normalize: VecNormalize,
        label: str = "",
        stop: StopRequest | None = None,
        print_fn: Callable[[str], None] = tqdm.write,
    ) -> None:
        super().__init__()
        if not config.eval.enabled:
            raise ValueError("eval.every_steps is 0: this run does not evaluate; add no EvalCallback")
        self.run_dir = Path(run_dir)
        self.config = config
        self.vec_normalize = vec_normalize
        self.label = label
        self.stop = stop
        self.print_fn = print_fn
        self.csv_path = self.run_dir / EVALUATIONS_FILE
        self.best: Evaluation | None = None
        self.evaluations: list[Evaluation] = []
        """This session's evaluations, in order."""

    def _on_training_start(self) -> None:
        if truncate_progress(self.csv_path, self.num_timesteps):
            self.print_fn(
                f"[{self.label}] {EVALUATIONS_FILE}: dropped the evaluations past step {self.num_timesteps:,}, "
                "made by a session that ended before its next checkpoint"
            )
        self.best = read_best(self.run_dir / BEST_DIR)
        done = self.csv_path.exists() and any(
            int(row["timesteps"]) == self.num_timesteps for row in _rows(self.csv_path)
        )
        self._next_eval = self._after(self.num_timesteps) if done else self.num_timesteps

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next_eval:
            self.evaluate()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        stopping = self.stop is not None and self.stop.requested
        if self.num_timesteps >= self._next_eval and not stopping:
            self.evaluate()

    def _after(self, steps: int) -> int:
        every = self.config.eval.every_steps
        return (steps // every + 1) * every

    def evaluate(self) -> Evaluation:
        """Evaluate the policy now, log it, keep it if it is the best, and return it."""
        policy = ResidualPolicyAgent(self.model, frozen_statistics(self.vec_normalize), self.config)
        evaluation = evaluate_policy(policy, self.config.env, self.config.eval.seeds, self.num_timesteps)
        is_best = evaluation.better_than(self.best)
        if is_best:
            save_checkpoint(
                self.model,
                self.vec_normalize,
                self.run_dir,
                BEST_DIR,
                extra_files={BEST_RECORD_FILE: evaluation.to_yaml()},
            )
            self.best = evaluation
        scalars = evaluation.scalars()
        if self.best is not None:
            scalars["eval/best_speed_m_s"] = self.best.speed_m_s
        self._write_scalars(scalars)
        new_file = not self.csv_path.exists()
        with sigint_deferred(), open(self.csv_path, "a", newline="") as file:  # a Ctrl-C tears no row
            writer = csv.DictWriter(file, fieldnames=EVALUATION_COLUMNS)
            if new_file:
                writer.writeheader()
            writer.writerow(evaluation.row(is_best))
        self.evaluations.append(evaluation)
        self._next_eval = self._after(self.num_timesteps)
        kept = "" if not evaluation.footfalls_scored else f", kept the gait {evaluation.gait_kept:.0%}"
        self.print_fn(
            f"[{self.label}] eval at {self.num_timesteps:,} steps: {evaluation.speed_m_s:.3f} m/s, "
            f"{evaluation.falls}/{evaluation.episodes} fell{kept}" + (" -> new best/" if is_best else "")
        )
        return evaluation

    def _write_scalars(self, scalars: dict[str, float]) -> None:
        """Write ``scalars`` to the logger's outputs at this step, leaving its pending values pending
        (Logger.dump would write the last update's train/* values at this step too)."""
        values = {key: value for key, value in scalars.items() if math.isfinite(value)}
        for output in self.logger.output_formats:
            if isinstance(output, KVWriter):
                output.write(values, dict.fromkeys(values, ()), self.num_timesteps)


class StopRequest:
    """Ctrl-C as a request to stop: the first asks training to end at its next env step (so that
    the run saves its final checkpoint from a whole update); a later one aborts (``aborted``) by
    raising KeyboardInterrupt, which code that must not be torn holds back until it is done
    (agents.runs.sigint_deferred).

    ``ignore_after_stop``: once a stop was requested, leave Ctrl-C ignored when the block ends
    instead of handing it back, for a program that exits next: no press during its exit can then
    turn the exit code into a traceback (Python's own handler would raise in whatever code runs,
    and from late in the interpreter's shutdown a SIGINT kills the process).
    """

    def __init__(
        self, label: str = "", print_fn: Callable[[str], None] = print, ignore_after_stop: bool = False
    ) -> None:
        self.label = label
        self.print_fn = print_fn
        self.ignore_after_stop = ignore_after_stop
        self.requested = False
        self.aborted = False

    @contextlib.contextmanager
    def handling_sigint(self) -> Iterator[None]:
        """Take over Ctrl-C (SIGINT) inside the block (only the main thread can: elsewhere, no-op)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
            # a background job (nohup, `&` in a script) whose starter chose to ignore Ctrl-C
            yield
            return
        previous = signal.signal(signal.SIGINT, self._on_sigint)
        try:
            yield
        finally:
            if self.requested and self.ignore_after_stop:
                signal.signal(signal.SIGINT, signal.SIG_IGN)
            else:
                signal.signal(signal.SIGINT, previous if previous is not None else signal.default_int_handler)

    def _on_sigint(self, signum: int, frame: object) -> None:
        if self.requested:
            self.aborted = True
            raise KeyboardInterrupt
        self.requested = True
        self.print_fn(
            f"\n[{self.label}] Ctrl-C: stopping at the next env step to save a final checkpoint "
            "(Ctrl-C again to abort)"
        )


class StopOnRequest(BaseCallback):
    """Ends training at the first env step after a :class:`StopRequest`."""

    def __init__(self, stop: StopRequest) -> None:
        super().__init__()
        self.stop = stop

    def _on_step(self) -> bool:
        return not self.stop.requested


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
        dropped = truncate_progress(self.csv_path, self.num_timesteps)
        if dropped:
            self.print_fn(
                f"[{self.label}] {PROGRESS_FILE}: dropped {dropped} row(s) past step {self.num_timesteps:,}, "
                "logged by a session that ended before its next checkpoint"
            )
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
        episode_scalars = self._episode_scalars()
        for key, value in episode_scalars.items():
            if math.isfinite(value):
                self.logger.record(key, value)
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
        } | episode_scalars
        new_file = not self.csv_path.exists()
        # a resumed run keeps its file's columns (one written before a column was added lacks it)
        columns = PROGRESS_COLUMNS if new_file else _header(self.csv_path) or PROGRESS_COLUMNS
        with sigint_deferred(), open(self.csv_path, "a", newline="") as file:  # a Ctrl-C tears no row
            writer = csv.DictWriter(file, fieldnames=columns, extrasaction="ignore")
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

    def _episode_scalars(self) -> dict[str, float]:
        """:data:`EPISODE_SCALARS` over SB3's window of recent episodes (NaN if none has the key)."""
        episodes = list(self.model.ep_info_buffer or ())

        def mean(key: str) -> float:
            values = [ep[key] for ep in episodes if key in ep and math.isfinite(ep[key])]
            return float(np.mean(values)) if values else math.nan

        scalars = {name: mean(key) for name, key in REWARD_SCALARS.items()}
        scalars["reward/total"] = float(np.mean([ep["r"] for ep in episodes])) if episodes else math.nan
        scalars["rollout/fall_rate"] = mean(FELL_KEY)
        scalars["rollout/entrained_rate"] = mean(ENTRAINED_KEY)
        return scalars


def truncate_progress(csv_path: Path, num_timesteps: int) -> int:
    """Drop the rows of progress.csv past ``num_timesteps`` (and a torn last row); return how many.

    A session starts from a checkpoint (or from 0): rows logged after it belong to a session that
    was killed before its next checkpoint, and its steps are trained again, so that keeping them
    would log those steps twice. The file is rewritten under another name and renamed into place.
    """
    if not csv_path.exists():
        return 0
    with open(csv_path, newline="") as file:
        text = file.read()
    lines = text.splitlines(keepends=True)
    header = next(csv.reader(lines[:1]), [])
    if "timesteps" not in header or not lines[0].endswith("\n"):
        return 0  # not a progress.csv this module wrote: left as it is
    column = header.index("timesteps")
    kept, dropped = [lines[0]], 0
    for line in lines[1:]:
        fields = next(csv.reader([line]), [])
        # a kill mid-write leaves a row without its end (maybe inside the number)
        whole = line.endswith("\n") and len(fields) == len(header)
        try:
            keep = whole and int(fields[column]) <= num_timesteps
        except ValueError:
            keep = False
        if keep:
            kept.append(line)
        else:
            dropped += 1
    if dropped:
        staged = csv_path.with_name(f".{csv_path.name}.tmp")
        with sigint_deferred():
            with open(staged, "w", newline="") as file:
                file.write("".join(kept))
                file.flush()
                os.fsync(file.fileno())
            os.replace(staged, csv_path)
    return dropped


def _rows(csv_path: Path) -> list[dict[str, str]]:
    with open(csv_path, newline="") as file:
        return list(csv.DictReader(file))


def _header(csv_path: Path) -> tuple[str, ...]:
    with open(csv_path, newline="") as file:
        return tuple(next(csv.reader(file), ()))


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
    "EPISODE_SCALARS",
    "PROGRESS_COLUMNS",
    "REWARD_SCALARS",
    "SPEED_KEY",
    "CheckpointCallback",
    "EvalCallback",
    "ProgressCallback",
    "StopOnRequest",
    "StopRequest",
    "truncate_progress",
]
