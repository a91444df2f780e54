"""Residual-PPO policies shipped with the repository, one per gait, under ``agents/pretrained/<gait>/``.

Each gait's folder is one checkpoint folder (agents/runs.py) with the rest of what evaluating the
policy needs, and where it came from::

    model.zip          the SB3 PPO model (the run's newest checkpoint's)
    vecnormalize.pkl   its frozen observation statistics
    config.yaml        the run's resolved config (agents.config.load_config reads it)
    progress.csv       the run's learning curve
    comparison.md      scripts/evaluate.py's report on it (when installed from there)
    command.txt, git_revision.txt, source.txt   how and from which run it was trained

``load_pretrained("trot")`` gives a :class:`~agents.residual_ppo.ResidualPolicyAgent` (through
:func:`agents.runs.load_agent`, which also takes the folder's path);
``install_pretrained(run_dir, "trot")`` copies a run into place. Policies trained with pushes,
rough ground and the wrong body live beside them, under ``agents/pretrained/robust/<gait>/``:
``load_pretrained("trot", variant="robust")`` (the flat-ground ones stay the default). The policy trained on every gait
lives under ``multi_gait/``: ``load_pretrained("multi_gait")``, whose ``.make_env()`` draws the
gait at each reset and ``.make_env(gait="pace")`` holds one.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from agents.agent import ResidualPolicyAgent
from agents.config import load_config
from agents.runs import (
    COMMAND_FILE,
    CONFIG_FILE,
    GIT_REVISION_FILE,
    MODEL_FILE,
    PROGRESS_FILE,
    VECNORMALIZE_FILE,
    find_checkpoint,
    is_checkpoint,
    load_agent,
    missing_files,
)
from cpg_env.core.gaits import gait_names
from cpg_env.lab.rollout import NamedAgent

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
"""Where the shipped policies live (a folder per gait)."""
MULTI_GAIT = "multi_gait"
"""The folder (and ``load_pretrained`` name) of a policy trained on several gaits."""
COMPARISON_FILE = "comparison.md"
SOURCE_FILE = "source.txt"
PROVENANCE_FILES: tuple[str, ...] = (COMMAND_FILE, GIT_REVISION_FILE)
"""Run-folder files copied along when present: the command lines and git revisions of its sessions."""


VARIANTS: tuple[str, ...] = ("flat", "robust")
"""``flat``: trained on flat ground with the body the mappings were tuned on (the default);
``robust``: trained with pushes, rough ground and a randomised body (in ``robust/``)."""


def variant_root(root: str | Path, variant: str) -> Path:
    """The folder of ``variant``'s policies under ``root``, or a ValueError naming the valid variants."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown pretrained variant {variant!r}; valid variants are {list(VARIANTS)}")
    return Path(root) if variant == "flat" else Path(root) / variant


class PretrainedNotFoundError(FileNotFoundError):
    """No shipped policy for the asked gait (the message lists the gaits there are)."""


def list_pretrained(root: str | Path = PRETRAINED_DIR) -> dict[str, Path]:
    """Gait -> folder of every complete shipped policy under ``root``, sorted by gait."""
    root = Path(root)
    if not root.is_dir():
        return {}
    # Dot-folders are install_pretrained's staging copies, complete or not.
    return {
        p.name: p
        for p in sorted(root.iterdir())
        if p.is_dir() and not p.name.startswith(".") and is_checkpoint(p) and (p / CONFIG_FILE).is_file()
    }


def _missing(folder: Path) -> list[str]:
    """What a shipped policy folder lacks: a checkpoint's files and the run's config."""
    return [*missing_files(folder), *([] if (folder / CONFIG_FILE).is_file() else [CONFIG_FILE])]


def load_pretrained(
    gait: str, root: str | Path = PRETRAINED_DIR, device: str = "cpu", variant: str = "flat"
) -> ResidualPolicyAgent:
    """The shipped residual policy for ``gait`` (or ``"multi_gait"``, the policy for every gait),
    of ``variant`` (:data:`VARIANTS`: ``"flat"``, or ``"robust"``, trained with perturbations).

    No folder for it is a :class:`PretrainedNotFoundError` listing the others; a folder that lacks
    a file is one naming the file and the folder; a file that cannot be read is an
    :class:`agents.runs.CheckpointReadError` naming it.
    """
    root = variant_root(root, variant)
    available = list_pretrained(root)
    folder = root / gait
    if gait not in available:
        shipped = ", ".join(available) if available else "none"
        if folder.is_dir() and not gait.startswith("."):
            raise PretrainedNotFoundError(
                f"the pretrained policy folder {folder} has no {' and no '.join(_missing(folder))}; "
                f"complete gaits in {root}: {shipped}. Reinstall it with "
                "agents.pretrained.install_pretrained(run_dir, gait) or scripts/evaluate.py RUN_DIR --install-pretrained"
            )
        raise PretrainedNotFoundError(
            f"no {variant} pretrained policy for gait {gait!r} in {root}; available gaits: {shipped}. "
            f"Install one with agents.pretrained.install_pretrained(run_dir, gait, variant={variant!r}) "
            "or scripts/evaluate.py RUN_DIR --install-pretrained"
        )
    return load_agent(available[gait], device=device)


def as_agent(policy: ResidualPolicyAgent, name: str) -> NamedAgent:
    """A loaded policy as a named evaluation agent, pinned to the task settings it was trained with
    (its gait's mapping, drive, reward...) but not to the world it trained in: a robust policy's
    kicks, random body and ground are the evaluation's to set (:meth:`ResidualPolicyAgent.task_env_kwargs`)."""
    return NamedAgent(policy, name=name, env_kwargs=policy.task_env_kwargs())


def pretrained_agents(
    gaits: Iterable[str] | None = None,
    root: str | Path = PRETRAINED_DIR,
    name: str = "pretrained",
    variant: str = "flat",
) -> dict[str, NamedAgent]:
    """Gait -> its shipped policy of ``variant`` as an evaluation agent, for ``gaits`` (None: every
    shipped per-gait policy; the multi-gait one is not a gait's)."""
    chosen = (
        [name for name in list_pretrained(variant_root(root, variant)) if name != MULTI_GAIT]
        if gaits is None
        else list(dict.fromkeys(gaits))
    )
    return {gait: as_agent(load_pretrained(gait, root, variant=variant), name) for gait in chosen}


def install_pretrained(
    run_dir: str | Path,
    gait: str | None = None,
    dest: str | Path = PRETRAINED_DIR,
    comparison_md: str | Path | None = None,
    variant: str = "flat",
) -> Path:
    """Copy a run's newest checkpoint (model and statistics), config and progress.csv to
    ``dest/<gait>/`` (``dest/robust/<gait>/`` for ``variant="robust"``).

    ``gait`` defaults to the run's trained gait, or to ``"multi_gait"`` for a run trained on several
    gaits. An existing folder is replaced whole, so no file of an older policy is left beside the new one.
    """
    run_dir = Path(run_dir)
    config_path = run_dir / CONFIG_FILE
    if not config_path.is_file():
        raise FileNotFoundError(f"{run_dir} has no {CONFIG_FILE}: not a run folder")
    config = load_config(config_path)
    if gait is None:
        gait = MULTI_GAIT if config.env.multi_gait else config.env.gait
    if gait == MULTI_GAIT and not config.env.multi_gait:
        raise ValueError(
            f"{run_dir.name} was trained on {config.env.gait!r} alone; install it under that gait"
        )
    if gait not in (*gait_names(), MULTI_GAIT):
        raise ValueError(f"unknown gait {gait!r}; valid names are {[*gait_names(), MULTI_GAIT]}")
    checkpoint = find_checkpoint(run_dir)

    dest = variant_root(dest, variant)
    dest.mkdir(parents=True, exist_ok=True)
    # Fill a sibling temporary folder first, so a failed copy never leaves a half-installed gait.
    staging = Path(tempfile.mkdtemp(prefix=f".{gait}.", dir=dest))
    try:
        shutil.copyfile(checkpoint / MODEL_FILE, staging / MODEL_FILE)
        shutil.copyfile(checkpoint / VECNORMALIZE_FILE, staging / VECNORMALIZE_FILE)
        shutil.copyfile(config_path, staging / CONFIG_FILE)
        for name in (PROGRESS_FILE, *PROVENANCE_FILES):
            if (run_dir / name).is_file():
                shutil.copyfile(run_dir / name, staging / name)
        if comparison_md is not None:
            shutil.copyfile(comparison_md, staging / COMPARISON_FILE)
        (staging / SOURCE_FILE).write_text(
            f"run: {run_dir.resolve().name}\ncheckpoint: {checkpoint.relative_to(run_dir)}\n"
        )
        target = dest / gait
        if target.exists():
            shutil.rmtree(target)
        staging.rename(target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target


__all__ = [
    "MULTI_GAIT",
    "PRETRAINED_DIR",
    "VARIANTS",
    "PretrainedNotFoundError",
    "as_agent",
    "install_pretrained",
    "list_pretrained",
    "load_pretrained",
    "pretrained_agents",
    "variant_root",
]
