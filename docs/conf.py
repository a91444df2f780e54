"""Sphinx configuration of the CPGQuad documentation (``sphinx-build -W docs docs/_build/html``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))  # the checkout's cpg_env and agents, not an installed copy
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("MUJOCO_GL", "egl")  # the info-key table makes an env (no window needed)

import cpg_env  # noqa: E402

project = "CPGQuad"
author = "CPGQuad contributors"
copyright = "2026, CPGQuad contributors"
release = cpg_env.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "cpgquad_docs",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "cleanrl", "README.md", "Thumbs.db", ".DS_Store"]

myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3

autosummary_generate = True
autosummary_imported_members = False
# ignore-module-all: a module documents what it defines, not the names its __all__ re-exports
# (those have their own module's page), so nothing is described twice
autodoc_default_options = {"members": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"

html_theme = "furo"
html_title = f"CPGQuad {release}"
html_static_path: list[str] = []
html_theme_options = {"navigation_with_keys": True}

# Two dataclasses document a field named ``seeds`` (EvalConfig, EpisodeFlags), and Sphinx's python
# domain warns when a bare name in an autodoc'd signature could mean either; the API pages name
# both fully, so the ambiguity is only in that fuzzy lookup (no link is wrong or missing).
suppress_warnings = ["ref.python"]
