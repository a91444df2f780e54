"""The GhostDog model: names and figures in one place, and named physics accessors over MuJoCo.

The MJCF lives in ``cpg_env/assets/ghostdog.xml``. Every leg array here is in :data:`LEGS` order.

Why the model looks the way it does (knee directions, splayed femurs, hip servo gains): a sweep
over the free design choices, scored on the GhostDog bound (1.7 Hz) and a 1 Hz trot, each run for
20 s from the stand pose. Dog-like knees (front pointing back, hind pointing forward) were the only
combination that both walked forward; feet under the hips rolled over in the trot, so the femurs
splay outward; hips mounted near the bottom of the body keep the belly off the floor in the bound.
"""

from __future__ import annotations

import logging
import math
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from cpg_env.core.gaits import LEGS

MUJOCO_LOGGER = logging.getLogger("cpg_env.mujoco")
"""Where MuJoCo's warnings go (as WARNING records), instead of a MUJOCO_LOG.TXT in the working directory."""


def _mujoco_warning(message: str) -> None:
    MUJOCO_LOGGER.warning("MuJoCo: %s", message.strip())


# MuJoCo's default handler prints a warning and appends it to MUJOCO_LOG.TXT in whatever directory
# the user runs from. A process-wide setting, so one that a caller has installed is left alone.
if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(_mujoco_warning)

FRONT_LEGS: tuple[int, ...] = (0, 3)
"""Indices of LF and RF in :data:`LEGS`."""
HIND_LEGS: tuple[int, ...] = (1, 2)
"""Indices of LH and RH in :data:`LEGS`."""

ASSETS_DIR: Path = Path(str(files("cpg_env") / "assets"))
DEFAULT_XML = "ghostdog.xml"

# Names in the MJCF.
TORSO_BODY = "torso"
PELVIS_BODY = "pelvis"
FLOOR_GEOM = "floor"
SPINE = "spine"
STAND_KEYFRAME = "stand"
BODY_TOUCH_SENSORS = ("torso", "head", "pelvis")
"""Touch sensors (``<name>_touch``) enclosing the geoms whose floor contact means a fall."""
POWER_ACTUATORS = (*(f"{leg}_hip" for leg in LEGS), SPINE)
"""Actuators whose |torque x speed| is the mechanical power; each has ``<name>_torque`` and
``<name>_speed`` sensors."""

HIP_RANGE_RAD: tuple[float, float] = (-math.pi / 2, math.pi / 2)
SPINE_RANGE_RAD: tuple[float, float] = (-0.6, 0.6)

# Leg geometry, as written in the MJCF.
FEMUR_LENGTH_M = 0.14
FEMUR_SPLAY_M = 0.07
"""How far outward the femur reaches over its length (a 30 degree splay)."""
TIBIA_LENGTH_M = 0.14
FOOT_RADIUS_M = 0.04
KNEE_REST_RAD = 0.7
KNEE_STIFFNESS_NM_PER_RAD = 25.0

LEG_LENGTH_M: float = (
    math.sqrt(FEMUR_LENGTH_M**2 - FEMUR_SPLAY_M**2) + TIBIA_LENGTH_M * math.cos(KNEE_REST_RAD) + FOOT_RADIUS_M
)
"""Hip to foot bottom, vertically, standing with hips at 0 and knees at rest (for Froude numbers)."""

GHOSTDOG_FREQUENCY_HZ = 1.7
"""Frequency of GhostDog's own procedural bound (:func:`ghostdog_hip_targets`)."""

FOOT_TOUCH_THRESHOLD_N = 1e-3
"""A touch sensor above this counts as a contact (a resting foot carries tens of newtons)."""


def resolve_xml(xml_file: str | Path) -> Path:
    """The MJCF file: a path that exists (a relative one in the working directory, as Gymnasium
    looks it up), else a file of that name in :data:`ASSETS_DIR`."""
    path = Path(xml_file).expanduser()
    if path.is_file():
        return path
    packaged = ASSETS_DIR / path
    if not path.is_absolute() and packaged.is_file():
        return packaged
    available = sorted(p.name for p in ASSETS_DIR.glob("*.xml")) if ASSETS_DIR.is_dir() else []
    raise FileNotFoundError(
        f"MJCF file {xml_file!s} not found, neither as {path.resolve()} nor in {ASSETS_DIR}, "
        f"which holds {available or 'no .xml files'}"
    )


def load_model(xml_file: str | Path = DEFAULT_XML) -> mujoco.MjModel:
    """Compile the MJCF (found by :func:`resolve_xml`)."""
    return mujoco.MjModel.from_xml_path(str(resolve_xml(xml_file)))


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
        return self._foot_touch > FOOT_TOUCH_THRESHOLD_N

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
        first_floor = (pairs[:, 0] == self._floor) & self._is_body_geom[pairs[:, 1]]
        second_floor = (pairs[:, 1] == self._floor) & self._is_body_geom[pairs[:, 0]]
        return bool(np.any(first_floor | second_floor))

    def foot_positions(self) -> np.ndarray:
        """World positions of the foot centres, (4, 3)."""
        return self.data.geom_xpos[self._foot_geoms].copy()

    def state_is_finite(self) -> bool:
        """Whether qpos, qvel and qacc are all finite."""
        # A sum is non-finite if any term is (or if it overflows, which is a divergence too). On
        # Python floats: for a few dozen numbers, cheaper than numpy's reductions.
        return math.isfinite(sum(self._qpos.tolist()) + sum(self._qvel.tolist()) + sum(self._qacc.tolist()))


class _Substeps:
    """A control step's physics steps, run in C by ``mujoco.rollout``: the same, bit for bit, as
    ``data.ctrl[hips] = row; mj_step(model, data)`` per row (rows written as given).

    Rollout restarts from the state it is handed (mj_getState, plus the solver's warm start) and
    leaves ``data`` at the last step. Every other user input (spine ctrl, applied forces, mocap)
    goes in as it is now, so rollout's defaults for missing inputs never apply. It differs from the
    loop in one way: it zeroes the warning counters and stops stepping at the first warning. So the
    counters are put back, and after a warning (a diverging simulation, which the env ends) the
    start state is restored for the caller to rerun the step with the Python loop.
    """

    _STATE = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    _INPUTS = int(mujoco.mjtState.mjSTATE_USER)
    _SNAPSHOT = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    """All mj_step reads, in mjtState order: time ... history, warm start, inputs, plugin state."""
    _LEADING = int(
        mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL
        | mujoco.mjtState.mjSTATE_ACT | mujoco.mjtState.mjSTATE_HISTORY
    )  # fmt: skip

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        hips: slice | np.ndarray,
        torque: slice,
        speed: slice,
    ) -> None:
        self.model, self.data = model, data
        self._hips, self._torque, self._speed = hips, torque, speed
        self._models, self._datas = [model], [data]  # rollout takes a batch: here, of one
        n_state, n_inputs = mujoco.mj_stateSize(model, self._STATE), mujoco.mj_stateSize(model, self._INPUTS)
        # Start state, warm start and inputs, side by side as in the INTEGRATION layout: then one
        # mj_getState reads all three, unless mocap bodies, plugins or plasticity put part of
        # the state after the inputs (then three reads fill the same arrays).
        self._snapshot = np.empty(n_state + model.nv + n_inputs)
        self._state0 = self._snapshot[None, :n_state]  # (1, n): rollout's batch of one
        self._warmstart0 = self._snapshot[None, n_state : n_state + model.nv]
        self._inputs0 = self._snapshot[n_state + model.nv :]
        self._one_read = mujoco.mj_stateSize(model, self._LEADING) == n_state
        self._warnings = data.warning.number  # a view into data
        self._buffers: dict[int, tuple] = {}
        self._rollout = rollout.Rollout(nthread=0)  # no thread pool: it runs on this thread
        self._timestep = float(model.opt.timestep)

    def run(self, targets: np.ndarray) -> float | None:
        """Step once per row of hip targets; return the energy sum |tau * qdot| * dt (J), or None
        after a MuJoCo warning, with ``data`` back at the start."""
        buffers = self._buffers.get(len(targets)) or self._allocate(len(targets))
        inputs, hip_rows, sensors, torque, speed, products, flat = buffers
        if self._one_read:
            mujoco.mj_getState(self.model, self.data, self._snapshot, self._SNAPSHOT)
        else:
            mujoco.mj_getState(self.model, self.data, self._state0[0], self._STATE)
            np.copyto(self._warmstart0[0], self.data.qacc_warmstart)
            mujoco.mj_getState(self.model, self.data, self._inputs0, self._INPUTS)
        warnings0 = self._warnings.tolist()  # (a list: cheaper than an array copy, for 8 ints)
        inputs[0] = self._inputs0
        hip_rows[...] = targets  # an input row starts with ctrl (mjtState order)
        # skip_checks: the buffers are allocated once with the shapes rollout wants, so its
        # shape inference and output allocation would only repeat themselves every step
        self._rollout.rollout(
            self._models, self._datas, self._state0, inputs, control_spec=self._INPUTS,
            skip_checks=True, nstep=len(targets), initial_warmstart=self._warmstart0,
            sensordata=sensors, chunk_size=1,
        )  # fmt: skip
        if any(self._warnings.tolist()):
            self._restore_start(warnings0)
            return None
        if any(warnings0):  # else the counters rollout zeroed are as they were
            self._warnings[:] = warnings0
        # summed as the loop sums them: its products[:, acts] is Fortran-ordered, actuator-major,
        # and a sum over all of it runs over memory order, as the 1-D view ``flat`` does
        np.multiply(torque, speed, out=products)
        return float(np.add.reduce(np.abs(flat, out=flat))) * self._timestep

    def _allocate(self, n: int) -> tuple:
        """Input and sensor rows for n steps, and views into them for the hip targets and the
        energy (cached: the buffers never move)."""
        inputs, sensors = np.empty((1, n, len(self._inputs0))), np.empty((1, n, self.model.nsensordata))
        if isinstance(self._hips, slice):
            hip_rows = inputs[0, :, self._hips]
        else:  # a fancy index writes through __setitem__, so hand that a writer
            hip_rows = _FancyRows(inputs[0], self._hips)
        products = np.empty((n, len(POWER_ACTUATORS)), order="F")  # .T.reshape(-1): a 1-D view
        self._buffers[n] = (
            inputs, hip_rows, sensors, sensors[0, :, self._torque],
            sensors[0, :, self._speed], products, products.T.reshape(-1),
        )  # fmt: skip
        return self._buffers[n]

    def _restore_start(self, warnings0: list[int]) -> None:
        model, data = self.model, self.data
        mujoco.mj_setState(model, data, self._state0[0], self._STATE)
        mujoco.mj_setState(model, data, self._inputs0, self._INPUTS)
        np.copyto(data.qacc_warmstart, self._warmstart0[0])
        self._warnings[:] = warnings0


class _FancyRows:
    """``rows[...] = values`` for columns that are no slice (``array[:, columns] = values``)."""

    def __init__(self, array: np.ndarray, columns: np.ndarray) -> None:
        self._array, self._columns = array, columns

    def __setitem__(self, key: object, values: np.ndarray) -> None:
        self._array[:, self._columns] = values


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


def ghostdog_hip_targets(time_s: float) -> np.ndarray:
    """GhostDog's own procedural bound (Webots demo): hip targets in LEGS order at ``time_s``."""
    phase = 2.0 * math.pi * GHOSTDOG_FREQUENCY_HZ * time_s
    front = 0.5 * math.sin(phase) + 0.1
    hind = 0.8 * math.sin(phase + 2.0) - 0.2
    # Left and right legs in phase: a bound.
    return np.array([front, hind, hind, front])
