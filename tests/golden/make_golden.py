"""Record the golden rollouts that tests/test_golden.py compares the env against, bit for bit.

    python tests/golden/make_golden.py            # rewrites tests/golden/rollouts.npz

Run it only when a change is *meant* to move the physics, observations or rewards, and say so in
the commit (``--rerecord GAIT ...`` re-records only those gaits' residual cases, as a re-tuned
mapping in cpg_env/configs/mapping.yaml needs): the point of the file is that refactors and new opt-in terms leave every bit alone.
Every gait, both action modes, with zero and with seeded random actions, 50 control steps.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from cpg_env.env import CPGQuadEnv
from cpg_env.gaits import gait_names

GOLDEN_FILE = Path(__file__).resolve().parent / "rollouts.npz"
N_STEPS = 50
CASES: tuple[tuple[str, str], ...] = (("residual", "zero"), ("residual", "random"), ("direct", "random"))


def record(gait: str, action_mode: str, actions: str) -> dict[str, np.ndarray]:
    """One rollout's observations, rewards and final physics state."""
    env = CPGQuadEnv(gait=gait, action_mode=action_mode, terminate_when_unhealthy=False)
    n = env.action_space.shape[0]
    rng = np.random.default_rng(123)
    drawn = rng.uniform(-1.0, 1.0, (N_STEPS, n)) if actions == "random" else np.zeros((N_STEPS, n))
    obs, _ = env.reset(seed=7)
    observations, rewards = [obs], []
    for action in drawn:
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return {
        "obs": np.array(observations),
        "reward": np.array(rewards),
        "qpos": env.data.qpos.copy(),
        "qvel": env.data.qvel.copy(),
    }


def record_all() -> dict[str, np.ndarray]:
    """Every case, keyed ``<gait>/<action_mode>/<actions>/<field>``."""
    out = {}
    for gait in gait_names():
        for action_mode, actions in CASES:
            for field, value in record(gait, action_mode, actions).items():
                out[f"{gait}/{action_mode}/{actions}/{field}"] = value
    return out


def rerecord(gaits: list[str]) -> dict[str, np.ndarray]:
    """The file with only ``gaits``' residual cases recorded again (a re-tuned mapping moves
    those; direct mode runs no generator, so its cases never depend on the mapping)."""
    out = dict(np.load(GOLDEN_FILE))
    for gait in gaits:
        for action_mode, actions in CASES:
            if action_mode == "residual":
                for field, value in record(gait, action_mode, actions).items():
                    out[f"{gait}/{action_mode}/{actions}/{field}"] = value
    return out


if __name__ == "__main__":
    # python tests/golden/make_golden.py --rerecord bound    # after re-tuning bound's mapping
    if sys.argv[1:2] == ["--rerecord"]:
        np.savez_compressed(GOLDEN_FILE, **rerecord(sys.argv[2:]))
    else:
        np.savez_compressed(GOLDEN_FILE, **record_all())
    print(f"wrote {GOLDEN_FILE}")
