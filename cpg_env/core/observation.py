"""The observation's rows: their parts by name, and the fast gather that fills them each step."""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np

from cpg_env.core.gaits import Gait
from cpg_env.core.robot import GhostDog

OBSERVATION_PARTS: tuple[tuple[str, int], ...] = (
    ("gravity_in_torso", 3),
    ("torso_linear_velocity", 3),
    ("torso_angular_velocity", 3),
    ("torso_height", 1),
    ("heading_cos_sin", 2),
    ("hip_angles", 4),
    ("knee_angles", 4),
    ("hip_velocities", 4),
    ("knee_velocities", 4),
    ("foot_contacts", 4),
    ("oscillator_phase_cos_sin", 2),
    ("leg_outputs", 4),
    ("gait_encoding", 8),
)
"""The observation's parts in order, with their sizes (the previous action follows them)."""
OBSERVATION_SLICES: dict[str, slice] = {
    name: slice(start - size, start)
    for (name, size), start in zip(
        OBSERVATION_PARTS, np.cumsum([size for _, size in OBSERVATION_PARTS]).tolist(), strict=True
    )
}
"""Each part's rows (the previous action's follow them, from ``OBSERVATION_SLICES["gait_encoding"].stop``)."""
_RHYTHM_PARTS = ("oscillator_phase_cos_sin", "leg_outputs", "gait_encoding")
DIRECT_OBSERVATION_PARTS: tuple[tuple[str, int], ...] = tuple(
    part for part in OBSERVATION_PARTS if part[0] not in _RHYTHM_PARTS
)
"""Direct mode's parts: the body's only (there is no rhythm generator to observe); rows 0-31."""


def gait_encoding(gait: Gait) -> np.ndarray:
    """cos, sin of each leg's commanded phase, interleaved (8,): observation rows 38-45."""
    phases = 2.0 * np.pi * np.asarray(gait.phases)
    return np.column_stack([np.cos(phases), np.sin(phases)]).ravel()


def cos_sin_columns(angles: list[float]) -> np.ndarray:
    """(n, 2) cos, sin of each angle, by ``math`` as :class:`ObservationSources` computes them
    (numpy's own cos and sin may round differently): the vector env's heading and phase rows."""
    return np.column_stack([list(map(math.cos, angles)), list(map(math.sin, angles))])


class ObservationSources:
    """The whole observation (see :class:`cpg_env.core.env.CPGQuadEnv`), from as few numpy calls
    as possible: one float64 buffer holds qpos and qvel (one ``mj_getState``), the step's scalars,
    contacts and leg outputs, the gait encoding and the previous action, and the rows, the
    previous action's too, are one gather from it into the env's float32 array.

    The encoding is held in the buffer from one gait to the next (:meth:`hold_encoding`), so a
    step writes no rows of it; observation noise goes on the float32 rows, never the buffer.
    """

    def __init__(self, robot: GhostDog, parts: Sequence[tuple[str, int]], n_actions: int) -> None:
        self._robot, self._parts, self._n_actions = robot, tuple(parts), n_actions
        nq, nv = robot.model.nq, robot.model.nv
        qpos, qvel = 0, nq
        # after qpos and qvel: 11 scalars (gravity direction and linear velocity in the torso
        # frame, height, cos, sin of the heading, cos, sin of the oscillator phase), contacts (4),
        # leg outputs / r0 (4), the gait encoding (8), the previous action
        scalars = nq + nv
        contacts, legs, encoding, action = scalars + 11, scalars + 15, scalars + 19, scalars + 27
        self._buffer = np.zeros(action + n_actions)
        self._qpos_qvel = self._buffer[qpos:scalars]
        # The scalars and the contacts (True as 1.0), 15 doubles, written by struct into the
        # buffer's bytes: the same IEEE doubles as numpy's assignment of a tuple and of the bool
        # array, without numpy's sequence discovery and casting (0.72 against 0.98 us; in the
        # env's step, timed as bench_env times it, about 0.7% of the step)
        self._bytes = memoryview(self._buffer).cast("B")
        self._values_at = scalars * self._buffer.itemsize
        self._write_values = struct.Struct("=15d")
        self._legs = self._buffer[legs : legs + 4]
        self._encoding = self._buffer[encoding : encoding + 8]
        self._action = self._buffer[action:]
        ang_vel = qvel + robot.root_dof + 3
        rows = {
            "gravity_in_torso": range(scalars, scalars + 3),
            "torso_linear_velocity": range(scalars + 3, scalars + 6),
            "torso_angular_velocity": range(ang_vel, ang_vel + 3),
            "torso_height": range(scalars + 6, scalars + 7),
            "heading_cos_sin": range(scalars + 7, scalars + 9),
            "hip_angles": qpos + robot.joint_qpos_ids[:4],
            "knee_angles": qpos + robot.joint_qpos_ids[4:],
            "hip_velocities": qvel + robot.joint_dof_ids[:4],
            "knee_velocities": qvel + robot.joint_dof_ids[4:],
            "foot_contacts": range(contacts, contacts + 4),
            "oscillator_phase_cos_sin": range(scalars + 9, scalars + 11),
            "leg_outputs": range(legs, legs + 4),
            "gait_encoding": range(encoding, encoding + 8),
            "previous_action": range(action, action + n_actions),
        }
        names = [name for name, _ in self._parts] + ["previous_action"]
        self._gather = np.concatenate([np.asarray(rows[name]) for name in names]).astype(np.intp)

    def __getstate__(self) -> dict:
        # views into data and into the buffer: rebuild them (pickling would turn them into copies)
        return {
            "robot": self._robot,
            "parts": self._parts,
            "n_actions": self._n_actions,
            "buffer": self._buffer,
        }

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["robot"], state["parts"], state["n_actions"])
        self._buffer[...] = state["buffer"]

    def hold_encoding(self, encoding: np.ndarray) -> None:
        """The gait encoding's rows (8,) from now on (a new episode's or a gait switch's)."""
        self._encoding[...] = encoding

    def observe_body(
        self, obs: np.ndarray, height: float, heading: float, foot_contacts: np.ndarray, action: np.ndarray
    ) -> None:
        """Write the observation now into ``obs`` (float32): the body's rows (direct mode's), then
        the previous action; the arguments are what the caller has already."""
        robot = self._robot
        robot.read_qpos_qvel(self._qpos_qvel)
        # (the phase's two slots unused: direct mode has none)
        values = (
            *robot.gravity_and_velocity_in_body(),
            height,
            math.cos(heading),
            math.sin(heading),
            0.0,
            0.0,
        )
        self._write_values.pack_into(self._bytes, self._values_at, *values, *foot_contacts.tolist())
        self._action[...] = action
        obs[...] = self._buffer[self._gather]

    def observe(
        self,
        obs: np.ndarray,
        height: float,
        heading: float,
        foot_contacts: np.ndarray,
        phase: float,
        legs: np.ndarray,
        r0: float,
        action: np.ndarray,
    ) -> None:
        """Write the observation now into ``obs`` (float32): every row, the gait encoding as held;
        the arguments are what the caller has already."""
        robot = self._robot
        robot.read_qpos_qvel(self._qpos_qvel)
        self._write_values.pack_into(
            self._bytes, self._values_at, *robot.gravity_and_velocity_in_body(),
            height, math.cos(heading), math.sin(heading), math.cos(phase), math.sin(phase),
            *foot_contacts.tolist(),
        )  # fmt: skip
        if r0 == 1.0:  # x / 1.0 is x, and a copy is cheaper
            self._legs[...] = legs
        else:
            np.divide(legs, r0, out=self._legs)
        self._action[...] = action
        obs[...] = self._buffer[self._gather]


__all__ = [
    "DIRECT_OBSERVATION_PARTS",
    "OBSERVATION_PARTS",
    "OBSERVATION_SLICES",
    "ObservationSources",
    "cos_sin_columns",
    "gait_encoding",
]
