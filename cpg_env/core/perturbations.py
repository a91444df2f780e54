"""Perturbations as env settings: kicks on the torso (:class:`PushSettings`) and the wrong body
(:class:`cpg_env.core.body.BodySettings`), each drawn only from the env's ``np_random``, and
undone at the next reset.

The settings are frozen values, checked when made, as the rest of
:mod:`cpg_env.core.env_config`. The env holds one :class:`Perturbations`, which turns them into
one episode's kicks, body, servo delay and observation noise. With neither setting given it draws
nothing and changes nothing, so the rollouts stay bit-identical to an env without it.

Kicks change the torso's world xy velocity, as legged_gym's ``push_robots`` does (which sets it
to a random value; here a random or scheduled change is added, so a kick is an impulse whatever
the robot was doing): adding ``dv`` to the free joint's linear velocity moves every body of the
tree by ``dv``, so the robot's linear momentum changes by ``total mass * dv``
(``info["push_impulse_ns"]``), whatever the body's mass this episode.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cpg_env.core.body import (
    BodyParts,
    BodySettings,
    HipLatency,
    ModelChanges,
    ObservationNoise,
    apply_body,
    draw_body,
)
from cpg_env.core.checks import dataclass_from
from cpg_env.core.ranges import Range, draw, finite_value, is_pair, value_range
from cpg_env.core.robot import GhostDog

_EPS_S = 1e-9
"""Slack on times: a kick at t is due at the control step that starts at t, despite rounding."""


# --- pushes ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Kick:
    """At ``time_s`` into the episode, add ``dv_xy_m_s`` to the torso's world xy velocity."""

    time_s: float
    """When, in s from the reset; applied at the first control step starting at or after it."""
    dv_xy_m_s: tuple[float, float]
    """The world x, y velocity change, m/s (the impulse is the robot's total mass times it)."""

    def __post_init__(self) -> None:
        time_s = finite_value("Kick.time_s", self.time_s, "a finite time >= 0 in s")
        if time_s < 0.0:
            raise ValueError(f"Kick.time_s must be a finite time >= 0 in s, got {self.time_s!r}")
        dv = self.dv_xy_m_s
        what = "a pair (dv_x, dv_y) of finite velocities in m/s"
        if not is_pair(dv):
            raise ValueError(f"Kick.dv_xy_m_s must be {what}, got {dv!r}")
        object.__setattr__(self, "time_s", time_s)
        object.__setattr__(self, "dv_xy_m_s", tuple(finite_value("Kick.dv_xy_m_s", v, what) for v in dv))


@dataclass(frozen=True)
class PushSettings:
    """Kicks on the torso: a schedule (``kicks``), or random ones (``interval_s`` and ``size_m_s``,
    each a (low, high) range or one number, kept as a (low, high) pair).

    Random kicks, as legged_gym's ``push_robots`` (which sets the velocity; these add to it): each of a size drawn from ``size_m_s`` in a
    horizontal direction drawn uniformly, the next one a drawn ``interval_s`` later; the first at
    ``first_s`` (None: one drawn interval after the reset). Given as this class or a plain
    mapping of its fields, e.g. ``{"kicks": [{"time_s": 4, "dv_xy_m_s": [0, 1]}]}`` or
    ``{"interval_s": [2, 4], "size_m_s": [0.5, 1.0], "first_s": 4}``.
    """

    kicks: tuple[Kick, ...] = ()
    """Scheduled kicks, times increasing (``Kick`` or mappings of its fields)."""
    interval_s: float | Range | None = None
    """Random kicks: seconds between kicks, a (low, high) range with low > 0, or one number."""
    size_m_s: float | Range | None = None
    """Random kicks: the velocity change's size in m/s, a (low, high) range >= 0, or one number."""
    first_s: float | None = None
    """Random kicks: the first one's time in s (None: one drawn interval after the reset)."""

    def __post_init__(self) -> None:
        kicks = self.kicks
        if isinstance(kicks, str | bytes | Mapping) or not isinstance(kicks, Sequence):
            raise ValueError(
                f"PushSettings.kicks must be a list of kicks such as [{{'time_s': 4, 'dv_xy_m_s': [0, 1]}}], got {kicks!r}"
            )
        kicks = tuple(dataclass_from("PushSettings.kicks entry", k, Kick) for k in kicks)
        for before, after in itertools.pairwise(kicks):
            if not after.time_s > before.time_s:
                raise ValueError(
                    f"PushSettings.kicks times must increase, got {after.time_s!r} after {before.time_s!r}"
                )
        object.__setattr__(self, "kicks", kicks)
        random = (self.interval_s, self.size_m_s)
        if kicks and any(v is not None for v in random):
            raise ValueError(
                "PushSettings takes either a schedule (kicks) or random kicks (interval_s, size_m_s), "
                f"not both; got kicks={kicks!r}, interval_s={self.interval_s!r}, size_m_s={self.size_m_s!r}"
            )
        if not kicks:
            if None in random:
                raise ValueError(
                    "PushSettings needs kicks, or both interval_s and size_m_s for random kicks; got "
                    f"interval_s={self.interval_s!r}, size_m_s={self.size_m_s!r}"
                )
            object.__setattr__(
                self,
                "interval_s",
                value_range("PushSettings.interval_s", self.interval_s, 0.0, open_low=True),
            )
            object.__setattr__(self, "size_m_s", value_range("PushSettings.size_m_s", self.size_m_s, 0.0))
        if self.first_s is not None:
            if kicks:
                raise ValueError(
                    f"PushSettings.first_s={self.first_s!r} is for random kicks; a schedule's kicks give their own times"
                )
            first = finite_value("PushSettings.first_s", self.first_s, "a finite time >= 0 in s or None")
            if first < 0.0:
                raise ValueError(
                    f"PushSettings.first_s must be a finite time >= 0 in s or None, got {self.first_s!r}"
                )
            object.__setattr__(self, "first_s", first)


class PushPlan:
    """One episode's kicks: :meth:`due` gives the velocity change of a control step starting at t."""

    def __init__(self, settings: PushSettings, np_random: np.random.Generator) -> None:
        self.settings, self._rng = settings, np_random
        self._next = 0  # the schedule's next kick
        if not settings.kicks:
            first = settings.first_s
            self._next_time_s = draw(np_random, settings.interval_s) if first is None else first

    def due(self, t_s: float) -> np.ndarray | None:
        """The sum of the kicks due by ``t_s`` not yet given (m/s, (2,)), or None if there are none."""
        dv = None
        kicks = self.settings.kicks
        if kicks:
            while self._next < len(kicks) and kicks[self._next].time_s <= t_s + _EPS_S:
                dv = (0.0 if dv is None else dv) + np.asarray(kicks[self._next].dv_xy_m_s)
                self._next += 1
            return dv
        while self._next_time_s <= t_s + _EPS_S:
            size = draw(self._rng, self.settings.size_m_s)
            angle = float(self._rng.uniform(0.0, 2.0 * math.pi))
            dv = (0.0 if dv is None else dv) + size * np.array([math.cos(angle), math.sin(angle)])
            self._next_time_s += draw(self._rng, self.settings.interval_s)
        return dv


def kick_torso(robot: GhostDog, dv_xy_m_s: np.ndarray) -> None:
    """Add ``dv_xy_m_s`` to the torso's world xy velocity (the free joint's, so the whole robot's)."""
    dof = robot.root_dof
    robot.data.qvel[dof : dof + 2] += dv_xy_m_s


# --- one episode ----------------------------------------------------------------------------


def episode_settings(
    options: Mapping[str, Any], config: Any
) -> tuple[PushSettings | None, BodySettings | None]:
    """An episode's pushes and body: ``reset``'s options where given (checked), else ``config``'s."""
    pushes = settings_from("pushes option", options.get("pushes"), PushSettings) or config.pushes
    body = settings_from("body option", options.get("body"), BodySettings) or config.body
    return pushes, body


class Perturbations:
    """What the env asks each episode: the kicks due, the servo delay, the observation noise and
    what ``info`` reports; built once per env, started at every reset.

    Off (neither setting) it draws nothing and hands back the hip targets as they are.
    """

    def __init__(self, robot: GhostDog, observation_parts: Sequence[tuple[str, int]]) -> None:
        self.robot = robot
        self._parts = tuple(observation_parts)
        self._changes: ModelChanges | None = None  # made when a body first changes the model
        self._body_parts = BodyParts.of(robot)
        self._start(None, None, None)

    def _start(
        self,
        pushes: PushPlan | None,
        body: dict[str, float] | None,
        latency: HipLatency | None,
        changes_model: bool = False,
    ) -> None:
        self.pushes, self.body_values, self.latency = pushes, body, latency
        self.noise: ObservationNoise | None = None
        self._dv = np.zeros(2)
        self.active = pushes is not None or body is not None
        self.changes_model = changes_model
        """Whether this episode's body is written into the model (not only a servo delay or noise)."""

    def restore(self) -> None:
        """Undo the last episode's body (call before the physics is reset)."""
        if self._changes is not None:
            self._changes.undo()

    def start(
        self,
        pushes: PushSettings | None,
        body: BodySettings | None,
        np_random: np.random.Generator,
    ) -> bool:
        """Draw this episode's body and kicks, and write the body into the model; whether the
        model changed (then the caller recomputes the physics' derived state)."""
        if body is None:
            self._start(None if pushes is None else PushPlan(pushes, np_random), None, None)
            return False
        noise = (
            None if body.observation_noise is None else ObservationNoise(body.observation_noise, self._parts)
        )
        values = draw_body(body, np_random)
        model = self.robot.model
        changes_model = any(not name.startswith("latency") for name in values)
        if changes_model:
            if self._changes is None:
                self._changes = ModelChanges(model)
            self._changes.apply(lambda m: apply_body(m, self._body_parts, values))
        latency = None
        if "latency_s" in values:
            n_steps = round(values["latency_s"] / model.opt.timestep)
            values["latency_s"] = n_steps * float(model.opt.timestep)  # what the servos get
            if n_steps:
                latency = HipLatency(n_steps, self.robot.data.ctrl[self.robot.hip_actuator_ids])
        self._start(None if pushes is None else PushPlan(pushes, np_random), values, latency, changes_model)
        self.noise = noise
        return changes_model

    def kick(self, t_s: float) -> None:
        """Give the kicks due at a control step starting at ``t_s``."""
        dv = self.due_kick(t_s)
        if dv is not None:
            kick_torso(self.robot, dv)

    def due_kick(self, t_s: float) -> np.ndarray | None:
        """The velocity change due at a control step starting at ``t_s`` (m/s, (2,), or None),
        noted for :meth:`info` but not given: :meth:`kick` gives it to the robot's MjData, and the
        vector env to its batch's state row."""
        if self.pushes is None:
            return None
        dv = self.pushes.due(t_s)
        self._dv = np.zeros(2) if dv is None else dv
        return dv

    def delayed(self, hip_targets_rad: np.ndarray) -> np.ndarray:
        """The hip targets as the servos get them this step."""
        return hip_targets_rad if self.latency is None else self.latency(hip_targets_rad)

    def add_noise(self, obs: np.ndarray, np_random: np.random.Generator) -> None:
        """Add this episode's observation noise to ``obs`` in place (nothing when there is none)."""
        if self.noise is not None:
            self.noise(obs, np_random)

    def info(self) -> dict[str, Any]:
        """``push_dv`` and ``push_impulse_ns`` (this step's kick, zeros when none) with pushes on, and
        ``body`` (the episode's drawn values) with a body on; nothing when both are off."""
        info: dict[str, Any] = {}
        if self.pushes is not None:
            info["push_dv"] = self._dv.copy()
            info["push_impulse_ns"] = self.robot.total_mass_kg * self._dv
        if self.body_values is not None:
            info["body"] = self.body_values | {"total_mass_kg": self.robot.total_mass_kg}
        return info


def settings_from(name: str, value: object, cls: type) -> Any:
    """``value`` as a ``cls`` (None stays None, a plain mapping gives its fields)."""
    return None if value is None else dataclass_from(name, value, cls)


__all__ = [
    "Kick",
    "Perturbations",
    "PushPlan",
    "PushSettings",
    "episode_settings",
    "kick_torso",
    "settings_from",
]
