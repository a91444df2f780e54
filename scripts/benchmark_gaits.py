"""Benchmark every gait: a checkout's shim for ``cpgquad benchmark`` (:mod:`cpg_env.commands.benchmark`).

    python scripts/benchmark_gaits.py --quick        # = cpgquad benchmark --quick
    python scripts/benchmark_gaits.py --full --transitions --pretrained --out results/full

``cpgquad benchmark --help`` lists the options.
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/benchmark_gaits.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cpg_env.commands.benchmark import main, merge_results, parse_args

__all__ = ["main", "merge_results", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
