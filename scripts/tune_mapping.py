"""Tune the hip mapping: a checkout's shim for ``cpgquad tune`` (:mod:`cpg_env.commands.tune`).

    python scripts/tune_mapping.py --help        # = cpgquad tune --help

The command lives in the package, so that an installed wheel (which has no scripts/) has it too.
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/tune_mapping.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cpg_env.commands.tune import main, parse_args

__all__ = ["main", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
