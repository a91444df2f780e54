"""The perturbations and terrain of :class:`cpg_env.core.vector_env.CPGQuadVectorEnv`'s envs on its
batched step: each env's kicks, servo delay, observation noise and ground height, from that env's
own :class:`cpg_env.core.perturbations.Perturbations` and :class:`cpg_env.core.terrain.Ground`, at
the points of the step where :class:`cpg_env.core.env.CPGQuadEnv` applies them, so that env i stays
bit-identical to the single env.

The episode's body and ground are already in each env's own MjModel (its ``reset`` draws them), so
the batch runs every robot on its own model (:meth:`GhostDogBatch.use_robot_models`). Envs whose
episode has none of a kind cost nothing for it: each step loops only over the envs that have it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cpg_env.core.batched import GhostDogBatch
from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.vector_conventions import add_columns

PUSH_INFO_KEYS = ("push_dv", "push_impulse_ns")
"""The step info keys of an episode with pushes (the kick given at that step, zeros if none)."""


class VectorPerturbations:
    """Which envs' episodes have kicks, a servo delay, observation noise or terrain, and those
    applied to the batch's rows, each from the env's own objects and generator."""

    def __init__(self, bases: Sequence[CPGQuadEnv], physics: GhostDogBatch) -> None:
        self._bases, self._physics = tuple(bases), physics
        n = len(bases)
        self._root_dof = bases[0].robot.root_dof
        self._terrain = [i for i, base in enumerate(bases) if base.terrain is not None]
        self._pushed = np.zeros(n, dtype=bool)
        self._delayed = np.zeros(n, dtype=bool)
        self._noisy = np.zeros(n, dtype=bool)
        self._model_changed = np.zeros(n, dtype=bool)  # by the episode's body, undone at the next reset
        self._push_rows: list[int] = []
        self._delay_rows: list[int] = []
        self._noise_rows: list[int] = []
        self._push_info = {key: np.zeros((n, 2)) for key in PUSH_INFO_KEYS}
        self.any = bool(self._terrain)
        """Whether any env's episode has a perturbation or terrain (else the step skips this)."""

    def start(self, i: int) -> None:
        """Take env i's episode, after its reset; the batch runs on the robots' own models again
        if the reset changed env i's (its ground is laid afresh, or a body was drawn or undone)."""
        base = self._bases[i]
        perturbations = base.perturbations
        self._pushed[i] = perturbations.pushes is not None
        self._delayed[i] = perturbations.latency is not None
        self._noisy[i] = perturbations.noise is not None
        if base.terrain is not None or perturbations.changes_model or self._model_changed[i]:
            self._physics.use_robot_models()
        self._model_changed[i] = perturbations.changes_model
        self._push_rows = np.flatnonzero(self._pushed).tolist()
        self._delay_rows = np.flatnonzero(self._delayed).tolist()
        self._noise_rows = np.flatnonzero(self._noisy).tolist()
        self.any = bool(self._terrain or self._push_rows or self._delay_rows or self._noise_rows)

    def kick(self, t_s: np.ndarray, stepped: np.ndarray) -> None:
        """Give each stepped env the kicks due at its step's start ``t_s[i]``, into its batch row
        (the single env adds them to its MjData's free-joint velocity before simulating)."""
        qvel, dof = self._physics.qvel, self._root_dof
        for i in self._push_rows:
            if not stepped[i]:
                continue
            perturbations = self._bases[i].perturbations
            dv = perturbations.due_kick(float(t_s[i]))
            if dv is not None:
                qvel[i, dof : dof + 2] += dv
            info = perturbations.info()
            for key in PUSH_INFO_KEYS:
                self._push_info[key][i] = info[key]

    def delayed(self, targets_rad: np.ndarray) -> np.ndarray:
        """The hip targets (N, n_substeps, 4) as each env's servos get them: a delayed env's rows
        through its own delay line, the others' as they are (the same array if none is delayed)."""
        if not self._delay_rows:
            return targets_rad
        servo = np.array(targets_rad)
        for i in self._delay_rows:
            servo[i] = self._bases[i].perturbations.delayed(targets_rad[i])
        return servo

    def heights(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Each torso's height above the ground under it (world z where the env has no terrain)."""
        for i in self._terrain:
            z[i] = self._bases[i].ground.height_above(x[i], y[i], z[i])
        return z

    def add_noise(self, obs: np.ndarray, fine: np.ndarray) -> None:
        """Add each noisy env's observation noise to its row of ``obs``, from its own ``np_random``
        (as the single env's observation, which a non-finite step does not make)."""
        for i in self._noise_rows:
            if fine[i]:
                base = self._bases[i]
                base.perturbations.add_noise(obs[i], base.np_random)

    def add_infos(self, infos: dict[str, Any], present: np.ndarray) -> dict[str, Any]:
        """``infos`` with this step's kicks (``push_dv``, ``push_impulse_ns``) for the present
        envs whose episode has pushes."""
        if self._push_rows:
            infos = add_columns(infos, self._push_info, present & self._pushed)
        return infos


__all__ = ["PUSH_INFO_KEYS", "VectorPerturbations"]
