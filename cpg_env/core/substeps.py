"""The GhostDog's fast physics step: a control step's substeps run in C by ``mujoco.rollout``, bit
for bit the Python loop of :meth:`cpg_env.core.robot.GhostDog.step_hip_targets_loop`."""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import rollout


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
        # The C++ runner's own method, with the arguments _allocate lays out once: what
        # Rollout.rollout(..., skip_checks=True) passes it, without that wrapper's frame and
        # keywords (the buffers have the shapes rollout wants, so its shape inference and output
        # allocation, which skip_checks skips, would only repeat themselves every step)
        self._run_rollout = self._rollout.rollout_.rollout
        self._timestep = float(model.opt.timestep)

    def run(self, targets: np.ndarray) -> float | None:
        """Step once per row of hip targets; return the energy sum |tau * qdot| * dt (J), or None
        after a MuJoCo warning, with ``data`` back at the start."""
        buffers = self._buffers.get(len(targets)) or self._allocate(len(targets))
        inputs, hip_rows, arguments, readings, sensors = buffers
        if self._one_read:
            mujoco.mj_getState(self.model, self.data, self._snapshot, self._SNAPSHOT)
        else:
            mujoco.mj_getState(self.model, self.data, self._state0[0], self._STATE)
            np.copyto(self._warmstart0[0], self.data.qacc_warmstart)
            mujoco.mj_getState(self.model, self.data, self._inputs0, self._INPUTS)
        warnings0 = self._warnings.tolist()  # (a list: cheaper than an array copy, for 8 ints)
        inputs[0] = self._inputs0
        hip_rows[...] = targets  # an input row starts with ctrl (mjtState order)
        self._run_rollout(*arguments)
        if any(self._warnings.tolist()):
            self._restore_start(warnings0)
            return None
        if any(warnings0):  # else the counters rollout zeroed are as they were
            self._warnings[:] = warnings0
        # summed as the loop sums them: its products[:, acts] is Fortran-ordered, actuator-major,
        # and a sum over all of it runs over memory order, as over these 1-D products does. One
        # gather of both readings, then 1-D products: numpy's contiguous loop, where the product of
        # the strided (n, 5) views ran its 2-D iterator (2.7 against 3.1 us; in the env's step,
        # timed as bench_env times it, about 1.5% of the step)
        torque_speed = sensors[readings]
        powers = torque_speed[0] * torque_speed[1]
        return float(np.add.reduce(np.abs(powers, powers))) * self._timestep

    def _allocate(self, n: int) -> tuple:
        """Input and sensor rows for n steps, and views into them for the hip targets and the
        energy (cached: the buffers never move)."""
        inputs, sensors = np.empty((1, n, len(self._inputs0))), np.empty((1, n, self.model.nsensordata))
        if isinstance(self._hips, slice):
            hip_rows = inputs[0, :, self._hips]
        else:  # a fancy index writes through __setitem__, so hand that a writer
            hip_rows = _FancyRows(inputs[0], self._hips)
        # the torque and the speed readings of the n substeps, each actuator-major (an actuator's
        # n substeps in a row), as indices into the flat sensor rows
        columns = np.arange(self.model.nsensordata)
        readings = np.array(
            [
                [step * len(columns) + i for i in columns[c] for step in range(n)]
                for c in (self._torque, self._speed)
            ],
            dtype=np.intp,
        )
        # rollout_.rollout(models, datas, nstep, control_spec, state0, warmstart0, control,
        # state, sensordata, chunk_size): no state output, one rollout per chunk
        arguments = (
            self._models, self._datas, n, self._INPUTS, self._state0, self._warmstart0,
            inputs, None, sensors, 1,
        )  # fmt: skip
        self._buffers[n] = (inputs, hip_rows, arguments, readings, sensors.reshape(-1))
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
