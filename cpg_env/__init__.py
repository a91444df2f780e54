"""CPGQuad: a CPG-driven GhostDog-like quadruped for MuJoCo and Gymnasium.

Importing the package registers ``CPGQuad-v0``::

    import gymnasium as gym
    import cpg_env  # noqa: F401
    env = gym.make("CPGQuad-v0", gait="trot")
"""

import os

# MuJoCo picks its GL backend at import: default to headless EGL where there is no display.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from gymnasium.envs.registration import register, registry

ENV_ID = "CPGQuad-v0"

if ENV_ID not in registry:
    # No max_episode_steps: the env truncates itself after time_limit_s (20 s) of simulated time,
    # whatever control_dt is.
    register(id=ENV_ID, entry_point="cpg_env.env:CPGQuadEnv")
