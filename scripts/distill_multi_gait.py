"""A checkout's shim for ``cpgquad distill`` (:mod:`agents.commands.distill`).

    python scripts/distill_multi_gait.py --help        # = cpgquad distill --help

The command lives in the package, so that an installed wheel (which has no scripts/) has it too.
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/distill_multi_gait.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.commands.distill import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
