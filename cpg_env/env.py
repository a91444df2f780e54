"""Where ``CPGQuadEnv`` lived before the env moved to :mod:`cpg_env.core.env`.

Kept so that what users saved still loads: a Gymnasium ``EnvSpec`` JSON holds the entry point
``cpg_env.env:CPGQuadEnv``, and a pickled env names its classes' module. This module *is*
``cpg_env.core.env`` under its old name, so every name of it resolves. New code imports
``cpg_env.core.env``.
"""

import sys

from cpg_env.core import env as _env

sys.modules[__name__] = _env
