"""Train residual (or direct) PPO on CPGQuad-v0: a checkout's shim for :mod:`agents.train`.

    python scripts/train.py --gait trot        # = python -m agents.train --gait trot (cpgquad-train)

The command line, the config resolution and training live in agents/train.py, so that an installed
wheel (which has no scripts/) trains the same way; ``python -m agents.train --help`` lists the options.
"""

from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    # `python scripts/train.py` from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.train import main, overrides_from, parse_args

__all__ = ["main", "overrides_from", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
