"""A checkout's shim for ``cpgquad analyze-residual`` (:mod:`agents.analysis.commands.analyze_residual`).

    python scripts/analyze_residual.py --help        # = cpgquad analyze-residual --help

The command lives in the package, so that an installed wheel (which has no scripts/) has it too.
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/analyze_residual.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.analysis.commands.analyze_residual import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
