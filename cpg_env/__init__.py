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

from cpg_env.cli import version as _version

__version__ = _version()
"""The installed cpgquad version (in a checkout that is not installed, its pyproject.toml's)."""

ENV_ID = "CPGQuad-v0"
ENTRY_POINT = "cpg_env.core.env:CPGQuadEnv"
VECTOR_ENTRY_POINT = "cpg_env.core.vector_env:CPGQuadVectorEnv"
LEGACY_ENTRY_POINTS = ("cpg_env.env:CPGQuadEnv",)
"""Where the env was registered before the package's layout changed (specs saved then hold it)."""

if ENV_ID not in registry:
    # 1000 steps of 20 ms: the env's own default time_limit_s (20 s), so that both truncate at the
    # same step. For other episode lengths, pass max_episode_steps too, or use cpg_env.make(),
    # which matches it to time_limit_s / control_dt.
    # gym.make_vec(ENV_ID, num_envs=n) steps every robot in one MuJoCo call (cpg_env/core/vector_env.py)
    register(
        id=ENV_ID,
        entry_point=ENTRY_POINT,
        vector_entry_point=VECTOR_ENTRY_POINT,
        max_episode_steps=1000,
    )


def registered_ids() -> tuple[str, ...]:
    """The Gymnasium ids that make a :class:`cpg_env.core.env.CPGQuadEnv`: ``CPGQuad-v0``, any id a
    user registered with the same entry point, and each as ``cpg_env:<id>`` (which gym.make
    also takes)."""
    from cpg_env.core.env import CPGQuadEnv

    ids = [
        env_id
        for env_id, spec in registry.items()
        if spec.entry_point in (ENTRY_POINT, *LEGACY_ENTRY_POINTS) or spec.entry_point is CPGQuadEnv
    ]
    return (*ids, *(f"cpg_env:{env_id}" for env_id in ids))


def make(env_id: str = ENV_ID, **kwargs):
    """``gym.make(env_id, **kwargs)`` with ``max_episode_steps`` matched to the settings'
    ``time_limit_s`` and ``control_dt`` or ``frame_skip`` (unless given), so the TimeLimit and the
    env agree."""
    import gymnasium as gym

    from cpg_env.core.env import frame_skip_control_dt
    from cpg_env.core.env_config import CPGQuadConfig
    from cpg_env.core.robot import load_model

    if "max_episode_steps" not in kwargs:
        settings = {k: v for k, v in kwargs.items() if k in CPGQuadConfig.__dataclass_fields__}
        if kwargs.get("frame_skip") is not None:  # a control_dt in physics steps of the MJCF's timestep
            timestep = load_model(CPGQuadConfig(**settings).xml_file).opt.timestep
            settings["control_dt"] = frame_skip_control_dt(
                kwargs["frame_skip"], timestep, settings.get("control_dt")
            )
        kwargs["max_episode_steps"] = CPGQuadConfig(**settings).max_episode_steps
    return gym.make(env_id, **kwargs)
