"""The optional dependencies: which install extra brings each one, and the import that names that
extra when it is missing.

The base install (``pip install cpgquad``) is the env alone: mujoco, gymnasium, numpy, scipy and
pyyaml. Everything else sits in an extra of pyproject.toml's ``[project.optional-dependencies]``,
and the code that needs it imports it through :func:`require`, so a user without the extra reads
which one to install instead of a bare ``No module named 'matplotlib'``::

    Figure = require("matplotlib.figure", extra="viz").Figure
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

EXTRAS: dict[str, str] = {
    "rl": "training and loading agents (torch, stable-baselines3, tensorboard, tqdm)",
    "viz": "figures, videos and GIFs (matplotlib, imageio, imageio-ffmpeg, pillow)",
    "rerun": "Rerun recordings (rerun-sdk)",
    "tuning": "tuning the hip mapping (tyro)",
    "ray": "Ray clusters and Tune trials (ray[default,tune])",
    "zoo": "RL Baselines3 Zoo recipes (rl_zoo3, with the rl extra)",
    "test": "the test suite and the linter (pytest, ruff, and the rl, viz, rerun and tuning extras)",
    "docs": "the documentation site (sphinx, furo, myst-parser, and the rl, viz, rerun and tuning extras)",
    "all": "every extra but test and docs",
}
"""The install extras of pyproject.toml, each with what it is for (tests/test_extras.py checks
that the two agree)."""

PACKAGE = "cpgquad"
"""The distribution name the extras belong to (what ``pip install`` takes)."""


def install_hint(extra: str) -> str:
    """The pip command that installs ``extra``, e.g. ``pip install "cpgquad[viz]"``."""
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}; the extras are {', '.join(EXTRAS)}")
    return f'pip install "{PACKAGE}[{extra}]"'


def require(module: str, *, extra: str, needed_by: str | None = None) -> ModuleType:
    """Import ``module``, or raise ModuleNotFoundError naming the install ``extra`` that brings it.

    ``needed_by`` says what needs it, as the message's subject (default: "this").
    """
    hint = install_hint(extra)  # an unknown extra is a bug here, whether or not the import works
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as error:
        missing = error.name or module
        # only the package asked for, or one of its own parts, being absent means the extra is
        # missing; a broken install of something else underneath keeps its own message
        if missing.split(".")[0] != module.split(".")[0]:
            raise
        what = f"{needed_by} needs" if needed_by else "this needs"
        raise ModuleNotFoundError(
            f"{what} {module.split('.')[0]}, which the base install leaves out: {hint}", name=missing
        ) from error


def require_installed(*modules: str, extra: str, needed_by: str) -> None:
    """Raise ModuleNotFoundError naming ``extra`` unless every one of ``modules`` is installed.

    Looks the modules up without importing them, for a package's face that should stay quick to
    import (``agents`` needs torch, but only its training and loading modules import it).
    """
    hint = install_hint(extra)
    for module in modules:
        try:
            found = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:  # a parent package is missing
            found = False
        if not found:
            raise ModuleNotFoundError(
                f"{needed_by} needs {module.split('.')[0]}, which the base install leaves out: {hint}",
                name=module,
            )
