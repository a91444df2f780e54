"""Compare a residual-PPO run with the baselines: a checkout's shim for ``cpgquad evaluate``
(:mod:`agents.analysis.commands.evaluate`).

    python scripts/evaluate.py runs/<run> --first-seed 4000     # = cpgquad evaluate runs/<run> ...

``cpgquad evaluate --help`` lists the options.
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/evaluate.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.analysis.commands.evaluate import main, parse_args

__all__ = ["main", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
