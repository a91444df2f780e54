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
    # 1000 steps of 20 ms: the env's own default time_limit_s (20 s), so that both truncate at the
    # same step. For other episode lengths, pass max_episode_steps too, or use cpg_env.make(),
    # which matches it to time_limit_s / control_dt.
    # gym.make_vec(ENV_ID, num_envs=n) steps every robot in one MuJoCo call (cpg_env/vector_env.py)
    register(
        id=ENV_ID,
        entry_point="cpg_env.env:CPGQuadEnv",
        vector_entry_point="cpg_env.vector_env:CPGQuadVectorEnv",
        max_episode_steps=1000,
    )


def make(env_id: str = ENV_ID, **kwargs):
    """``gym.make(env_id, **kwargs)`` with ``max_episode_steps`` matched to the settings'
    ``time_limit_s`` and ``control_dt`` (unless given), so the TimeLimit and the env agree."""
    import gymnasium as gym

    from cpg_env.env_config import CPGQuadConfig

    if "max_episode_steps" not in kwargs:
        settings = {k: v for k, v in kwargs.items() if k in CPGQuadConfig.__dataclass_fields__}
        kwargs["max_episode_steps"] = CPGQuadConfig(**settings).max_episode_steps
    return gym.make(env_id, **kwargs)
