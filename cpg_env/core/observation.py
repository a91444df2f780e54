"""The observation's rows: their parts by name, and the fast gather that fills them each step."""

from __future__ import annotations

import math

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
    """Observation rows 0-37 (see :class:`cpg_env.core.env.CPGQuadEnv`), from as few numpy calls as possible.

    One float64 buffer holds qpos and qvel (one ``mj_getState``), the step's scalars and the
    contacts and leg outputs; the rows are one gather from it.
    """

    def __init__(self, robot: GhostDog) -> None:
        self._robot = robot
        nq, nv = robot.model.nq, robot.model.nv
        qpos, qvel = 0, nq
        # after qpos and qvel: 11 scalars (gravity direction and linear velocity in the torso
        # frame, height, cos, sin of the heading, cos, sin of the oscillator phase), contacts (4),
        # leg outputs / r0 (4)
        scalars = nq + nv
        contacts, legs = scalars + 11, scalars + 15
        self._buffer = np.zeros(legs + 4)
        self._qpos_qvel = self._buffer[qpos:scalars]
        self._scalars = self._buffer[scalars : scalars + 11]
        self._contacts = self._buffer[contacts : contacts + 4]
        self._legs = self._buffer[legs : legs + 4]
        ang_vel = qvel + robot.root_dof + 3
        rows = [
            range(scalars, scalars + 6),  # 0-5 gravity direction, linear velocity (torso frame)
            range(ang_vel, ang_vel + 3),  # 6-8 angular velocity (torso frame)
            range(scalars + 6, scalars + 9),  # 9-11 height, cos, sin of the heading
            qpos + robot.joint_qpos_ids,  # 12-19 hip and knee angles
            qvel + robot.joint_dof_ids,  # 20-27 hip and knee velocities
            range(contacts, contacts + 4),  # 28-31 foot contacts
            range(scalars + 9, scalars + 11),  # 32-33 cos, sin of the oscillator phase
            range(legs, legs + 4),  # 34-37 leg outputs / r0
        ]
        self._gather = np.concatenate([np.asarray(r) for r in rows]).astype(np.intp)
        self._gather_body = self._gather[:32]  # rows 0-31: what direct mode observes

    def __getstate__(self) -> dict:
        # views into data and into the buffer: rebuild them (pickling would turn them into copies)
        return {"robot": self._robot}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["robot"])

    def read_body(self, height: float, heading: float, foot_contacts: np.ndarray) -> np.ndarray:
        """Rows 0-31 now (the body's, without the rhythm's), (32,) float64."""
        robot = self._robot
        robot.read_qpos_qvel(self._qpos_qvel)
        self._scalars[:9] = (
            *robot.gravity_and_velocity_in_body(),
            height,
            math.cos(heading),
            math.sin(heading),
        )
        self._contacts[...] = foot_contacts
        return self._buffer[self._gather_body]

    def read(
        self,
        height: float,
        heading: float,
        foot_contacts: np.ndarray,
        phase: float,
        legs: np.ndarray,
        r0: float,
    ) -> np.ndarray:
        """Rows 0-37 now, (38,) float64; the arguments are what the caller has already."""
        robot = self._robot
        robot.read_qpos_qvel(self._qpos_qvel)
        self._scalars[:] = (
            *robot.gravity_and_velocity_in_body(),
            height, math.cos(heading), math.sin(heading), math.cos(phase), math.sin(phase),
        )  # fmt: skip
        self._contacts[...] = foot_contacts
        if r0 == 1.0:  # x / 1.0 is x, and a copy is cheaper
            self._legs[...] = legs
        else:
            np.divide(legs, r0, out=self._legs)
        return self._buffer[self._gather]


__all__ = [
    "DIRECT_OBSERVATION_PARTS",
    "OBSERVATION_PARTS",
    "OBSERVATION_SLICES",
    "ObservationSources",
    "cos_sin_columns",
    "gait_encoding",
]
