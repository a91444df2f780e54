"""What code written for Gymnasium's MuJoCo envs reaches for, with the same meaning, in one piece.

:class:`MujocoConventions` is the part of :class:`cpg_env.core.env.CPGQuadEnv` that is not the task
or the hip drive: ``dt``, ``frame_skip``, ``init_qpos``/``init_qvel``, ``state_vector()``,
``set_state()``, the render modes, cameras, frames and viewer, ``close`` and pickling.
"""

from __future__ import annotations

import math
import operator
import os
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from cpg_env.core.checks import real_array
from cpg_env.core.env_config import check_choice
from cpg_env.core.observation import OBSERVATION_SLICES
from cpg_env.core.rendering import OFFSCREEN_MODES, OffscreenFrames, resolve_camera

HAS_DISPLAY = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
RENDER_MODES: tuple[str, ...] = OFFSCREEN_MODES + (("human",) if HAS_DISPLAY else ())
"""The render modes this machine can serve: ``human`` needs a display, so a headless machine does
not advertise it (then Gymnasium's ``check_env`` checks every advertised mode, headless too)."""


_divergence_counts = operator.itemgetter(
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
)


class DivergenceWatch:
    """MuJoCo silently resets a diverged state (bad qpos, qvel or qacc) and counts a warning: this
    tells whether one was counted since :meth:`mark`."""

    def __init__(self, data: mujoco.MjData) -> None:
        self._data = data
        self.mark()

    def _count(self) -> int:
        return sum(_divergence_counts(self._data.warning.number.tolist()))

    def mark(self) -> None:
        """Count from now."""
        self._at_mark = self._count()

    def diverged(self) -> bool:
        """Whether MuJoCo reset a diverged state since the last :meth:`mark`."""
        return self._count() > self._at_mark

    def step_diverged(self, robot: Any) -> bool:
        """Whether the last step of ``robot`` (a :class:`GhostDog`) left a non-finite or diverged state.

        MuJoCo checks qpos, qvel and qacc at every step (NaN, inf or > 1e10) and warns when it
        resets a bad state, so a step that raised no warning left a finite state: only after a
        warning are the state and the counters read (a measured 0.015 of bench_env's ratio).
        """
        return robot.last_step_warned and (not robot.state_is_finite() or self.diverged())


def frame_skip_control_dt(frame_skip: object, timestep: float, control_dt: float | None = None) -> float:
    """The ``control_dt`` of ``frame_skip`` physics steps of ``timestep`` s (Gymnasium's MuJoCo
    keyword), or a ValueError if it is no whole number >= 1 or disagrees with a ``control_dt`` also given."""
    if not (
        isinstance(frame_skip, int | np.integer) and not isinstance(frame_skip, bool) and frame_skip >= 1
    ):
        raise ValueError(f"frame_skip must be a whole number of physics steps >= 1, got {frame_skip!r}")
    seconds = int(frame_skip) * timestep
    if control_dt is not None and not math.isclose(float(control_dt), seconds, rel_tol=1e-9):
        raise ValueError(
            f"frame_skip={frame_skip!r} is a control_dt of {seconds!r} s (physics timestep {timestep!r} s), "
            f"but control_dt={control_dt!r} was also given; give one of them"
        )
    return seconds


def physics_steps(control_dt: float, timestep: float) -> int:
    """How many physics steps of ``timestep`` make one ``control_dt``, or a ValueError if none do."""
    n = round(control_dt / timestep)
    if n < 1 or not math.isclose(n * timestep, control_dt, rel_tol=1e-6):
        raise ValueError(
            f"control_dt={control_dt!r} must be a whole multiple of the physics timestep {timestep}"
        )
    return n


def check_render_mode(render_mode: str | None) -> None:
    """A ValueError naming the modes this machine serves, unless ``render_mode`` is one (or None)."""
    if render_mode is None:
        return
    if render_mode == "human" and not HAS_DISPLAY:
        raise ValueError(
            f"render_mode='human' needs a display (DISPLAY is not set); on this machine use one of {RENDER_MODES}"
        )
    check_choice("render_mode", render_mode, RENDER_MODES)


class MujocoConventions:
    """Gymnasium's MuJoCo conventions for an env with ``model``, ``data`` and ``config.control_dt``.

    The env does not subclass ``gymnasium.envs.mujoco.MujocoEnv``; it provides what code written
    for those envs reaches for, with the same meaning: ``dt`` (= ``control_dt``), ``frame_skip``
    (physics steps per ``step``), ``init_qpos``/``init_qvel`` (the stand keyframe, before reset
    noise), ``state_vector()``, ``set_state(qpos, qvel)``, ``camera_name``/``camera_id``/
    ``default_camera_config``, the ``frame_skip`` keyword, the ``rgb_array``, ``depth_array`` and
    ``rgbd_tuple`` modes (depth in metres, as ``mujoco.Renderer`` gives it), and a
    ``metadata["render_fps"]`` of ``1 / dt``. Why not the base class: it owns the step
    (``do_simulation`` runs ``mj_step`` in a Python loop) and builds its renderer its own way,
    while this env runs each control step's substeps in C through ``mujoco.rollout`` with the CPG
    sampled between them (the hot loop; see scripts/bench_env.py), and its observation, reward and
    episode end are composed from named parts (:class:`cpg_env.core.robot.GhostDog`, the generator, the
    mapping). ``CPGQuad-v0`` is registered with ``max_episode_steps=1000``, the default
    ``time_limit_s`` at the default ``control_dt``; :func:`cpg_env.make` matches the count to
    other settings.

    Rendering is as in Gymnasium's MuJoCo envs (:mod:`cpg_env.core.rendering`): frames of any size the
    machine's OpenGL renders (the MJCF's 640 x 480 offscreen buffer is grown to fit). The camera is
    the one named by ``camera_name`` or ``camera_id`` (-1: the free camera), else the free camera
    placed by ``default_camera_config`` if one is given, else the MJCF's tracking camera (the free
    camera in an MJCF without it); a config beside a fixed MJCF camera, which would ignore it, is
    an error. A bad camera or camera setting is an error here; the GL context is made at the first
    ``render()`` (a missing one is an error there), because one made before a fork leaves the
    forked child hanging, and Gymnasium's async vector env makes an env in the parent before it
    forks. ``frame_skip`` (physics steps per ``step``, Gymnasium's MuJoCo keyword) sets
    ``control_dt`` to ``frame_skip`` times the MJCF's timestep (2 ms), as a keyword changes a
    ``config``'s field; a ``control_dt`` keyword beside it that disagrees is an error.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    config: Any
    action_space: Any
    _parts: tuple[tuple[str, int], ...]
    _n_rows: int

    def _init_mujoco(
        self,
        render_mode: str | None,
        width: int,
        height: int,
        camera_name: str | None,
        camera_id: int | None,
        default_camera_config: Mapping[str, Any] | None,
    ) -> None:
        """Check the cameras and set up frames, ``frame_skip`` and ``metadata`` (no GL context yet)."""
        self._frame_skip = physics_steps(self.config.control_dt, self.model.opt.timestep)
        self.render_mode = render_mode
        if default_camera_config is not None and not isinstance(default_camera_config, Mapping):
            raise ValueError(
                f"default_camera_config must be a mapping such as {{'distance': 3.0}} or None, "
                f"got {default_camera_config!r}"
            )
        self.default_camera_config = dict(default_camera_config or {})
        """Free-camera settings (``distance``, ``azimuth``, ``elevation``, ``lookat``,
        ``trackbodyid``, ``type``), as in Gymnasium's MuJoCo envs: they place the free camera,
        which frames come from when no camera is named (or ``camera_id`` is -1)."""
        self.camera_name, self.camera_id = resolve_camera(
            self.model, camera_name, camera_id, self.default_camera_config
        )
        # the camera is checked now, the GL context made at the first frame (fork-safe)
        self._frames = OffscreenFrames(self.model, width, height, self.camera_id, self.default_camera_config)
        self.width, self.height = self._frames.width, self._frames.height
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.dt)}
        self._viewer = None

    @property
    def dt(self) -> float:
        """Seconds per ``step``: ``frame_skip`` physics steps (Gymnasium's MuJoCo ``dt``)."""
        return self.config.control_dt

    @property
    def frame_skip(self) -> int:
        """Physics steps per control step (Gymnasium's MuJoCo name for it)."""
        return self._frame_skip

    @property
    def observation_structure(self) -> dict[str, int]:
        """Each part of the observation and its size, in order, as Gymnasium's MuJoCo envs
        publish it (``previous_action`` is 8 in residual mode, 4 in direct)."""
        return dict(self._parts) | {"previous_action": self.action_space.shape[0]}

    @property
    def observation_slices(self) -> dict[str, slice]:
        """Each part of the observation as a slice into it (``obs[env.observation_slices["foot_contacts"]]``)."""
        slices = {name: OBSERVATION_SLICES[name] for name, _ in self._parts}  # the body's come first
        return slices | {"previous_action": slice(self._n_rows, self._n_rows + self.action_space.shape[0])}

    def state_vector(self) -> np.ndarray:
        """qpos and qvel, concatenated, as in Gymnasium's MuJoCo envs."""
        return np.concatenate([self.data.qpos.flat, self.data.qvel.flat])

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Set the physics' qpos and qvel and recompute what follows from them (``mj_forward``), as
        Gymnasium's MuJoCo envs do; the generator and the episode clock are left alone."""
        qpos, qvel = real_array("qpos", qpos), real_array("qvel", qvel)
        if qpos.shape != (self.model.nq,) or qvel.shape != (self.model.nv,):
            raise ValueError(
                f"set_state needs qpos of shape ({self.model.nq},) and qvel of shape ({self.model.nv},), "
                f"got {qpos.shape} and {qvel.shape}"
            )
        if not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))):
            raise ValueError("set_state needs finite qpos and qvel")
        self.data.qpos[:], self.data.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.model, self.data)

    def render(self):
        """``rgb_array``: an (height, width, 3) uint8 frame from the camera (the tracking one by
        default); ``depth_array``: an (height, width) float32 depth image in metres;
        ``rgbd_tuple``: both, as ``(rgb, depth)``. The first frame makes the GL context."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            return self._render_human()
        return self._frames.render(self.data, self.render_mode)

    def _render_human(self) -> None:
        if self._viewer is None:
            if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
                raise RuntimeError(
                    "render_mode='human' needs a display (DISPLAY is not set); use render_mode='rgb_array' "
                    "on headless machines"
                )
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
        self._viewer.sync()

    def close(self) -> None:
        """Release the renderer and viewer."""
        self._frames.close()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def __getstate__(self):
        # the viewer holds a GL context, which cannot be pickled (the frames drop their own)
        state = self.__dict__.copy()
        state["_viewer"] = None
        return state


__all__ = [
    "HAS_DISPLAY",
    "RENDER_MODES",
    "DivergenceWatch",
    "MujocoConventions",
    "check_render_mode",
    "frame_skip_control_dt",
    "physics_steps",
]
