"""The env against golden rollouts recorded before a change (tests/golden/make_golden.py).

On the machine that recorded them (same CPU, same numpy, scipy and MuJoCo) the rollouts must be
the same bits. On any other, MuJoCo's and numpy's kernels may add in another order, which moves a
50-step rollout by about 1e-12 relative (measured on an AMD EPYC against the recording machine:
rewards 1.1e-11, qpos 5.4e-12, qvel 3.4e-12, the float32 observation by one ulp), so there the
test allows 1e-9 relative to each field's scale: reordering cannot reach it, and a real change
(a physical constant moved by 1e-6, below) goes far past it.
"""

import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cpg_env.core.gaits import gait_names

_spec = importlib.util.spec_from_file_location(
    "make_golden", Path(__file__).parent / "golden" / "make_golden.py"
)
make_golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_golden)
CASES, record = make_golden.CASES, make_golden.record
GOLDEN, RECORDED_ON = make_golden.load_golden()
SAME_MACHINE = make_golden.machine_fingerprint() == RECORDED_ON
"""Whether this machine and its libraries are the recording's: then the bits must be equal."""
DIRECT_RHYTHM_ROWS = np.arange(32, 46)
"""Rows the recording's direct-mode observations had and today's do not (see below)."""
RTOL = 1e-9
"""Allowed difference, relative to the field's largest magnitude, on another machine."""
OBS_ULPS = 2
"""float32 observations: a float64 that moved by 1e-12 can round to the neighbouring float32."""


def mismatch(field: str, value: np.ndarray, golden: np.ndarray, exact: bool) -> str | None:
    """What is wrong with ``value`` against ``golden`` (None when it passes): with ``exact``, any
    bit; otherwise more than RTOL of the field's scale (plus OBS_ULPS float32 ulps for ``obs``)."""
    if value.shape != golden.shape:
        return f"{field}: shape {value.shape}, recorded {golden.shape}"
    if exact:
        return None if value.tobytes() == golden.tobytes() else f"{field}: not the recorded bits"
    error = np.abs(value.astype(np.float64) - golden.astype(np.float64))
    allowed = RTOL * np.max(np.abs(golden), initial=0.0)
    if field == "obs":
        allowed = allowed + OBS_ULPS * np.spacing(np.abs(golden).astype(np.float32)).astype(np.float64)
    if np.all(error <= allowed):
        return None
    worst = np.unravel_index(np.argmax(error - allowed), error.shape)
    return f"{field}: off by {error[worst]:.3g} at {tuple(int(i) for i in worst)}, allowed {np.broadcast_to(allowed, error.shape)[worst]:.3g}"


def recorded(gait: str, action_mode: str, actions: str, field: str) -> np.ndarray:
    """The recording of one field, as today's env lays it out."""
    golden = GOLDEN[f"{gait}/{action_mode}/{actions}/{field}"]
    if action_mode == "direct" and field == "obs" and golden.shape[1] == 36 + len(DIRECT_RHYTHM_ROWS):
        # Direct mode no longer builds a generator, so it lost the rhythm rows 32-45, which
        # the recording shows were frozen at their reset values; every other bit stays.
        rhythm = golden[:, DIRECT_RHYTHM_ROWS]
        assert np.all(rhythm == rhythm[0]), "the recorded rhythm rows were not frozen"
        golden = np.ascontiguousarray(np.delete(golden, DIRECT_RHYTHM_ROWS, axis=1))
    return golden


def problems(
    rollout: dict[str, np.ndarray], case: tuple[str, str, str], golden=recorded, exact=False
) -> list[str]:
    """Every field of ``rollout`` that does not match the recording of ``case``."""
    found = (mismatch(field, value, golden(*case, field), exact) for field, value in rollout.items())
    return [p for p in found if p is not None]


@pytest.mark.parametrize("gait", gait_names())
@pytest.mark.parametrize(("action_mode", "actions"), CASES)
def test_rollout_matches_the_golden_one(gait, action_mode, actions):
    case = (gait, action_mode, actions)
    found = problems(record(*case), case, exact=SAME_MACHINE)
    where = (
        "bit for bit (this is the recording machine)"
        if SAME_MACHINE
        else f"to {RTOL:g} of each field's scale"
    )
    assert not found, f"{gait} {action_mode} {actions} moved, checked {where}: {found}"


def _scaled(factor: float):
    """A recording whose every float is multiplied by ``factor``."""
    return lambda *case: recorded(*case) * np.asarray(factor, dtype=recorded(*case).dtype)


@pytest.mark.parametrize(("action_mode", "actions"), [("residual", "random"), ("direct", "random")])
def test_the_tolerance_passes_reordering_and_catches_a_real_change(action_mode, actions):
    case = ("trot", action_mode, actions)
    rollout = record(*case)
    # a recording that moved by 1e-12 relative (what another CPU gives) still passes ...
    assert not problems(rollout, case, golden=_scaled(1.0 + 1e-12))
    # ... one that moved by 1e-6 relative does not, in every float64 field ...
    failed = {p.split(":")[0] for p in problems(rollout, case, golden=_scaled(1.0 + 1e-6))}
    assert {"reward", "qpos", "qvel"} <= failed

    # ... and neither does the physics with one constant moved by 1e-6: the torso 1e-6 heavier
    def heavier_torso(model):
        model.body_mass[1] *= 1.0 + 1e-6

    failed = {p.split(":")[0] for p in problems(record(*case, change_model=heavier_torso), case)}
    assert {"reward", "qpos", "qvel"} <= failed


def test_exact_mode_refuses_one_ulp():
    golden = recorded("pace", "residual", "zero", "qpos")
    assert mismatch("qpos", golden.copy(), golden, exact=True) is None
    moved = golden.copy()
    moved[3] = np.nextafter(moved[3], np.inf)
    assert mismatch("qpos", moved, golden, exact=True) == "qpos: not the recorded bits"
    assert mismatch("qpos", moved, golden, exact=False) is None


def test_the_same_seed_gives_the_same_bits_in_another_process():
    case = ("bound", "residual", "random")
    here = record(*case)
    code = textwrap.dedent(
        f"""
        import importlib.util, sys
        spec = importlib.util.spec_from_file_location("make_golden", {str(make_golden.__file__)!r})
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        for field, value in module.record(*{case!r}).items():
            sys.stdout.write(field + " " + value.tobytes().hex() + "\\n")
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120,
        env=os.environ | {"MUJOCO_GL": "egl"}, cwd=Path(__file__).resolve().parents[1],
    ).stdout  # fmt: skip
    there = dict(line.split(" ") for line in out.splitlines())
    assert set(there) == set(here)
    for field, value in here.items():
        assert bytes.fromhex(there[field]) == value.tobytes(), f"{field} differs between two processes"


def test_the_fingerprint_names_the_cpu_and_the_numeric_libraries():
    fingerprint = make_golden.machine_fingerprint()
    assert {"cpu", "machine", "python", "numpy", "scipy", "mujoco"} <= set(fingerprint)
    assert fingerprint == make_golden.machine_fingerprint()  # stable within a process
    if Path("/proc/cpuinfo").exists():
        assert len(fingerprint["cpu"]["flags_sha256"]) == 16
