"""The env against golden rollouts recorded before a change (tests/golden/make_golden.py), bit for bit."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from cpg_env.gaits import gait_names

_spec = importlib.util.spec_from_file_location(
    "make_golden", Path(__file__).parent / "golden" / "make_golden.py"
)
make_golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_golden)
CASES, record = make_golden.CASES, make_golden.record
GOLDEN = np.load(make_golden.GOLDEN_FILE)
DIRECT_RHYTHM_ROWS = np.arange(32, 46)
"""Rows the recording's direct-mode observations had and today's do not (see below)."""


@pytest.mark.parametrize("gait", gait_names())
@pytest.mark.parametrize(("action_mode", "actions"), CASES)
def test_rollout_is_bit_identical_to_the_golden_one(gait, action_mode, actions):
    for field, value in record(gait, action_mode, actions).items():
        golden = GOLDEN[f"{gait}/{action_mode}/{actions}/{field}"]
        if action_mode == "direct" and field == "obs":
            # Direct mode no longer builds a generator, so it lost the rhythm rows 32-45, which
            # the recording shows were frozen at their reset values; every other bit stays.
            rhythm = golden[:, DIRECT_RHYTHM_ROWS]
            assert np.all(rhythm == rhythm[0]), "the recorded rhythm rows were not frozen"
            golden = np.ascontiguousarray(np.delete(golden, DIRECT_RHYTHM_ROWS, axis=1))
        assert value.shape == golden.shape, field
        # bit for bit: the same float64 bits, not merely close
        assert value.tobytes() == golden.tobytes(), f"{gait} {action_mode} {actions}: {field} moved"
