"""Saving and loading the checkpoints of runs and shipped policies: all-or-nothing saves, the one loader.

A run folder's layout (``config.yaml``, ``command.txt``, ``checkpoints/step_<n>/`` holding ``model.zip``
and ``vecnormalize.pkl``, ...) is written out in :mod:`agents.run_folders`.

A checkpoint is one folder, written as ``checkpoints/.step_<n>.<random>.tmp/`` and renamed into
place at once (``os.replace`` of the folder), so it is either there whole or not at all; a save
killed halfway leaves only the hidden temporary folder, which the next save (or run) removes
(:func:`remove_orphan_temps`). A run's latest checkpoint is its newest ``step_<n>/`` folder.

:func:`load_agent` loads any of the three: a run folder (its newest intact checkpoint), a
checkpoint folder, or a shipped policy folder. A file that cannot be read is a
:class:`CheckpointReadError` naming it; given a run folder, the loaders (:func:`load_agent`,
:func:`resume_checkpoint`) fall back to the newest checkpoint that loads, and say which they
skipped (:func:`newest_intact`).

This module writes and loads checkpoints; every name of :mod:`agents.run_folders` (the layout's
names, run folders, finding checkpoints) is importable from here too.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import secrets
import shutil
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, TYPE_CHECKING, TypeVar

from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from agents.config import Config, to_yaml
from agents.run_folders import (
    BEST_DIR,
    CHECKPOINT_DIR,
    COMMAND_FILE,
    CONFIG_FILE,
    EVALUATIONS_FILE,
    GIT_REVISION_FILE,
    MODEL_FILE,
    OLD_LAYOUT,
    PROGRESS_FILE,
    REPO_ROOT,
    STEP_CHECKPOINT,
    TENSORBOARD_DIR,
    VECNORMALIZE_FILE,
    CheckpointLayoutError,
    checkpoint_config,
    checkpoint_dir,
    find_checkpoint,
    git_revision,
    is_checkpoint,
    missing_files,
    new_run_dir,
    newest_checkpoint,
    run_folder,
    run_label,
    step_checkpoints,
    step_name,
)

if TYPE_CHECKING:
    from agents.agent import ResidualPolicyAgent

T = TypeVar("T")


class CheckpointReadError(ValueError):
    """A checkpoint file that cannot be used (truncated, corrupt, or not what its checkpoint saved);
    the message names the file."""


def record_session(run_dir: Path, config: Config, command: str) -> None:
    """Write the run's config.yaml and append the session's command line and git revision."""
    revision = git_revision()
    # A resume rewrites config.yaml: renamed into place, so that no kill leaves a run without one.
    staged = run_dir / f".{CONFIG_FILE}.tmp"
    with sigint_deferred():
        to_yaml(config, staged)
        os.replace(staged, run_dir / CONFIG_FILE)
        with open(run_dir / COMMAND_FILE, "a") as file:
            file.write(command + "\n")
        with open(run_dir / GIT_REVISION_FILE, "a") as file:
            file.write(revision + "\n")


# --- loading --------------------------------------------------------------------------------


@contextlib.contextmanager
def _reading(path: Path) -> Iterator[None]:
    """Read ``path`` whole before a Ctrl-C lands (interrupted inside, torch or pickle could raise
    an error of their own, which would blame the file), and name the file in any error."""
    with sigint_deferred():
        try:
            yield
        except Exception as error:  # truncated or corrupt: zipfile, torch and pickle raise many kinds
            raise CheckpointReadError(f"cannot load {path}: {type(error).__name__}: {error}") from error


def load_vec_normalize(path: Path) -> VecNormalize:
    """Unpickle saved VecNormalize statistics without an env, frozen for evaluation
    (:class:`CheckpointReadError` naming the file if it cannot be).

    Only load files you wrote: this is ``pickle``.
    """
    with open(path, "rb") as file, _reading(path):
        vec_normalize = pickle.load(file)
    if not isinstance(vec_normalize, VecNormalize):
        raise CheckpointReadError(
            f"{path} does not hold VecNormalize statistics (got {type(vec_normalize).__name__})"
        )
    vec_normalize.training = False
    vec_normalize.norm_reward = False
    return vec_normalize


def _check_steps(checkpoint: Path, model: BaseAlgorithm) -> None:
    match = STEP_CHECKPOINT.fullmatch(checkpoint.name)
    if match and int(match.group(1)) != model.num_timesteps:
        raise CheckpointReadError(
            f"{checkpoint / MODEL_FILE} holds a model of {model.num_timesteps} steps, not {int(match.group(1))}: "
            "not the file this checkpoint saved"
        )


def load_checkpoint(
    checkpoint: str | Path, device: str = "cpu", make_venv: Callable[[], VecEnv] | None = None
) -> tuple[PPO, VecNormalize]:
    """The model and its VecNormalize statistics of one checkpoint folder, checked to belong together
    (a ``step_<n>`` folder's model has n steps). A missing file is a FileNotFoundError, one that
    cannot be read a :class:`CheckpointReadError`; both name it.

    Without ``make_venv`` the statistics are frozen for evaluation; with it they are attached to
    the env it builds and the model to them, to train on (n_envs may differ from the saved run's).
    """
    checkpoint = Path(checkpoint)
    missing = missing_files(checkpoint)
    if missing:
        raise FileNotFoundError(f"checkpoint {checkpoint} has no {' and no '.join(missing)}")
    vec_normalize = load_vec_normalize(checkpoint / VECNORMALIZE_FILE)
    if make_venv is not None:
        vec_normalize.set_venv(make_venv())
    try:
        with _reading(checkpoint / MODEL_FILE):
            model = PPO.load(
                checkpoint / MODEL_FILE, env=None if make_venv is None else vec_normalize, device=device
            )
        _check_steps(checkpoint, model)
    except BaseException:
        if make_venv is not None:
            vec_normalize.close()
        raise
    return model, vec_normalize


def newest_intact(
    run: str | Path, load: Callable[[Path], T], doing: str, say: Callable[[str], None] = print
) -> tuple[T, Path]:
    """``load(checkpoint)`` of a run's newest step checkpoint that is whole and loads, and that
    checkpoint. Where it skipped newer ones it says so through ``say``: ``[<run>] <doing>
    step_<n>, the newest intact checkpoint; skipped ...`` with each one's reason.

    Skips only what :func:`load_checkpoint` blames on the files (a missing one, a
    :class:`CheckpointReadError`); any other error is raised. None intact is a FileNotFoundError
    listing them all.
    """
    skipped: list[str] = []
    for _, path in reversed(step_checkpoints(run)):
        missing = missing_files(path)
        if missing:
            skipped.append(f"{path.name}: incomplete (no {' and no '.join(missing)})")
            continue
        try:
            loaded = load(path)
        except CheckpointReadError as error:
            skipped.append(f"{path.name}: unreadable ({error})")
            continue
        if skipped:
            say(
                f"[{run_folder(run).name}] {doing} {path.name}, the newest intact checkpoint; skipped "
                + "; ".join(skipped)
            )
        return loaded, path
    raise FileNotFoundError(f"no intact checkpoint in {checkpoint_dir(run)}: " + "; ".join(skipped))


def _is_run(path: Path) -> bool:
    """Whether ``path`` is a run folder or its checkpoints/ folder (not one checkpoint)."""
    return (
        path.is_dir()
        and not (path / MODEL_FILE).exists()
        and (path.name == CHECKPOINT_DIR or (path / CHECKPOINT_DIR).is_dir())
    )


def load_agent(path: str | Path, device: str = "cpu", action_mode: str | None = None) -> ResidualPolicyAgent:
    """A trained policy from a run folder (its newest intact checkpoint: a newer one that is
    damaged is skipped, and named on stderr), a checkpoint folder or a shipped policy folder, with
    the config it was trained with (None where there is none).

    A file of the checkpoint that cannot be read is a :class:`CheckpointReadError` naming it.
    ``action_mode`` ("residual" / "direct"): also require a config with that action mode.
    """
    from agents.agent import ResidualPolicyAgent  # (it imports torch's PPO: only when loading)

    checkpoint = find_checkpoint(path)
    config = checkpoint_config(checkpoint)
    if action_mode is not None:
        if config is None:
            raise ValueError(
                f"{path} has no {CONFIG_FILE} beside its checkpoint; cannot tell its env settings"
            )
        if config.env.action_mode != action_mode:
            raise ValueError(
                f"{path} was trained with action_mode={config.env.action_mode!r}, expected {action_mode!r}"
            )
    if _is_run(Path(path)):

        def load(checkpoint: Path) -> tuple[PPO, VecNormalize]:
            return load_checkpoint(checkpoint, device=device)

        (model, vec_normalize), _ = newest_intact(
            path, load, "loading", say=lambda note: print(note, file=sys.stderr)
        )
    else:
        model, vec_normalize = load_checkpoint(checkpoint, device=device)
    return ResidualPolicyAgent(model, vec_normalize, config)


def resume_checkpoint(
    run_dir: Path, make_venv: Callable[[], VecEnv], device: str = "cpu"
) -> tuple[PPO, VecNormalize, Path]:
    """The newest checkpoint of a run that is whole and loads, attached to a fresh env to train on
    (:func:`load_checkpoint`). Says which one, on stdout, when it skipped a newer one (:func:`newest_intact`)."""

    def load(checkpoint: Path) -> tuple[PPO, VecNormalize]:
        return load_checkpoint(checkpoint, device=device, make_venv=make_venv)

    (model, vec_normalize), path = newest_intact(run_dir, load, "resuming from")
    return model, vec_normalize, path


# --- writing --------------------------------------------------------------------------------


def _fsync_dir(directory: Path) -> None:
    # A rename lives in the directory entry; without this a power cut can undo it.
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _write_file(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    with open(path, "wb") as file:
        write(file)
        file.flush()
        os.fsync(file.fileno())


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold Ctrl-C back until the block is done, then hand it to the handler it was meant for
    (Python's default raises KeyboardInterrupt there; a StopRequest records a stop).

    A Python-level handler, not a signal mask: in a process with other threads (torch's) the
    kernel may deliver SIGINT to one that does not block it, and Python would still raise in the
    main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught and callable(previous):
            previous(signal.SIGINT, None)
        elif caught and previous == signal.SIG_DFL:
            raise KeyboardInterrupt


def _temp_name(name: str) -> str:
    return f".{name}.{secrets.token_hex(4)}.tmp"


def save_checkpoint(
    model: BaseAlgorithm,
    vec_normalize: VecNormalize,
    folder: Path,
    name: str | None = None,
    extra_files: Mapping[str, str] | None = None,
) -> Path:
    """Save the model and its VecNormalize statistics as one checkpoint folder in ``folder``
    (``name``, default ``step_<num_timesteps>``), all or nothing; return it. ``extra_files``
    (file name -> text) go into the same folder, in the same all-or-nothing save.

    Both files go into a temporary folder, which is renamed into place at once. An exception (or
    Ctrl-C) before the rename removes the temporary folder and leaves every checkpoint as it was;
    Ctrl-C while a file or the rename is being written waits until it is done. A checkpoint of the
    same name is replaced. The temporary folders of earlier saves that were killed are removed
    first (:func:`remove_orphan_temps`), so that repeated kills cannot pile them up.
    """
    folder.mkdir(parents=True, exist_ok=True)
    remove_orphan_temps(folder)
    final = folder / (name or step_name(model.num_timesteps))
    tmp: Path | None = folder / _temp_name(final.name)
    try:
        tmp.mkdir()
        # Each file is written whole before a Ctrl-C lands: torch's zip writer, interrupted inside,
        # raises its own error ("inline_container.cc ... unexpected pos") in place of the
        # KeyboardInterrupt. A Ctrl-C held back here is raised between the files, abandoning the save.
        with sigint_deferred():
            # VecNormalize.save is pickle.dump(self) to a path; dumping to our own file lets us fsync it.
            _write_file(tmp / VECNORMALIZE_FILE, lambda f: pickle.dump(vec_normalize, f))
        with sigint_deferred():
            _write_file(tmp / MODEL_FILE, model.save)
        for file_name, text in (extra_files or {}).items():
            with sigint_deferred():
                _write_file(tmp / file_name, lambda f, text=text: f.write(text.encode()))
        _fsync_dir(tmp)
        with sigint_deferred():
            old = None
            if final.exists():
                # A directory cannot be renamed onto a non-empty one: move the old one aside first.
                old = folder / _temp_name(final.name)
                os.replace(final, old)
            try:
                os.replace(tmp, final)
            except BaseException:
                if old is not None:
                    os.replace(old, final)
                raise
            tmp = old  # removed below
            _fsync_dir(folder)
    finally:
        if tmp is not None:
            with sigint_deferred():
                shutil.rmtree(tmp, ignore_errors=True)
    return final


def remove_orphan_temps(folder: Path) -> list[Path]:
    """Delete the temporary folders (and files) killed saves left in ``folder``; return them.

    Only one process saves into a run's checkpoints/ at a time, so every temporary folder there
    that is not the current save's is a killed save's."""
    orphans = sorted(folder.glob(".*.tmp")) if folder.is_dir() else []
    for path in orphans:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    return orphans


__all__ = [
    "BEST_DIR",
    "CHECKPOINT_DIR",
    "COMMAND_FILE",
    "CONFIG_FILE",
    "EVALUATIONS_FILE",
    "GIT_REVISION_FILE",
    "MODEL_FILE",
    "OLD_LAYOUT",
    "PROGRESS_FILE",
    "REPO_ROOT",
    "STEP_CHECKPOINT",
    "TENSORBOARD_DIR",
    "VECNORMALIZE_FILE",
    "CheckpointLayoutError",
    "CheckpointReadError",
    "checkpoint_config",
    "checkpoint_dir",
    "find_checkpoint",
    "git_revision",
    "is_checkpoint",
    "load_agent",
    "load_checkpoint",
    "load_vec_normalize",
    "missing_files",
    "new_run_dir",
    "newest_checkpoint",
    "newest_intact",
    "record_session",
    "remove_orphan_temps",
    "resume_checkpoint",
    "run_folder",
    "run_label",
    "save_checkpoint",
    "sigint_deferred",
    "step_checkpoints",
    "step_name",
]
