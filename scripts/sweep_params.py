"""Sweep the CPG's frequency, r0 or g: a checkout's shim for ``cpgquad sweep`` (:mod:`cpg_env.commands.sweep`).

    python scripts/sweep_params.py --help        # = cpgquad sweep --help

The command lives in the package, so that an installed wheel (which has no scripts/) has it too.
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/sweep_params.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cpg_env.commands.sweep import main, parse_args

__all__ = ["main", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
