"""``python -m cpg_env``: the ``cpgquad`` command (:mod:`cpg_env.cli`)."""

import sys

from cpg_env.cli import main

sys.exit(main(prog="python -m cpg_env"))
