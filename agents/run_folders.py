"""The on-disk layout of training runs and their checkpoints: the file names, making a run folder, and
finding a run's checkpoints.

A run folder ``<run_root>/<env>__<exp>_<gait>__<seed>__<YYYYmmdd-HHMMSS>/`` holds::

    config.yaml          resolved config (agents.config.load_config reads it back)
    command.txt          the command line of each session (one per line; resumes append)
    git_revision.txt     the git revision of each session ("unknown" outside git)
    progress.csv         timesteps, episode reward, forward speed, wall time per rollout
    tensorboard/         SB3's TensorBoard logs
    checkpoints/
        step_000300000/  one checkpoint: model.zip (the SB3 model) + vecnormalize.pkl (its statistics)
        ...
    evaluations.csv      the periodic deterministic evaluations (agents.callbacks.EvalCallback)
    best/                the best evaluated checkpoint by eval's rule (agents.config_schema.EvalConfig),
                         with evaluation.yaml, the evaluation that made it the best

A run's latest checkpoint is its newest ``step_<n>/`` folder. A shipped policy
(``agents/pretrained/<gait>/``) is itself one checkpoint folder, with the run's config.yaml (and
provenance files) beside model.zip and vecnormalize.pkl. Writing and loading checkpoints is
:mod:`agents.runs`'s job.
"""

from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path

from agents.config import Config, load_config

CONFIG_FILE = "config.yaml"
COMMAND_FILE = "command.txt"
GIT_REVISION_FILE = "git_revision.txt"
PROGRESS_FILE = "progress.csv"
EVALUATIONS_FILE = "evaluations.csv"
"""The run's periodic evaluations, one row per evaluation (agents.training_eval.EVALUATION_COLUMNS)."""
TENSORBOARD_DIR = "tensorboard"
CHECKPOINT_DIR = "checkpoints"
BEST_DIR = "best"
"""The run's best evaluated checkpoint (one checkpoint folder beside checkpoints/)."""
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
STEP_CHECKPOINT = re.compile(r"step_(\d+)")
"""A step checkpoint's folder name (:func:`step_name`), with its env steps."""
OLD_LAYOUT = re.compile(r"(latest|step_\d+)(\.zip|_vecnormalize\.pkl)")
"""The files of the two-file checkpoint layout of older runs (``<tag>.zip`` + ``<tag>_vecnormalize.pkl``)."""
REPO_ROOT = Path(__file__).resolve().parent.parent


class CheckpointLayoutError(FileNotFoundError):
    """A run folder from before checkpoints were folders (``checkpoints/<tag>.zip`` + ``<tag>_vecnormalize.pkl``)."""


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


def run_folder(path: str | Path) -> Path:
    """The run folder of a run folder, its checkpoints/ folder, a checkpoint folder in it or a
    file in one (a shipped policy folder is its own)."""
    path = Path(path)
    if path.is_file():
        path = path.parent
    if path.parent.name == CHECKPOINT_DIR and STEP_CHECKPOINT.fullmatch(path.name):
        return path.parent.parent
    if path.name == BEST_DIR and (path.parent / CHECKPOINT_DIR).is_dir():
        return path.parent
    return path.parent if path.name == CHECKPOINT_DIR else path


def run_label(path: str | Path) -> str:
    """A trained run's name in titles and file names: its folder's, and the checkpoint's below it
    (``<run>/best``, ``<run>/step_000300000``) when ``path`` names one."""
    path = Path(path).resolve()
    run = run_folder(path)
    return run.name if path == run else f"{run.name}/{path.name}"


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
