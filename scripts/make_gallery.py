"""The docs' gait gallery clips: a checkout's shim for ``python -m agents.analysis.gallery``
(:mod:`agents.analysis.gallery`), with the same flags.

    MUJOCO_GL=egl python scripts/make_gallery.py --out docs/gallery/clips
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/make_gallery.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.analysis.gallery import main, parse_args

__all__ = ["main", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
