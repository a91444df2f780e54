"""The on-disk layout of training runs, their checkpoints and the shipped policies, and the one loader.

A run folder ``<run_root>/<env>__<exp>_<gait>__<seed>__<YYYYmmdd-HHMMSS>/`` holds::

    config.yaml          resolved config (agents.config.load_config reads it back)
    command.txt          the command line of each session (one per line; resumes append)
    git_revision.txt     the git revision of each session ("unknown" outside git)
    progress.csv         timesteps, episode reward, forward speed, wall time per rollout
    tensorboard/         SB3's TensorBoard logs
    checkpoints/
        step_000300000/  one checkpoint: model.zip (the SB3 model) + vecnormalize.pkl (its statistics)
        ...

A checkpoint is one folder, written as ``checkpoints/.step_<n>.<random>.tmp/`` and renamed into
place at once (``os.replace`` of the folder), so it is either there whole or not at all; a save
killed halfway leaves only the hidden temporary folder, which the next save (or run) removes
(:func:`remove_orphan_temps`). A run's latest checkpoint is its newest ``step_<n>/`` folder.

A shipped policy (``agents/pretrained/<gait>/``) is itself one checkpoint folder, with the run's
config.yaml (and provenance files) beside model.zip and vecnormalize.pkl.

:func:`load_agent` loads any of the three: a run folder (its newest intact checkpoint), a
checkpoint folder, or a shipped policy folder. A file that cannot be read is a
:class:`CheckpointReadError` naming it; given a run folder, the loaders (:func:`load_agent`,
:func:`resume_checkpoint`) fall back to the newest checkpoint that loads, and say which they
skipped (:func:`newest_intact`).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import re
import secrets
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING, TypeVar

from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from agents.config import Config, load_config, to_yaml

if TYPE_CHECKING:
    from agents.agent import ResidualPolicyAgent

CONFIG_FILE = "config.yaml"
COMMAND_FILE = "command.txt"
GIT_REVISION_FILE = "git_revision.txt"
PROGRESS_FILE = "progress.csv"
TENSORBOARD_DIR = "tensorboard"
CHECKPOINT_DIR = "checkpoints"
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
STEP_CHECKPOINT = re.compile(r"step_(\d+)")
"""A step checkpoint's folder name (:func:`step_name`), with its env steps."""
OLD_LAYOUT = re.compile(r"(latest|step_\d+)(\.zip|_vecnormalize\.pkl)")
"""The files of the two-file checkpoint layout of older runs (``<tag>.zip`` + ``<tag>_vecnormalize.pkl``)."""
REPO_ROOT = Path(__file__).resolve().parent.parent


T = TypeVar("T")


class CheckpointLayoutError(FileNotFoundError):
    """A run folder from before checkpoints were folders (``checkpoints/<tag>.zip`` + ``<tag>_vecnormalize.pkl``)."""


class CheckpointReadError(ValueError):
    """A checkpoint file that cannot be used (truncated, corrupt, or not what its checkpoint saved);
    the message names the file."""


# --- the run folder -------------------------------------------------------------------------


def git_revision(repo: Path = REPO_ROOT) -> str:
    """``<sha>`` of HEAD, ``<sha>-dirty`` with uncommitted changes to tracked files, else "unknown"."""
    try:
        sha = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{sha}-dirty" if status else sha


def new_run_dir(config: Config, timestamp: str | None = None) -> Path:
    """Create ``<run_root>/<env>__<exp>_<gait>__<seed>__<timestamp>`` (suffixed if it exists)."""
    timestamp = timestamp or time.strftime("%Y%m%d-%H%M%S")
    base = Path(config.train.run_root) / config.run_name(timestamp)
    run_dir, n = base, 0
    while True:
        try:
            run_dir.mkdir(parents=True, exist_ok=False)
            return run_dir
        except FileExistsError:
            n += 1
            run_dir = base.with_name(f"{base.name}-{n}")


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


def run_folder(path: str | Path) -> Path:
    """The run folder of a run folder, its checkpoints/ folder, a checkpoint folder in it or a
    file in one (a shipped policy folder is its own)."""
    path = Path(path)
    if path.is_file():
        path = path.parent
    if path.parent.name == CHECKPOINT_DIR and STEP_CHECKPOINT.fullmatch(path.name):
        return path.parent.parent
    return path.parent if path.name == CHECKPOINT_DIR else path


def checkpoint_dir(run_dir: str | Path) -> Path:
    """The folder of a run's checkpoints."""
    return run_folder(run_dir) / CHECKPOINT_DIR


# --- finding checkpoints --------------------------------------------------------------------


def step_name(num_timesteps: int) -> str:
    """The folder name of the checkpoint at ``num_timesteps``."""
    return f"step_{num_timesteps:09d}"


def is_checkpoint(path: str | Path) -> bool:
    """Whether ``path`` is a whole checkpoint folder (model.zip and vecnormalize.pkl); a shipped
    policy folder is one."""
    return not missing_files(path)


def missing_files(checkpoint: str | Path) -> list[str]:
    """The files of a checkpoint folder that are not there (model.zip, vecnormalize.pkl)."""
    return [name for name in (MODEL_FILE, VECNORMALIZE_FILE) if not (Path(checkpoint) / name).is_file()]


def _old_layout_error(folder: Path) -> CheckpointLayoutError:
    return CheckpointLayoutError(
        f"{folder} holds checkpoints in the old two-file layout (<tag>.zip + <tag>_vecnormalize.pkl); "
        f"expected one folder per checkpoint, {CHECKPOINT_DIR}/step_<n>/ holding {MODEL_FILE} and "
        f"{VECNORMALIZE_FILE}. Move each step_<n>.zip and step_<n>_vecnormalize.pkl into step_<n>/ "
        f"under those names to load it"
    )


def _has_old_layout(folder: Path) -> bool:
    return folder.is_dir() and any(OLD_LAYOUT.fullmatch(p.name) for p in folder.iterdir())


def step_checkpoints(run: str | Path) -> list[tuple[int, Path]]:
    """(env steps, folder) of every step checkpoint of a run, by env steps (whole or not: see
    :func:`is_checkpoint`). A run without any is a FileNotFoundError."""
    folder = checkpoint_dir(run)
    found = sorted(
        (int(match.group(1)), path)
        for path in (folder.iterdir() if folder.is_dir() else ())
        if path.is_dir() and (match := STEP_CHECKPOINT.fullmatch(path.name))
    )
    if not found:
        if _has_old_layout(folder):
            raise _old_layout_error(folder)
        raise FileNotFoundError(f"no step checkpoints ({CHECKPOINT_DIR}/step_<n>/) in {run_folder(run)}")
    return found


def newest_checkpoint(run: str | Path) -> Path | None:
    """The newest whole checkpoint folder of a run (None: none)."""
    folder = checkpoint_dir(run)
    if not folder.is_dir():
        return None
    whole = [p for p in folder.iterdir() if STEP_CHECKPOINT.fullmatch(p.name) and is_checkpoint(p)]
    return max(whole, key=lambda p: int(p.name.split("_")[1]), default=None)


def find_checkpoint(path: str | Path) -> Path:
    """The checkpoint folder ``path`` means: itself (a checkpoint or shipped policy folder), or the
    newest checkpoint of a run folder or its checkpoints/ folder."""
    path = Path(path)
    if path.is_file() and path.name == MODEL_FILE:
        path = path.parent
    if path.is_dir() and (path / MODEL_FILE).is_file():
        if not (path / VECNORMALIZE_FILE).is_file():
            raise FileNotFoundError(f"checkpoint {path} has no {VECNORMALIZE_FILE} beside its {MODEL_FILE}")
        return path
    if path.is_dir() and (path.name == CHECKPOINT_DIR or (path / CHECKPOINT_DIR).is_dir()):
        newest = newest_checkpoint(path)
        if newest is not None:
            return newest
        if _has_old_layout(checkpoint_dir(path)):
            raise _old_layout_error(checkpoint_dir(path))
        raise FileNotFoundError(f"no checkpoint in {checkpoint_dir(path)}")
    if OLD_LAYOUT.fullmatch(path.name) or _has_old_layout(path):
        raise _old_layout_error(path if path.is_dir() else path.parent)
    raise FileNotFoundError(
        f"no checkpoint at {path}: expected a run folder, a checkpoint folder ({MODEL_FILE} + "
        f"{VECNORMALIZE_FILE}) or a shipped policy folder"
    )


def checkpoint_config(checkpoint: str | Path) -> Config | None:
    """The config of a checkpoint: its own config.yaml (a shipped policy) or its run's (None: neither)."""
    checkpoint = Path(checkpoint)
    for candidate in (checkpoint / CONFIG_FILE, run_folder(checkpoint) / CONFIG_FILE):
        if candidate.is_file():
            return load_config(candidate)
    return None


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
    model: BaseAlgorithm, vec_normalize: VecNormalize, folder: Path, name: str | None = None
) -> Path:
    """Save the model and its VecNormalize statistics as one checkpoint folder in ``folder``
    (``name``, default ``step_<num_timesteps>``), all or nothing; return it.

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
    "CHECKPOINT_DIR",
    "COMMAND_FILE",
    "CONFIG_FILE",
    "GIT_REVISION_FILE",
    "MODEL_FILE",
    "PROGRESS_FILE",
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
    "save_checkpoint",
    "sigint_deferred",
    "step_checkpoints",
    "step_name",
]
