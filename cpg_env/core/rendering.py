"""CPGQuad-v0's frames: the camera they are taken from, checked when the env is made, and MuJoCo's
offscreen renderer, made at the first frame, as Gymnasium's MuJoCo envs make theirs."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

OFFSCREEN_MODES: tuple[str, ...] = ("rgb_array", "depth_array", "rgbd_tuple")
"""The render modes that return frames: RGB, depth in metres, and both as an ``(rgb, depth)`` tuple."""
DEFAULT_CAMERA = "track"
"""The MJCF's camera that follows the torso."""
CAMERA_CONFIG_KEYS: tuple[str, ...] = ("distance", "azimuth", "elevation", "lookat", "trackbodyid", "type")
"""What a ``default_camera_config`` may set on the free camera (``mujoco.MjvCamera``'s fields)."""
_FREE, _TRACKING = int(mujoco.mjtCamera.mjCAMERA_FREE), int(mujoco.mjtCamera.mjCAMERA_TRACKING)

_gl_pid: int | None = None
"""The process that made this module's first GL context; a forked child inherits the value."""


def resolve_camera(
    model: mujoco.MjModel,
    camera_name: str | None,
    camera_id: int | None,
    camera_config: Mapping[str, Any],
) -> tuple[str | None, int]:
    """The name and id of the camera frames come from: the named or numbered one; with neither,
    the free camera (-1) if ``camera_config`` places it or the model lacks the tracking camera,
    else the tracking camera."""
    cameras = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    if camera_name is not None and camera_id is not None:
        raise ValueError(f"give camera_name or camera_id, not both (got {camera_name!r} and {camera_id!r})")
    if camera_id is not None:
        if not (_is_int(camera_id) and -1 <= camera_id < model.ncam):
            raise ValueError(
                f"camera_id must be -1 (free camera) or in 0..{model.ncam - 1}, got {camera_id!r}"
            )
        camera_id = int(camera_id)
        name = cameras[camera_id] if camera_id >= 0 else None
    elif camera_name is not None:
        if camera_name not in cameras:
            raise ValueError(f"camera_name {camera_name!r} is not in the model; its cameras are {cameras}")
        name, camera_id = camera_name, cameras.index(camera_name)
    elif camera_config or DEFAULT_CAMERA not in cameras:
        # as Gymnasium's MujocoRenderer: a config given without a camera places the free camera
        # (a fixed MJCF camera would ignore it), and so does a model without the tracking camera
        return None, -1
    else:
        name, camera_id = DEFAULT_CAMERA, cameras.index(DEFAULT_CAMERA)
    if camera_config and camera_id >= 0:
        raise ValueError(
            f"default_camera_config {dict(camera_config)!r} places the free camera, but camera "
            f"{name!r} (id {camera_id}) is fixed in the MJCF and would ignore it: leave camera_name and "
            "camera_id out (or give camera_id=-1) to use the config, or drop the config"
        )
    return name, camera_id


def free_camera(model: mujoco.MjModel, camera_config: Mapping[str, Any]) -> mujoco.MjvCamera:
    """MuJoCo's default free camera for ``model`` with ``camera_config`` applied, each value checked.

    The default is ``mjv_defaultFreeCamera``'s (the model's centre from 1.5 extents, the MJCF's
    azimuth and elevation), which does not depend on the state (Gymnasium's looks at the median
    geom as it is at the first frame, from one extent). A ``trackbodyid`` makes it follow that body (``type`` mjCAMERA_TRACKING) unless ``type`` is
    given; MuJoCo aborts the process on a tracking camera without a valid body, so that is refused.
    """
    unknown = sorted(set(camera_config) - set(CAMERA_CONFIG_KEYS))
    if unknown:
        raise ValueError(
            f"default_camera_config: unknown keys {unknown}; valid keys are {list(CAMERA_CONFIG_KEYS)}"
        )
    camera = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, camera)
    for key in ("distance", "azimuth", "elevation"):
        if key in camera_config:
            value = camera_config[key]
            if not (_is_number(value) and math.isfinite(value) and (key != "distance" or value > 0)):
                kind = "a finite number > 0" if key == "distance" else "a finite number of degrees"
                raise ValueError(f"default_camera_config[{key!r}] must be {kind}, got {value!r}")
            setattr(camera, key, float(value))
    if "lookat" in camera_config:
        lookat = camera_config["lookat"]
        try:
            point = np.asarray(lookat, dtype=float)
        except (TypeError, ValueError):
            point = None
        if point is None or point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ValueError(
                f"default_camera_config['lookat'] must be 3 finite numbers (x, y, z), got {lookat!r}"
            )
        camera.lookat[:] = point
    body = camera_config.get("trackbodyid", -1)
    if not (_is_int(body) and -1 <= body < model.nbody):
        raise ValueError(
            f"default_camera_config['trackbodyid'] must be a body id in 0..{model.nbody - 1} (or -1: none), "
            f"got {body!r}"
        )
    kind = camera_config.get("type", _TRACKING if body >= 0 else _FREE)
    if not ((_is_int(kind) or isinstance(kind, mujoco.mjtCamera)) and int(kind) in (_FREE, _TRACKING)):
        raise ValueError(
            f"default_camera_config['type'] must be mujoco.mjtCamera.mjCAMERA_FREE ({_FREE}) or "
            f"mjCAMERA_TRACKING ({_TRACKING}), got {kind!r}; a fixed MJCF camera is camera_name or camera_id"
        )
    if int(kind) == _TRACKING and body < 0:
        raise ValueError(
            "default_camera_config: a tracking camera (type mjCAMERA_TRACKING) needs a trackbodyid"
        )
    if int(kind) == _FREE and body >= 0:
        raise ValueError(
            f"default_camera_config: a free camera (type mjCAMERA_FREE) follows no body, but trackbodyid is "
            f"{body!r}; leave type out (or give mjCAMERA_TRACKING) to follow it"
        )
    camera.type, camera.trackbodyid = int(kind), int(body)
    return camera


class OffscreenFrames:
    """The env's frames, from one camera: MuJoCo's renderer is made at the first frame, not with
    the env, because a GL context made before a fork leaves the forked child unable to make its
    own (Mesa's EGL hangs there), and Gymnasium's async vector env makes one env in the parent
    before it forks its workers. The renderer is not pickled; an unpickled copy makes its own."""

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int,
        height: int,
        camera_id: int,
        camera_config: Mapping[str, Any],
    ) -> None:
        for name, value in (("width", width), ("height", height)):
            if not (_is_int(value) and value >= 1):
                raise ValueError(f"{name} must be a whole number of pixels >= 1, got {value!r}")
        self.model, self.width, self.height = model, int(width), int(height)
        self.camera_id, self.camera_config = camera_id, dict(camera_config)
        # MjrContext sizes its offscreen buffer from the model's, 640 x 480 in ghostdog.xml: grow
        # it to the frame (never shrink it), as Gymnasium's MuJoCo envs do; it is not physics
        visual = model.vis.global_
        visual.offwidth, visual.offheight = (
            max(visual.offwidth, self.width),
            max(visual.offheight, self.height),
        )
        self._camera: mujoco.MjvCamera | int = (
            free_camera(model, self.camera_config) if camera_id == -1 else camera_id
        )
        self._renderer: mujoco.Renderer | None = None
        self._pid: int | None = None
        """The process the renderer was made in."""

    @property
    def renderer(self) -> mujoco.Renderer:
        """MuJoCo's renderer, made now if this process has none yet."""
        if self._renderer is None or self._pid != os.getpid():
            # one inherited through a fork is the parent's: it is left alone, not closed from here
            self._renderer, self._pid = self._make_renderer(), os.getpid()
        return self._renderer

    def render(self, data: mujoco.MjData, mode: str) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """A frame of ``data`` in ``mode``: (height, width, 3) uint8 RGB, (height, width) float32
        depth in metres, or both, from the same scene."""
        renderer = self.renderer
        renderer.update_scene(data, camera=self._camera)
        if mode == "rgb_array":
            return renderer.render()
        if mode == "depth_array":
            return self._depth(renderer)
        if mode == "rgbd_tuple":
            return renderer.render(), self._depth(renderer)
        raise ValueError(f"render mode must be one of {OFFSCREEN_MODES}, got {mode!r}")

    def upload_heightfield(self, hfield_id: int) -> None:
        """Send heightfield ``hfield_id``'s data, changed in the model, to the renderer's GL copy
        (a renderer not made yet copies the model as it is when it is made)."""
        if self._renderer is None or self._pid != os.getpid():
            return
        # mujoco.Renderer has no public hook for this: its context is the one it renders with
        if self._renderer._gl_context is not None:
            self._renderer._gl_context.make_current()
        mujoco.mjr_uploadHField(self.model, self._renderer._mjr_context, hfield_id)

    @staticmethod
    def _depth(renderer: mujoco.Renderer) -> np.ndarray:
        # depth is a second pass: MuJoCo's depth render colours geoms by id, so RGB and depth
        # cannot share one
        renderer.enable_depth_rendering()
        try:
            return renderer.render()
        finally:
            renderer.disable_depth_rendering()

    def _make_renderer(self) -> mujoco.Renderer:
        global _gl_pid
        if _gl_pid is not None and _gl_pid != os.getpid():
            gym.logger.warn(
                f"this process was forked from process {_gl_pid} after that one had made a GL context; "
                "MuJoCo's EGL (Mesa) hangs when a forked child makes its own. Start workers with "
                "the 'spawn' or 'forkserver' context (gym.make_vec(..., vectorization_mode='async', "
                "vector_kwargs={'context': 'spawn'})), or render nothing before forking"
            )
        try:
            renderer = mujoco.Renderer(self.model, self.height, self.width)
        except mujoco.FatalError as error:
            if "framebuffer" not in str(error):
                raise _no_gl_context(error) from error
            raise RuntimeError(
                f"MuJoCo could not make a {self.width} x {self.height} offscreen framebuffer ({error}): "
                "the frame is most likely larger than this machine's OpenGL renders offscreen; ask for "
                "a smaller width or height"
            ) from error
        except Exception as error:  # the GL backends raise their own types (EGL, PyOpenGL)
            raise _no_gl_context(error) from error
        if _gl_pid is None:
            _gl_pid = os.getpid()
        return renderer

    def close(self) -> None:
        """Release the renderer's GL context (a later frame makes a new one)."""
        if self._renderer is not None and self._pid == os.getpid():
            self._renderer.close()
        self._renderer = self._pid = None

    def __getstate__(self) -> dict[str, Any]:
        # GL contexts and MjvCameras cannot be pickled: the copy rebuilds both
        state = self.__dict__.copy()
        state["_renderer"] = state["_pid"] = None
        del state["_camera"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._camera = free_camera(self.model, self.camera_config) if self.camera_id == -1 else self.camera_id


def _no_gl_context(error: Exception) -> RuntimeError:
    return RuntimeError(
        f"MuJoCo could not create a GL context for rendering ({error}). MuJoCo picks its GL "
        "backend when it is first imported: on a headless machine set MUJOCO_GL=egl before "
        "importing mujoco (importing cpg_env first does this)"
    )


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


__all__ = [
    "CAMERA_CONFIG_KEYS",
    "DEFAULT_CAMERA",
    "OFFSCREEN_MODES",
    "OffscreenFrames",
    "free_camera",
    "resolve_camera",
]
