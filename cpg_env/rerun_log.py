"""Log CPGQuad episodes to a Rerun recording (``.rrd``) against simulated time.

Each episode goes under its own entity prefix (e.g. ``cpg/trot/seed0``), on the ``sim_time``
timeline (the env's ``t_s``), so several episodes sit side by side in one file::

    <episode>/world/torso         Transform3D (torso pose), child box = the front body
    <episode>/world/pelvis        Transform3D (pelvis pose, behind the spine), child box
    <episode>/world/legs          LineStrips3D, hip -> knee -> foot per leg
    <episode>/world/feet          Points3D, red while in contact
    <episode>/joints/hip_angle_rad, knee_angle_rad, hip_target_rad    Scalars (LF, LH, RH, RF)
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
import rerun as rr

from cpg_env.metrics import LEGS
from cpg_env.robot import FOOT_RADIUS_M, PELVIS_BODY, TORSO_BODY

SIM_TIMELINE = "sim_time"
"""Name of the Rerun timeline carrying the env's simulated time."""
CONTACT_RGBA: tuple[int, int, int, int] = (220, 40, 30, 255)
SWING_RGBA: tuple[int, int, int, int] = (150, 150, 150, 255)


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


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions are (w, x, y, z); Rerun's are (x, y, z, w)."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


class RerunRecorder:
    """A :class:`cpg_env.rollout.Recorder` that writes episodes to a Rerun ``.rrd`` file."""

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
        legs = list(LEGS)
        self._static("joints/hip_angle_rad", rr.SeriesLines(names=legs))
        self._static("joints/knee_angle_rad", rr.SeriesLines(names=legs))
        self._static("joints/hip_target_rad", rr.SeriesLines(names=legs))
        self._static("contacts", rr.SeriesLines(names=legs))
        n_neurons = len(env.generator.neurons)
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

    def end_episode(self, env: Any) -> None:
        """Send the buffered episode as columns."""
        if self._label is None:
            return
        b = {k: np.asarray(v) for k, v in self._buffer.items() if k != "reward"}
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
        self._send("cpg/neurons", time, rr.Scalars.columns(scalars=b["neurons"]))
        self._send("body/x_velocity_m_s", time, rr.Scalars.columns(scalars=b["x_velocity_m_s"]))
        self._send("body/roll_pitch_rad", time, rr.Scalars.columns(scalars=b["roll_pitch_rad"]))
        rewards = self._buffer.get("reward", [])
        if rewards:
            # Rewards exist from the first step on, not at reset.
            reward_time = [rr.TimeColumn(SIM_TIMELINE, duration=b["t_s"][1 : 1 + len(rewards)])]
            self._send("reward/terms", reward_time, rr.Scalars.columns(scalars=np.asarray(rewards)[:, :-1]))
            self._send("reward/total", reward_time, rr.Scalars.columns(scalars=np.asarray(rewards)[:, -1]))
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
            "neurons": np.asarray(env.generator.neurons, dtype=float).copy(),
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


__all__ = ["SIM_TIMELINE", "RerunRecorder", "read_rrd"]
