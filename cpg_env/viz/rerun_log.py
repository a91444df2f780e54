"""Log CPGQuad episodes to a Rerun recording (``.rrd``) against simulated time.

Each episode goes under its own entity prefix (e.g. ``cpg/trot/seed0``), on the ``sim_time``
timeline (the env's ``t_s``), so several episodes sit side by side in one file::

    <episode>/world/torso         Transform3D (torso pose), child box = the front body
    <episode>/world/torso/head    Capsules3D, the head and neck (one capsule on the front body)
    <episode>/world/pelvis        Transform3D (pelvis pose, behind the spine), child box
    <episode>/world/floor         Boxes3D, the floor's top face at z = 0 under the episode's path;
                                  in an env with terrain, Mesh3D: the episode's ground there
                                  (the heightfield, or the floor plane, perhaps tilted)
    <episode>/world/floor/grid    LineStrips3D, a 0.5 m grid on the floor (to see the motion)
    <episode>/world/legs          LineStrips3D, hip -> knee -> foot per leg
    <episode>/world/feet          Points3D, red while in contact
    <episode>/joints/hip_angle_rad, knee_angle_rad, hip_target_rad    Scalars (LF, LH, RH, RF)
    <episode>/policy/action       Scalars, the action as stepped (residual: offset_LF.. then
                                  scale_LF..; direct: LF..), from the first step on
    <episode>/cpg/neurons         Scalars y0..y13 (the four leg outputs for the sine generator)
    <episode>/contacts            Scalars 0/1 per leg
    <episode>/reward/terms        Scalars, one per ``reward_*`` term in info
    <episode>/body/x_velocity_m_s, roll_pitch_rad                      Scalars

Steps are buffered and sent as columns when the episode ends (one ``send_columns`` per entity),
which is far cheaper than a ``log`` call per entity per step.

Open a file with ``rerun results/benchmark.rrd``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from cpg_env.core.extras import require
from cpg_env.core.robot import FLOOR_GEOM, FOOT_RADIUS_M, PELVIS_BODY, TORSO_BODY
from cpg_env.core.terrain import floor_mesh
from cpg_env.lab.metrics import LEGS

rr = require("rerun", extra="rerun", needed_by="cpg_env.viz.rerun_log (Rerun recordings)")

SIM_TIMELINE = "sim_time"
"""Name of the Rerun timeline carrying the env's simulated time."""
CONTACT_RGBA: tuple[int, int, int, int] = (220, 40, 30, 255)
SWING_RGBA: tuple[int, int, int, int] = (150, 150, 150, 255)
HEAD_GEOM = "head"
"""The capsule geom of the head and neck, on the torso body."""
FLOOR_RGBA: tuple[int, int, int, int] = (110, 120, 130, 255)
GRID_RGBA: tuple[int, int, int, int] = (170, 180, 190, 255)
FLOOR_GRID_M = 0.5
"""Spacing of the floor grid's lines."""
FLOOR_MARGIN_M = 1.0
"""How far the floor reaches beyond the episode's path of the torso."""
FLOOR_THICKNESS_M = 0.01
"""The floor is a slab of this thickness whose top face is z = 0 (Rerun has no plane)."""


def action_names(n_actions: int) -> list[str]:
    """Names of an action's entries: the residual's four offsets then four scales, or the four
    direct hip targets (LEGS order); ``a0..`` for any other size."""
    legs = list(LEGS)
    if n_actions == 2 * len(legs):
        return [f"offset_{leg}" for leg in legs] + [f"scale_{leg}" for leg in legs]
    if n_actions == len(legs):
        return legs
    return [f"a{k}" for k in range(n_actions)]


def _body_id(model: mujoco.MjModel, name: str) -> int:
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if index < 0:
        raise ValueError(f"the model has no body named {name!r}")
    return index


def _box_of(model: mujoco.MjModel, body: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Half sizes and body-frame centre of the first box geom on ``body``, if it has one."""
    for geom in range(model.ngeom):
        if model.geom_bodyid[geom] == body and model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX:
            return model.geom_size[geom].copy(), model.geom_pos[geom].copy()
    return None


def _capsule_of(model: mujoco.MjModel, name: str) -> rr.Capsules3D | None:
    """The named capsule geom as a Rerun capsule in its body's frame (None if there is none)."""
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    if geom < 0 or model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_CAPSULE:
        return None
    radius, half_length = model.geom_size[geom][:2]
    axis = np.zeros(9)
    mujoco.mju_quat2Mat(axis, model.geom_quat[geom])
    z_axis = axis.reshape(3, 3)[:, 2]  # a MuJoCo capsule lies along its frame's z
    # a Rerun capsule starts at its translation and runs along its local z for its length
    return rr.Capsules3D(
        lengths=[2.0 * half_length],
        radii=[radius],
        translations=[model.geom_pos[geom] - half_length * z_axis],
        quaternions=[_xyzw(model.geom_quat[geom])],
        colors=[200, 200, 215],
    )


def floor_grid(
    x_range: tuple[float, float], y_range: tuple[float, float], spacing: float
) -> list[np.ndarray]:
    """Lines on the floor (z = 0) every ``spacing`` metres across the rectangle ``x_range`` x ``y_range``."""
    (x0, x1), (y0, y1) = x_range, y_range
    xs = np.arange(np.floor(x0 / spacing), np.ceil(x1 / spacing) + 1) * spacing
    ys = np.arange(np.floor(y0 / spacing), np.ceil(y1 / spacing) + 1) * spacing
    z = 1e-3  # just above the floor's top face, so that the lines are not hidden in it
    lines = [np.array([[x, ys[0], z], [x, ys[-1], z]]) for x in xs]
    return lines + [np.array([[xs[0], y, z], [xs[-1], y, z]]) for y in ys]


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions are (w, x, y, z); Rerun's are (x, y, z, w)."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


class RerunRecorder:
    """A :class:`cpg_env.lab.rollout.Recorder` that writes episodes to a Rerun ``.rrd`` file."""

    def __init__(
        self,
        path: str | Path | None = None,
        *,
        application_id: str = "cpgquad",
        recording: rr.RecordingStream | None = None,
    ) -> None:
        """Save to ``path`` (a new recording), or log into an existing ``recording``."""
        if (path is None) == (recording is None):
            raise ValueError("give exactly one of path (a .rrd file to write) or recording")
        self.path = None if path is None else Path(path)
        if recording is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            recording = rr.RecordingStream(application_id)
            recording.save(self.path)
        self.recording = recording
        self.recording.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._label: str | None = None
        self._buffer: dict[str, list[Any]] = {}
        self._reward_names: tuple[str, ...] = ()
        self.episodes: list[str] = []

    # --- the Recorder hooks ---------------------------------------------------------------

    def begin_episode(self, env: Any, observation: np.ndarray, info: Mapping[str, Any], label: str) -> None:
        """Log the episode's static parts (body boxes, series names) and its reset state."""
        self._label = label.strip("/")
        self._buffer = {}
        model = env.model
        self._torso, self._pelvis = _body_id(model, TORSO_BODY), _body_id(model, PELVIS_BODY)
        # Hip at the femur body's origin, knee at the tibia's: the kinematic chain Rerun draws.
        self._femurs = [_body_id(model, f"{leg}_femur") for leg in LEGS]
        self._tibias = [_body_id(model, f"{leg}_tibia") for leg in LEGS]
        for part, body in (("torso", self._torso), ("pelvis", self._pelvis)):
            box = _box_of(model, body)
            if box is not None:
                half_sizes, centre = box
                self._static(
                    f"world/{part}/box",
                    rr.Boxes3D(half_sizes=half_sizes, centers=centre, colors=[200, 200, 215]),
                )
        head = _capsule_of(model, HEAD_GEOM)
        if head is not None:
            self._static("world/torso/head", head)
        self._has_floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM) >= 0
        legs = list(LEGS)
        self._static("joints/hip_angle_rad", rr.SeriesLines(names=legs))
        self._static("joints/knee_angle_rad", rr.SeriesLines(names=legs))
        self._static("joints/hip_target_rad", rr.SeriesLines(names=legs))
        self._static("contacts", rr.SeriesLines(names=legs))
        self._static("policy/action", rr.SeriesLines(names=action_names(env.action_space.shape[0])))
        n_neurons = len(env.generator.neurons) if env.generator is not None else 0
        neuron_names = [f"y{n}" for n in range(n_neurons)] if n_neurons != 4 else legs
        self._static("cpg/neurons", rr.SeriesLines(names=neuron_names))
        self._static("body/roll_pitch_rad", rr.SeriesLines(names=["roll", "pitch"]))
        self._reward_names = ()
        self._append(env, info, reward_terms=None)

    def record_step(
        self, env: Any, observation: np.ndarray, action: np.ndarray, reward: float, info: Mapping[str, Any]
    ) -> None:
        """Buffer this control step."""
        if self._label is None:
            raise RuntimeError("record_step before begin_episode")
        if info.get("termination_reason") == "non_finite":
            return  # the env has reset its physics; this pose is not the episode's
        names = tuple(sorted(k for k in info if k.startswith("reward_")))
        if not self._reward_names:
            self._reward_names = names
            self._static("reward/terms", rr.SeriesLines(names=[n.removeprefix("reward_") for n in names]))
        self._append(env, info, reward_terms=[float(info[n]) for n in self._reward_names] + [float(reward)])
        self._buffer.setdefault("action", []).append(np.asarray(action, dtype=float).reshape(-1).copy())

    def end_episode(self, env: Any) -> None:
        """Send the buffered episode as columns."""
        if self._label is None:
            return
        b = {k: np.asarray(v) for k, v in self._buffer.items() if k not in ("reward", "action")}
        n = len(b["t_s"])
        time = [rr.TimeColumn(SIM_TIMELINE, duration=b["t_s"])]
        self._send(
            "world/torso",
            time,
            rr.Transform3D.columns(translation=b["torso_pos"], quaternion=b["torso_quat"]),
        )
        self._send(
            "world/pelvis",
            time,
            rr.Transform3D.columns(translation=b["pelvis_pos"], quaternion=b["pelvis_quat"]),
        )
        legs = b["legs"].reshape(n * 4, 3, 3)
        self._send("world/legs", time, rr.LineStrips3D.columns(strips=list(legs)).partition([4] * n))
        colors = np.where(b["contacts"].reshape(-1, 1), CONTACT_RGBA, SWING_RGBA).astype(np.uint8)
        feet = rr.Points3D.columns(
            positions=b["feet"].reshape(-1, 3), colors=colors, radii=np.full(n * 4, FOOT_RADIUS_M)
        )
        self._send("world/feet", time, feet.partition([4] * n))
        for name in ("hip_angle_rad", "knee_angle_rad", "hip_target_rad"):
            self._send(f"joints/{name}", time, rr.Scalars.columns(scalars=b[name]))
        self._send("contacts", time, rr.Scalars.columns(scalars=b["contacts"].astype(float)))
        if b["neurons"].shape[1]:  # (direct mode runs no generator)
            self._send("cpg/neurons", time, rr.Scalars.columns(scalars=b["neurons"]))
        self._send("body/x_velocity_m_s", time, rr.Scalars.columns(scalars=b["x_velocity_m_s"]))
        self._send("body/roll_pitch_rad", time, rr.Scalars.columns(scalars=b["roll_pitch_rad"]))
        rewards = self._buffer.get("reward", [])
        if rewards:
            # Rewards exist from the first step on, not at reset.
            reward_time = [rr.TimeColumn(SIM_TIMELINE, duration=b["t_s"][1 : 1 + len(rewards)])]
            self._send("reward/terms", reward_time, rr.Scalars.columns(scalars=np.asarray(rewards)[:, :-1]))
            self._send("reward/total", reward_time, rr.Scalars.columns(scalars=np.asarray(rewards)[:, -1]))
        actions = self._buffer.get("action", [])
        if actions:
            action_time = [rr.TimeColumn(SIM_TIMELINE, duration=b["t_s"][1 : 1 + len(actions)])]
            self._send("policy/action", action_time, rr.Scalars.columns(scalars=np.asarray(actions)))
        if self._has_floor:
            self._log_floor(env, b["torso_pos"])
        self.episodes.append(self._label)
        self._label, self._buffer = None, {}

    # --- lifetime -------------------------------------------------------------------------

    def close(self) -> None:
        """Flush and close the file (its footer is written here)."""
        self.recording.flush()
        if self.path is not None:
            self.recording.disconnect()

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- internals ------------------------------------------------------------------------

    def _log_floor(self, env: Any, torso_path: np.ndarray) -> None:
        """The floor under the episode's path, as static entities: a heightfield's surface (the
        episode's terrain), or the plane z = 0 with a grid."""
        finite = torso_path[np.all(np.isfinite(torso_path), axis=1)]
        if not len(finite):
            return
        low, high = finite[:, :2].min(axis=0) - FLOOR_MARGIN_M, finite[:, :2].max(axis=0) + FLOOR_MARGIN_M
        mesh = floor_mesh(env.model, env.data, (low[0], high[0]), (low[1], high[1]))
        if mesh is not None:
            vertices, triangles = mesh
            self._static(
                "world/floor",
                rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles, albedo_factor=FLOOR_RGBA),
            )
            return
        centre = [*((low + high) / 2), -FLOOR_THICKNESS_M / 2]
        half = [*((high - low) / 2), FLOOR_THICKNESS_M / 2]
        self._static(
            "world/floor",
            rr.Boxes3D(half_sizes=[half], centers=[centre], colors=FLOOR_RGBA, fill_mode="solid"),
        )
        grid = floor_grid((low[0], high[0]), (low[1], high[1]), FLOOR_GRID_M)
        self._static("world/floor/grid", rr.LineStrips3D(grid, colors=GRID_RGBA, radii=0.003))

    def _entity(self, path: str) -> str:
        return f"{self._label}/{path}"

    def _static(self, path: str, archetype: Any) -> None:
        self.recording.log(self._entity(path), archetype, static=True)

    def _send(self, path: str, indexes: list[rr.TimeColumn], columns: Any) -> None:
        self.recording.send_columns(self._entity(path), indexes=indexes, columns=columns)

    def _append(self, env: Any, info: Mapping[str, Any], reward_terms: list[float] | None) -> None:
        robot, data = env.robot, env.data
        feet = robot.foot_positions()
        legs = np.stack([data.xpos[self._femurs], data.xpos[self._tibias], feet], axis=1)
        values = {
            "t_s": float(info["t_s"]),
            "torso_pos": data.xpos[self._torso].copy(),
            "torso_quat": _xyzw(data.xquat[self._torso]),
            "pelvis_pos": data.xpos[self._pelvis].copy(),
            "pelvis_quat": _xyzw(data.xquat[self._pelvis]),
            "legs": legs,
            "feet": feet,
            "contacts": np.asarray(info["foot_contacts"], dtype=bool),
            "hip_angle_rad": robot.hip_angles(),
            "knee_angle_rad": robot.knee_angles(),
            "hip_target_rad": np.asarray(info["hip_targets"], dtype=float),
            "neurons": np.asarray(
                env.generator.neurons if env.generator is not None else (), dtype=float
            ).copy(),
            "x_velocity_m_s": float(info.get("x_velocity", 0.0)),
            "roll_pitch_rad": robot.roll_pitch_yaw()[:2],
        }
        for key, value in values.items():
            self._buffer.setdefault(key, []).append(value)
        if reward_terms is not None:
            self._buffer.setdefault("reward", []).append(reward_terms)


def read_rrd(path: str | Path) -> dict[str, dict[str, list[Any]]]:
    """Read an .rrd back: entity path -> column name -> values (``sim_time`` in seconds).

    Meant for tests and quick checks; the Rerun viewer is the way to look at a recording.
    """
    from rerun.chunk import RrdReader

    entities: dict[str, dict[str, list[Any]]] = {}
    for chunk in RrdReader(Path(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        columns = entities.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            if name == SIM_TIMELINE:
                values = [v / 1e9 for v in batch.column(name).cast("int64").to_pylist()]
            elif ":" in name:
                values = batch.column(name).to_pylist()
            else:
                continue  # row ids and wall-clock log times
            columns.setdefault(name, []).extend(values)
    return entities


__all__ = ["HEAD_GEOM", "SIM_TIMELINE", "RerunRecorder", "action_names", "floor_grid", "read_rrd"]
