"""The env's parts in batched form, for :class:`cpg_env.core.vector_env.CPGQuadVectorEnv`: many CPGs
advanced by one product, and many GhostDogs stepped by one MuJoCo call across threads.

Each is the batched form of a plain part and gives the same numbers bit for bit, which
tests/test_vector_env.py checks against the plain parts:

* :class:`CPGBatch` is :meth:`cpg_env.core.cpg.CPG.advance` for M networks at once. One control step
  of the exact solver is a matrix-vector product, ``[L; Phi^n] @ x``; ``np.matmul`` over a stack
  of them makes the same BLAS call per network as the single product does (a matrix-matrix
  product of all states against one operator would sum in another order, and differ in the
  last bit).
* :class:`GhostDogBatch` is :meth:`cpg_env.core.robot.GhostDog.step_hip_targets` for N robots, on
  ``mujoco.batch.Batch``. Not ``mujoco.rollout``: its MjData are per-thread scratch and it returns
  no solver warm start (``qacc_warmstart``), so robot i's next control step could not start where
  its own MjData would (measured: the states drift apart by 1e-13 within ten steps). A batch keeps
  each robot's whole integration state, warm start included, in a row and is bit-identical to one
  MjData per robot at any thread count. Its accessors are GhostDog's, one row per robot, read
  from the same ids (robot.py resolves every name once; this module reads what it resolved).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from cpg_env.core.cpg import CPG
from cpg_env.core.robot import FOOT_TOUCH_THRESHOLD_N, POWER_ACTUATORS, GhostDog

try:
    from mujoco import batch
except ImportError as error:  # the rest of cpg_env runs on older MuJoCo; this part does not
    raise ImportError(
        f"the native vector env needs MuJoCo's batch module (mujoco.batch, in MuJoCo 4.1); this is "
        f"MuJoCo {mujoco.__version__}: pip install 'mujoco>=4.1'"
    ) from error


class CPGBatch:
    """M networks of :class:`cpg_env.core.cpg.CPG` (exact method), advanced together by one control step.

    Row j holds network j's linear state and its step operator; :meth:`load` copies both from a
    plain network (after its reset), and :meth:`advance` is that network's ``advance`` for every
    row at once.
    """

    def __init__(self, m: int, duration_s: float, n_substeps: int) -> None:
        self.duration_s, self.n_substeps = duration_s, n_substeps
        n_rows = 4 * n_substeps + 16
        self._operators = np.zeros((m, n_rows, 16))
        # (m, 16, 1) and (m, rows, 1): matmul then sees one matrix-vector product per network
        self._x = np.zeros((m, 16, 1))
        self._out = np.zeros((m, n_rows, 1))
        self._legs = self._out[:, : 4 * n_substeps, 0].reshape(m, n_substeps, 4)  # a view
        self._next_x = self._out[:, 4 * n_substeps :]

    def load(self, row: int, network: CPG) -> None:
        """Take network ``row``'s state and step operator (after its reset)."""
        self._x[row, :, 0] = network.linear_state
        self._operators[row] = network.step_operator(self.duration_s, self.n_substeps)

    def advance(self) -> np.ndarray:
        """Every network's leg outputs at each substep, (m, n_substeps, 4) (a view: read it before
        the next call)."""
        np.matmul(self._operators, self._x, out=self._out)
        self._x[...] = self._next_x
        return self._legs

    def oscillator_phases(self) -> list[float]:
        """Each network's :attr:`cpg_env.core.cpg.CPG.oscillator_phase`, the angle of (y0, y1)."""
        x = self._x[:, :2, 0]
        return list(map(math.atan2, x[:, 1].tolist(), x[:, 0].tolist()))


class GhostDogBatch:
    """N GhostDogs' physics in one ``mujoco.batch.Batch``: a control step of every robot is one
    call, on ``nthread`` threads.

    Each robot's own :class:`GhostDog` (and MjData) stays the plain path: its state is loaded into
    the batch after a reset (:meth:`load`), and a control step that raised a MuJoCo warning is run
    again on it by :meth:`GhostDog.step_hip_targets_loop` from the step's start, as GhostDog's own
    fast step does (then its MjData is that robot's state, for GhostDog's checks).
    """

    _STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    _CTRL = int(mujoco.mjtState.mjSTATE_CTRL)

    def __init__(self, robots: Sequence[GhostDog], n_substeps: int, nthread: int) -> None:
        # every robot runs on a copy of the first one's model, until use_robot_models: the caller
        # builds them all from one MJCF, so that their MjData share one layout
        first = robots[0]
        model = first.model
        self.robots = tuple(robots)
        self.n_substeps = n_substeps
        n = len(robots)
        self._batch = batch.Batch(model, nsim=n, nthread=nthread)
        self._torso, self._hips = first._torso, first._hip_ctrl
        self._touch, self._body_touch = first._touch_adr, first._body_touch_adr
        self._lin_vel = slice(first.root_dof, first.root_dof + 3)
        self.state = self._batch.state
        """(N, nstate): each robot's mjSTATE_INTEGRATION row (time ... warm start, inputs)."""
        self.qpos, self.qvel = self._batch.bind("qpos"), self._batch.bind("qvel")
        self._ctrl = self._batch.bind("ctrl")
        self._warnings = self._batch.warning[:, :, 1]  # the counters (a live view)
        self._batch_xpos, self._batch_xmat = self._batch.bind("xpos"), self._batch.bind("xmat")
        # what GhostDog reads from its MjData after a step (derived at the last substep's start):
        # copied out of the batch after each call, and from a robot's MjData where that is current
        self.torso_xpos = np.zeros((n, 3))
        self.torso_xmat = np.zeros((n, 9))
        self.sensordata = np.zeros((n, model.nsensordata))
        self._control = np.zeros((n, n_substeps, model.nu))
        self._records = {"sensordata": np.zeros((n, n_substeps, model.nsensordata))}
        torque, speed = first._substeps._torque, first._substeps._speed
        sensors = self._records["sensordata"]
        # each robot's |tau * qdot| terms in the order GhostDog sums them: actuator-major
        self._torque, self._speed = sensors[:, :, torque], sensors[:, :, speed]
        self._products = np.zeros((n, len(POWER_ACTUATORS), n_substeps))
        self._flat_products = self._products.reshape(n, -1)
        self._timestep = float(model.opt.timestep)
        self.last_step_warned = np.zeros(n, dtype=bool)
        """Which robots raised a MuJoCo warning in the last :meth:`step_hip_targets` (those were
        stepped again on their own MjData)."""

    def use_robot_models(self) -> None:
        """Run each robot on its own MjModel from now on (a body or ground drawn into it at reset),
        as read now: call again after one is edited (``Batch.set_models``'s rule)."""
        self._batch.set_models([robot.model for robot in self.robots])

    def load(self, i: int) -> None:
        """Take robot ``i``'s state, inputs and warning counters from its own MjData (after a reset)."""
        robot = self.robots[i]
        mujoco.mj_getState(robot.model, robot.data, self.state[i], self._STATE)
        self._warnings[i] = robot.data.warning.number
        self._control[i] = robot.data.ctrl  # every substep's inputs; the hips are written per step
        self._read_robot(i)

    def step_hip_targets(self, targets_rad: np.ndarray) -> np.ndarray:
        """One control step of every robot, ``targets_rad`` (N, n_substeps, 4) one row per substep;
        return each robot's mechanical energy (J), as :meth:`GhostDog.step_hip_targets` does."""
        targets = self.robots[0]._hip_ctrl_targets(targets_rad)
        self._control[:, :, self._hips] = targets
        start, warnings0 = self.state.copy(), self._warnings.copy()
        self._batch.rollout(
            self.n_substeps, self._control, self._CTRL, record=("sensordata",), out=self._records
        )
        self.torso_xpos[...] = self._batch_xpos[:, self._torso]
        self.torso_xmat[...] = self._batch_xmat[:, self._torso]
        self.sensordata[...] = self._records["sensordata"][:, -1]
        np.multiply(self._torque.transpose(0, 2, 1), self._speed.transpose(0, 2, 1), out=self._products)
        energy = np.add.reduce(np.abs(self._flat_products, out=self._flat_products), axis=1)
        energy *= self._timestep
        warned = np.any(self._warnings != warnings0, axis=1, out=self.last_step_warned)
        for i in np.flatnonzero(warned).tolist():
            energy[i] = self._rerun(i, start[i], warnings0[i], targets_rad[i])
        return energy

    def _rerun(self, i: int, start: np.ndarray, warnings0: np.ndarray, targets: np.ndarray) -> float:
        """Robot i's control step again, from its start, on its own MjData (GhostDog's fallback)."""
        robot = self.robots[i]
        mujoco.mj_setState(robot.model, robot.data, start, self._STATE)
        robot.data.warning.number[:] = warnings0
        energy_j = robot.step_hip_targets_loop(targets)
        mujoco.mj_getState(robot.model, robot.data, self.state[i], self._STATE)
        self._warnings[i] = robot.data.warning.number
        self._read_robot(i)
        return energy_j

    def _read_robot(self, i: int) -> None:
        data = self.robots[i].data
        self.torso_xpos[i] = data.xpos[self._torso]
        self.torso_xmat[i] = data.xmat[self._torso]
        self.sensordata[i] = data.sensordata

    # GhostDog's accessors, one row per robot

    def torso_pose(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[float]]:
        """World x, y, height, upright and heading of each torso (:meth:`GhostDog.torso_pose`)."""
        xpos, xmat = self.torso_xpos, self.torso_xmat
        heading = list(map(math.atan2, xmat[:, 3].tolist(), xmat[:, 0].tolist()))
        return xpos[:, 0].copy(), xpos[:, 1].copy(), xpos[:, 2].copy(), xmat[:, 8].copy(), heading

    def gravity_and_velocity_in_body(self) -> np.ndarray:
        """Each robot's :meth:`GhostDog.gravity_and_velocity_in_body`, (N, 6)."""
        r, v = self.torso_xmat, self.qvel[:, self._lin_vel]
        out = np.empty((len(r), 6))
        np.negative(r[:, 6:9], out=out[:, :3])
        # R^T v = R[0, :] vx + R[1, :] vy + R[2, :] vz, summed in GhostDog's order (R row-major)
        velocity = r[:, 0:3] * v[:, 0:1]
        velocity += r[:, 3:6] * v[:, 1:2]
        velocity += r[:, 6:9] * v[:, 2:3]
        out[:, 3:] = velocity
        return out

    def foot_contacts(self) -> np.ndarray:
        """Whether each foot touches, (N, 4) bool (:meth:`GhostDog.foot_contacts`)."""
        return self.sensordata[:, self._touch] > FOOT_TOUCH_THRESHOLD_N

    def body_touches_floor(self) -> np.ndarray:
        """Whether each body touches the floor, (N,) bool (:meth:`GhostDog.body_touches_floor`)."""
        return np.any(self.sensordata[:, self._body_touch] > 0.0, axis=1)

    def close(self) -> None:
        """Release the batch's threads and buffers."""
        self._batch = None


__all__ = ["CPGBatch", "GhostDogBatch"]
