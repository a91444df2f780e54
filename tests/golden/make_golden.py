"""Record the golden rollouts that tests/test_golden.py compares the env against.

    python tests/golden/make_golden.py            # rewrites tests/golden/rollouts.npz

Run it only when a change is *meant* to move the physics, observations or rewards, and say so in
the commit (``--rerecord GAIT ...`` re-records only those gaits' residual cases, as a re-tuned
mapping in cpg_env/configs/mapping.yaml needs): the point of the file is that refactors and new
opt-in terms leave every bit alone. Every gait, both action modes, with zero and with seeded random
actions, 50 control steps.

The file also holds the fingerprint of the machine that recorded it (CPU, its instruction-set
flags, Python, numpy, scipy, MuJoCo): on a machine with the same fingerprint the test demands the
same bits; on any other it allows what floating-point reordering gives (MuJoCo's and numpy's
kernels pick other instructions on other CPUs, which moves a rollout by about 1e-12 relative).
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import scipy

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.gaits import gait_names

GOLDEN_FILE = Path(__file__).resolve().parent / "rollouts.npz"
FINGERPRINT_KEY = "__fingerprint__"
N_STEPS = 50
CASES: tuple[tuple[str, str], ...] = (("residual", "zero"), ("residual", "random"), ("direct", "random"))


def _cpu() -> dict[str, str]:
    """The CPU as /proc/cpuinfo names it, with a digest of its instruction-set flags (two CPUs of
    one model name can differ in AVX-512, which changes the kernels MuJoCo and numpy run)."""
    fields: dict[str, str] = {}
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return {"processor": platform.processor()}
    for line in text.split("\n\n", 1)[0].splitlines():
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    flags = " ".join(sorted(fields.get("flags", fields.get("Features", "")).split()))
    cpu = {
        key: fields[key]
        for key in ("vendor_id", "model name", "cpu family", "model", "stepping")
        if key in fields
    }
    cpu["flags_sha256"] = hashlib.sha256(flags.encode()).hexdigest()[:16]
    return cpu


def machine_fingerprint() -> dict[str, object]:
    """What decides the exact bits of a rollout: the CPU and the numeric libraries' versions."""
    return {
        "cpu": _cpu(),
        "machine": platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "mujoco": mujoco.__version__,
    }


def record(
    gait: str, action_mode: str, actions: str, change_model: Callable[[mujoco.MjModel], None] | None = None
) -> dict[str, np.ndarray]:
    """One rollout's observations, rewards and final physics state; ``change_model`` may edit the
    model first (the tests use it to show that a real change is caught)."""
    env = CPGQuadEnv(gait=gait, action_mode=action_mode, terminate_when_unhealthy=False)
    if change_model is not None:
        change_model(env.model)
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
    out, fingerprint = load_golden()
    if fingerprint != machine_fingerprint():
        # the cases left alone would carry another machine's bits under this machine's fingerprint
        raise SystemExit(
            f"{GOLDEN_FILE} was recorded on another machine or library versions ({fingerprint}); "
            "re-record every case here instead: python tests/golden/make_golden.py"
        )
    for gait in gaits:
        for action_mode, actions in CASES:
            if action_mode == "residual":
                for field, value in record(gait, action_mode, actions).items():
                    out[f"{gait}/{action_mode}/{actions}/{field}"] = value
    return out


def load_golden(path: Path = GOLDEN_FILE) -> tuple[dict[str, np.ndarray], dict[str, object] | None]:
    """The recorded arrays, and the fingerprint of the machine that recorded them (None in a file
    recorded before fingerprints were kept)."""
    with np.load(path) as data:
        arrays = {key: data[key] for key in data.files if key != FINGERPRINT_KEY}
        fingerprint = json.loads(str(data[FINGERPRINT_KEY])) if FINGERPRINT_KEY in data.files else None
    return arrays, fingerprint


def save_golden(arrays: dict[str, np.ndarray], path: Path = GOLDEN_FILE) -> None:
    """Write the arrays with this machine's fingerprint."""
    np.savez_compressed(path, **arrays, **{FINGERPRINT_KEY: np.array(json.dumps(machine_fingerprint()))})


if __name__ == "__main__":
    # python tests/golden/make_golden.py --rerecord bound    # after re-tuning bound's mapping
    if sys.argv[1:2] == ["--rerecord"]:
        save_golden(rerecord(sys.argv[2:]))
    else:
        save_golden(record_all())
    print(f"wrote {GOLDEN_FILE}")
