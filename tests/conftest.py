"""Test setup: headless MuJoCo rendering, whatever a test module imports first."""

import os

# MuJoCo picks its GL backend when first imported; EGL works headless (Mesa's software renderer).
os.environ.setdefault("MUJOCO_GL", "egl")
