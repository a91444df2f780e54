"""Where ``ResidualMlpPolicy`` lived before it moved to :mod:`agents.policy`.

Kept so that rl-zoo3 models saved with ``policy: cpg_env.zoo.policy.ResidualMlpPolicy`` (their
model.zip names this module) still load. This module *is* ``agents.policy`` under its old name.
"""

import sys

from agents import policy as _policy

sys.modules[__name__] = _policy
