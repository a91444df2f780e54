"""A checkout's shim for ``cpgquad compare-multi-gait`` (:mod:`agents.analysis.commands.compare_multi_gait`).

    python scripts/compare_multi_gait.py --help        # = cpgquad compare-multi-gait --help

The command lives in the package, so that an installed wheel (which has no scripts/) has it too.
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/compare_multi_gait.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.analysis.commands.compare_multi_gait import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
