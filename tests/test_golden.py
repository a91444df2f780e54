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


@pytest.mark.parametrize("gait", gait_names())
@pytest.mark.parametrize(("action_mode", "actions"), CASES)
def test_rollout_is_bit_identical_to_the_golden_one(gait, action_mode, actions):
    for field, value in record(gait, action_mode, actions).items():
        golden = GOLDEN[f"{gait}/{action_mode}/{actions}/{field}"]
        assert value.shape == golden.shape, field
        # bit for bit: the same float64 bits, not merely close
        assert value.tobytes() == golden.tobytes(), f"{gait} {action_mode} {actions}: {field} moved"
