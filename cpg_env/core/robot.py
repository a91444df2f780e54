"""The GhostDog robot: named physics accessors over MuJoCo, in the manner of dm_control's Physics.

Every leg array here is in :data:`LEGS` order. The model's names and figures, and the loading of
its MJCF, live in :mod:`cpg_env.core.ghostdog_model`; the fast step that :class:`GhostDog` runs
(:class:`_Substeps`, ``mujoco.rollout``) in :mod:`cpg_env.core.substeps`. Every name of the
model module is importable from here too.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from cpg_env.core.gaits import LEGS
from cpg_env.core.ghostdog_model import (
    ASSETS_DIR,
    BODY_TOUCH_SENSORS,
    DEFAULT_XML,
    FEMUR_LENGTH_M,
    FEMUR_SPLAY_M,
    FLOOR_GEOM,
    FOOT_RADIUS_M,
    FOOT_TOUCH_THRESHOLD_N,
    FRONT_LEGS,
    GHOSTDOG_FREQUENCY_HZ,
    HIND_LEGS,
    HIP_RANGE_RAD,
    KNEE_REST_RAD,
    KNEE_STIFFNESS_NM_PER_RAD,
    LEG_LENGTH_M,
    MUJOCO_LOGGER,
    PELVIS_BODY,
    POWER_ACTUATORS,
    SPINE,
    SPINE_RANGE_RAD,
    STAND_KEYFRAME,
    TIBIA_LENGTH_M,
    TORSO_BODY,
    ghostdog_hip_targets,
    load_model,
    resolve_xml,
)
from cpg_env.core.substeps import _Substeps

__all__ = [
    "ASSETS_DIR",
    "BODY_TOUCH_SENSORS",
    "DEFAULT_XML",
    "FEMUR_LENGTH_M",
    "FEMUR_SPLAY_M",
    "FLOOR_GEOM",
    "FOOT_RADIUS_M",
    "FOOT_TOUCH_THRESHOLD_N",
    "FRONT_LEGS",
    "GHOSTDOG_FREQUENCY_HZ",
    "HIND_LEGS",
    "HIP_RANGE_RAD",
    "KNEE_REST_RAD",
    "KNEE_STIFFNESS_NM_PER_RAD",
    "LEGS",
    "LEG_LENGTH_M",
    "MUJOCO_LOGGER",
    "PELVIS_BODY",
    "POWER_ACTUATORS",
    "SPINE",
    "SPINE_RANGE_RAD",
    "STAND_KEYFRAME",
    "TIBIA_LENGTH_M",
    "TORSO_BODY",
    "GhostDog",
    "ghostdog_hip_targets",
    "load_model",
    "resolve_xml",
]
"""This module's own names, and the model's names it has always offered."""


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, obj, name)
    if index < 0:
        kind = str(obj).split(".")[-1].removeprefix("mjOBJ_").lower()
        raise ValueError(f"the model has no {kind} named {name!r}; is it a GhostDog MJCF?")
    return index


class GhostDog:
    """Named physics queries and commands over one (model, data) pair."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        joint, act, geom = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_GEOM
        # Every id and address once, so no per-step call looks a name up.
        self._torso = _id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        root = int(model.body_jntadr[self._torso])
        if root < 0 or model.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"body {TORSO_BODY!r} must carry a free joint")
        self._root_qpos = int(model.jnt_qposadr[root])
        self._root_dof = int(model.jnt_dofadr[root])

        hips = [_id(model, joint, f"{leg}_hip") for leg in LEGS]
        knees = [_id(model, joint, f"{leg}_knee") for leg in LEGS]
        self._hip_qpos = model.jnt_qposadr[hips].copy()
        self._hip_dof = model.jnt_dofadr[hips].copy()
        self._knee_qpos = model.jnt_qposadr[knees].copy()
        self._knee_dof = model.jnt_dofadr[knees].copy()
        # intp: a fancy index of any other integer type is converted on every use (twice the cost)
        self._joint_qpos = np.concatenate([self._hip_qpos, self._knee_qpos]).astype(np.intp)
        self._joint_dof = np.concatenate([self._hip_dof, self._knee_dof]).astype(np.intp)

        self._hip_act = np.array([_id(model, act, f"{leg}_hip") for leg in LEGS])
        self._spine_act = _id(model, act, SPINE)
        self._power_acts = np.array([_id(model, act, name) for name in POWER_ACTUATORS])

        sensor = mujoco.mjtObj.mjOBJ_SENSOR
        self._power_buffers: dict[int, np.ndarray] = {}
        self._hip_ctrl = _as_slice(self._hip_act)
        """Where the hips are in ctrl: a slice if they are consecutive (a cheaper write)."""
        self._model_clamps_hips = _clamps_within(model, self._hip_act, HIP_RANGE_RAD)
        torque = model.sensor_adr[[_id(model, sensor, f"{name}_torque") for name in POWER_ACTUATORS]]
        speed = model.sensor_adr[[_id(model, sensor, f"{name}_speed") for name in POWER_ACTUATORS]]
        self._substeps = _Substeps(model, data, self._hip_ctrl, _as_slice(torque), _as_slice(speed))

        touch = [_id(model, sensor, f"{leg}_foot_touch") for leg in LEGS]
        body_touch = [_id(model, sensor, f"{name}_touch") for name in BODY_TOUCH_SENSORS]
        self._body_touch_adr = model.sensor_adr[body_touch].copy()
        self._touch_adr = model.sensor_adr[touch].copy()
        self._foot_geoms = np.array([_id(model, geom, f"{leg}_foot") for leg in LEGS])

        self._floor = _id(model, geom, FLOOR_GEOM)
        # the ground is the world body's geoms: the floor, and on terrain the heightfield beside it
        self._is_ground_geom = model.geom_bodyid == 0
        # Geoms whose contact with the floor means the body is down: every robot geom but the feet.
        robot_bodies = np.zeros(model.nbody, dtype=bool)
        robot_bodies[self._torso] = True
        for body in range(model.nbody):
            robot_bodies[body] = robot_bodies[body] or (body > 0 and robot_bodies[model.body_parentid[body]])
        self._is_body_geom = robot_bodies[model.geom_bodyid].copy()
        self._is_body_geom[self._foot_geoms] = False

        self.last_step_warned = False
        """Whether the last :meth:`step_hip_targets` raised a MuJoCo warning."""
        self._stand_key = _id(model, mujoco.mjtObj.mjOBJ_KEY, STAND_KEYFRAME)
        self._spine_target_rad = 0.0

        # Views into data for the per-step accessors (data's arrays never move; a fresh view per
        # call costs more than the read). Slices where the addresses are consecutive.
        self._qpos, self._qvel, self._qacc = data.qpos, data.qvel, data.qacc
        self._xpos = data.xpos[self._torso]
        self._xy = self._xpos[:2]
        self._xmat = data.xmat[self._torso]
        self._up_row = self._xmat[6:9]
        self._lin_vel = data.qvel[self._root_dof : self._root_dof + 3]
        self._ang_vel = data.qvel[self._root_dof + 3 : self._root_dof + 6]
        self._foot_touch = data.sensordata[_as_slice(self._touch_adr)]
        # compared with an array of its shape: numpy's plain loop, not a Python float's conversion
        # and broadcasting (0.75 against 1.15 us)
        self._touch_threshold = np.full(len(LEGS), FOOT_TOUCH_THRESHOLD_N)
        self._body_touch = _as_slice(self._body_touch_adr)
        self._sensordata = data.sensordata

    def __getstate__(self) -> dict:
        # The rollout runner holds views into data and a C++ object: rebuild them on unpickling.
        return {"model": self.model, "data": self.data, "spine_target_rad": self._spine_target_rad}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["model"], state["data"])
        self._spine_target_rad = state["spine_target_rad"]

    @property
    def total_mass_kg(self) -> float:
        """Mass of everything below the world body."""
        return float(self.model.body_subtreemass[self._torso])

    @property
    def hip_actuator_ids(self) -> np.ndarray:
        """Actuator indices of the four hip servos, LEGS order (for raw ``data.ctrl`` loops)."""
        return self._hip_act.copy()

    # Layout of the state, for readers that gather many quantities in one go (the observation).

    QPOS_QVEL = int(mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL)
    """mj_getState spec of :meth:`read_qpos_qvel`: qpos, then qvel."""

    @property
    def root_dof(self) -> int:
        """Address of the torso free joint in qvel: linear velocity (world frame) then angular
        velocity (torso frame), 3 each."""
        return self._root_dof

    @property
    def root_qpos(self) -> int:
        """Address of the torso free joint in qpos: position (world) then quaternion, 7."""
        return self._root_qpos

    @property
    def joint_qpos_ids(self) -> np.ndarray:
        """qpos addresses of the hips then the knees, as :meth:`joint_angles` reads them."""
        return self._joint_qpos.copy()

    @property
    def joint_dof_ids(self) -> np.ndarray:
        """qvel addresses of the hips then the knees, as :meth:`joint_velocities` reads them."""
        return self._joint_dof.copy()

    def read_qpos_qvel(self, out: np.ndarray) -> None:
        """Copy qpos then qvel into ``out`` (nq + nv,), in one call."""
        mujoco.mj_getState(self.model, self.data, out, self.QPOS_QVEL)

    # Commands.

    def reset_to_stand(self) -> None:
        """Reset the simulation to the stand keyframe: hips at 0, knees at rest, feet on the floor."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._stand_key)
        self.data.ctrl[self._hip_act] = 0.0
        # mj_resetData clears ctrl; the spine keeps whatever target its owner set.
        self.data.ctrl[self._spine_act] = self._spine_target_rad
        mujoco.mj_forward(self.model, self.data)

    def set_hip_targets(self, targets_rad: np.ndarray) -> None:
        """Write the four hip servo targets (LEGS order), clipped to :data:`HIP_RANGE_RAD`."""
        self.data.ctrl[self._hip_act] = np.clip(targets_rad, *HIP_RANGE_RAD)

    def step_hip_targets(self, targets_rad: np.ndarray) -> float:
        """One physics step per row of ``targets_rad`` (n, 4); return the mechanical energy, J.

        The same physics, bit for bit, as ``set_hip_targets(row); mj_step`` per row (that loop is
        :meth:`step_hip_targets_loop`), with the energy summed over hips and spine as
        |tau * qdot| * timestep. This is the hot loop of the env, so the substeps run in C.

        Targets beyond :data:`HIP_RANGE_RAD` act as clipped. When the model's own hip ``ctrlrange``
        lies within that range (the shipped MJCF's does), MuJoCo's clamp is the clip, so
        ``data.ctrl`` keeps the targets as given and this skips a redundant clip; otherwise they
        are clipped here.

        Sets :attr:`last_step_warned`: whether MuJoCo raised any warning during these substeps
        (only then can its divergence counters have moved).
        """
        targets = self._hip_ctrl_targets(targets_rad)
        energy_j = self._substeps.run(targets)
        self.last_step_warned = energy_j is None
        if energy_j is None:  # rollout stopped at a warning and put data back at the start
            return self._step_loop(targets)
        return energy_j

    def step_hip_targets_loop(self, targets_rad: np.ndarray) -> float:
        """:meth:`step_hip_targets` as a plain Python loop over ``mj_step`` (the reference)."""
        return self._step_loop(self._hip_ctrl_targets(targets_rad))

    def _hip_ctrl_targets(self, targets_rad: np.ndarray) -> np.ndarray:
        """The targets to write into ctrl: as given where MuJoCo clamps the hips within
        :data:`HIP_RANGE_RAD` itself, clipped to it otherwise."""
        return targets_rad if self._model_clamps_hips else np.clip(targets_rad, *HIP_RANGE_RAD)

    def _step_loop(self, targets: np.ndarray) -> float:
        model, data = self.model, self.data
        products = self._power_buffers.get(len(targets))
        if products is None:
            products = self._power_buffers[len(targets)] = np.empty((len(targets), model.nu))
        ctrl, force, velocity = data.ctrl, data.actuator_force, data.actuator_velocity
        hips = self._hip_ctrl
        step = mujoco.mj_step
        for row, product in zip(targets, products, strict=True):
            ctrl[hips] = row
            step(model, data)
            np.multiply(force, velocity, out=product)
        return float(np.abs(products[:, self._power_acts]).sum()) * model.opt.timestep

    def set_spine_target(self, angle_rad: float) -> None:
        """Set the spine servo's yaw target, clipped to :data:`SPINE_RANGE_RAD`."""
        self._spine_target_rad = float(np.clip(angle_rad, *SPINE_RANGE_RAD))
        self.data.ctrl[self._spine_act] = self._spine_target_rad

    # Torso state.

    def _torso_rotation(self) -> np.ndarray:
        return self.data.xmat[self._torso].reshape(3, 3)

    def torso_upright(self) -> float:
        """World z of the torso's up axis (1 upright, 0 on its side, -1 upside down)."""
        return float(self._xmat[8])

    def gravity_in_body(self) -> np.ndarray:
        """Unit gravity direction in the torso frame, (3,)."""
        # R^T (0, 0, -1) is minus the third row of R.
        return -self._up_row

    def body_position(self) -> np.ndarray:
        """Torso origin in the world, (3,)."""
        return self.data.xpos[self._torso].copy()

    def body_height(self) -> float:
        """World z of the torso origin."""
        return float(self._xpos[2])

    def world_linear_velocity(self) -> np.ndarray:
        """Torso origin's linear velocity in the world frame, (3,)."""
        # A free joint's linear velocity is already in world coordinates.
        return self.data.qvel[self._root_dof : self._root_dof + 3].copy()

    def body_xy(self) -> tuple[float, float]:
        """World x and y of the torso origin (the first two of :meth:`body_position`)."""
        x, y = self._xy.tolist()
        return x, y

    def body_linear_velocity(self) -> np.ndarray:
        """Torso origin's linear velocity in the torso frame, (3,)."""
        return np.array(self.gravity_and_velocity_in_body()[3:])

    def gravity_and_velocity_in_body(self) -> tuple[float, float, float, float, float, float]:
        """:meth:`gravity_in_body` then :meth:`body_linear_velocity`, as six Python floats.

        R^T (0, 0, -1) is minus the third row of R, and R^T v is worked out on floats: numpy would
        hand even this 3 x 3 product to OpenBLAS, whose AVX-512 kernels slow the MuJoCo step that
        follows by about 5 us (measured in the env: 5% of a control step).
        """
        r = self._xmat.tolist()  # R, row-major (world from torso)
        vx, vy, vz = self._lin_vel.tolist()
        return (
            -r[6], -r[7], -r[8],
            r[0] * vx + r[3] * vy + r[6] * vz,  # R^T v, a column of R at a time
            r[1] * vx + r[4] * vy + r[7] * vz,
            r[2] * vx + r[5] * vy + r[8] * vz,
        )  # fmt: skip

    def body_angular_velocity(self) -> np.ndarray:
        """Torso angular velocity in the torso frame, (3,)."""
        # A free joint's angular velocity is already in the body's local frame.
        return self._ang_vel.copy()

    def roll_pitch_yaw(self) -> np.ndarray:
        """Torso roll, pitch and yaw (z-y-x Tait-Bryan angles), radians, (3,)."""
        r = self._torso_rotation()
        return np.array(
            [
                math.atan2(r[2, 1], r[2, 2]),
                math.asin(max(-1.0, min(1.0, -r[2, 0]))),
                math.atan2(r[1, 0], r[0, 0]),
            ]
        )

    def heading(self) -> float:
        """Torso yaw away from +x, radians (the yaw of :meth:`roll_pitch_yaw`, cheaper)."""
        r = self._xmat
        return math.atan2(r[3], r[0])

    def torso_pose(self) -> tuple[float, float, float, float, float]:
        """World x, y, height, upright and heading of the torso: :meth:`body_xy`,
        :meth:`body_height`, :meth:`torso_upright` and :meth:`heading`, in two reads."""
        x, y, z = self._xpos.tolist()
        r = self._xmat.tolist()
        return x, y, z, r[8], math.atan2(r[3], r[0])

    # Joints and actuators.

    def joint_angles(self) -> np.ndarray:
        """Hip angles then knee angles, (8,) (one gather for the observation)."""
        return self._qpos[self._joint_qpos]

    def joint_velocities(self) -> np.ndarray:
        """Hip velocities then knee velocities, (8,)."""
        return self._qvel[self._joint_dof]

    def hip_angles(self) -> np.ndarray:
        """Hip angles (positive swings the foot forward), (4,)."""
        return self.data.qpos[self._hip_qpos].copy()

    def knee_angles(self) -> np.ndarray:
        """Knee bend angles (rest at ``KNEE_REST_RAD``, larger is more bent), (4,)."""
        return self.data.qpos[self._knee_qpos].copy()

    def mechanical_power(self) -> float:
        """Sum of |torque x joint speed| over the four hips and the spine, watts."""
        acts = self._power_acts
        return float(np.abs(self.data.actuator_force[acts] * self.data.actuator_velocity[acts]).sum())

    # Contacts and feet.

    def foot_contacts(self) -> np.ndarray:
        """Whether each foot's touch sensor reads a contact, (4,) bool."""
        return self._foot_touch > self._touch_threshold

    def foot_forces_n(self) -> np.ndarray:
        """Each foot's touch-sensor reading (the normal force of its contacts), N, (4,)."""
        return self._foot_touch.copy()

    def body_touches_floor(self) -> bool:
        """Whether any robot geom other than a foot is in contact with the floor.

        Read from touch sensors around the torso, head and pelvis (robot geoms collide only
        with the floor, and the leg links not at all).
        """
        # as Python floats: 0.0 < v is v > 0.0 (False for NaN), without a generator's frames
        return any(map((0.0).__lt__, self._sensordata[self._body_touch].tolist()))

    def body_touches_floor_by_contacts(self) -> bool:
        """The same question answered from the contact list (slower; a cross-check for tests)."""
        ncon = self.data.ncon
        if ncon == 0:
            return False
        pairs = self.data.contact.geom[:ncon]
        ground = self._is_ground_geom
        first_floor = ground[pairs[:, 0]] & self._is_body_geom[pairs[:, 1]]
        second_floor = ground[pairs[:, 1]] & self._is_body_geom[pairs[:, 0]]
        return bool(np.any(first_floor | second_floor))

    def foot_positions(self) -> np.ndarray:
        """World positions of the foot centres, (4, 3)."""
        return self.data.geom_xpos[self._foot_geoms].copy()

    def state_is_finite(self) -> bool:
        """Whether qpos, qvel and qacc are all finite."""
        # A sum is non-finite if any term is (or if it overflows, which is a divergence too). On
        # Python floats: for a few dozen numbers, cheaper than numpy's reductions.
        return math.isfinite(sum(self._qpos.tolist()) + sum(self._qvel.tolist()) + sum(self._qacc.tolist()))


def _clamps_within(model: mujoco.MjModel, actuators: np.ndarray, bounds: tuple[float, float]) -> bool:
    """Whether MuJoCo clamps these actuators' ctrl to a range within ``bounds``: then clipping
    to ``bounds`` first changes nothing MuJoCo computes (clamp(clip(x)) is clamp(x)). Decided
    once, from the model as built (clamping is on unless ``disableflags`` turns it off)."""
    lo, hi = model.actuator_ctrlrange[actuators].T
    clamping = not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL
    limited = np.all(model.actuator_ctrllimited[actuators])
    return bool(clamping and limited and np.all(lo >= bounds[0]) and np.all(hi <= bounds[1]))


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """Consecutive indices as a slice (a view, and a cheaper write), anything else as given."""
    indices = np.asarray(indices)
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices
