"""Test setup: headless MuJoCo rendering, whatever a test module imports first; scripts as modules."""

import importlib.util
import os
import signal
import sys
from pathlib import Path
from types import ModuleType

import pytest

# MuJoCo picks its GL backend when first imported; EGL works headless (Mesa's software renderer).
os.environ.setdefault("MUJOCO_GL", "egl")

SCRIPTS_DIR = Path(__file__).resolve().parent.parent / "scripts"


def _load_script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"{name}_script", SCRIPTS_DIR / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    # registered first, as an import would: dataclasses look their module up while it runs
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def load_script():
    """``load_script("evaluate")``: a file of scripts/ imported as a module (scripts/ is no package)."""
    return _load_script


@pytest.fixture
def ctrl_c_raises():
    """SIGINT as an interactive Python has it (KeyboardInterrupt), whatever this process started
    with: a test run in the background (nohup, ``&``) starts with SIGINT ignored."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
