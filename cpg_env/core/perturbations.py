"""Perturbations as env settings: kicks on the torso (:class:`PushSettings`) and the wrong body
(:class:`BodySettings`), each drawn only from the env's ``np_random``, and undone at the next reset.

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import mujoco
import numpy as np

from cpg_env.core.checks import dataclass_from, is_real_number
from cpg_env.core.gaits import LEGS
from cpg_env.core.ghostdog_model import TORSO_BODY
from cpg_env.core.observation import DIRECT_OBSERVATION_PARTS, OBSERVATION_PARTS
from cpg_env.core.robot import GhostDog

Range = tuple[float, float]
"""A (low, high) range a value is drawn from, uniformly; low == high is that value, drawn without
using the generator."""

_EPS_S = 1e-9
"""Slack on times: a kick at t is due at the control step that starts at t, despite rounding."""


# --- checking -------------------------------------------------------------------------------


def _finite(where: str, value: object, what: str) -> float:
    if not (is_real_number(value) and math.isfinite(value)):
        raise ValueError(f"{where} must be {what}, got {value!r}")
    return float(value)


def _range(where: str, value: object, low_bound: float, *, open_low: bool = False) -> Range:
    """``value`` (a number, or a (low, high) pair) as a checked range within [low_bound, inf)
    (or (low_bound, inf) with ``open_low``), or a ValueError naming it and the valid range."""
    bound = f"({low_bound:g}, inf)" if open_low else f"[{low_bound:g}, inf)"
    what = "a number or a (low, high) pair of finite numbers" + (
        f" in {bound}" if low_bound > -math.inf else ""
    )
    if is_real_number(value):
        pair = (value, value)
    elif _is_pair(value):
        pair = tuple(value)
    else:
        raise ValueError(f"{where} must be {what}, got {value!r}")
    if not all(is_real_number(v) and math.isfinite(v) for v in pair):
        raise ValueError(f"{where} must be {what}, got {value!r}")
    low, high = (float(v) for v in pair)
    for v in (low, high):
        if v < low_bound or (open_low and v == low_bound):
            raise ValueError(f"{where} must be {what}, got {value!r}: {v!r} lies outside {bound}")
    if low > high:
        raise ValueError(
            f"{where} must be {what} with low <= high, got {value!r}: low {low!r} > high {high!r}"
        )
    return low, high


def _is_pair(value: object) -> bool:
    return isinstance(value, Sequence) and not isinstance(value, str | bytes) and len(value) == 2


def draw(np_random: np.random.Generator, bounds: Range) -> float:
    """A uniform draw from ``bounds``; a fixed value (low == high) is returned without a draw, so
    fixed settings leave the episode's other draws where they were."""
    low, high = bounds
    return low if low == high else float(np_random.uniform(low, high))


# --- pushes ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Kick:
    """At ``time_s`` into the episode, add ``dv_xy_m_s`` to the torso's world xy velocity."""

    time_s: float
    """When, in s from the reset; applied at the first control step starting at or after it."""
    dv_xy_m_s: tuple[float, float]
    """The world x, y velocity change, m/s (the impulse is the robot's total mass times it)."""

    def __post_init__(self) -> None:
        time_s = _finite("Kick.time_s", self.time_s, "a finite time >= 0 in s")
        if time_s < 0.0:
            raise ValueError(f"Kick.time_s must be a finite time >= 0 in s, got {self.time_s!r}")
        dv = self.dv_xy_m_s
        what = "a pair (dv_x, dv_y) of finite velocities in m/s"
        if not _is_pair(dv):
            raise ValueError(f"Kick.dv_xy_m_s must be {what}, got {dv!r}")
        object.__setattr__(self, "time_s", time_s)
        object.__setattr__(self, "dv_xy_m_s", tuple(_finite("Kick.dv_xy_m_s", v, what) for v in dv))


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
                self, "interval_s", _range("PushSettings.interval_s", self.interval_s, 0.0, open_low=True)
            )
            object.__setattr__(self, "size_m_s", _range("PushSettings.size_m_s", self.size_m_s, 0.0))
        if self.first_s is not None:
            if kicks:
                raise ValueError(
                    f"PushSettings.first_s={self.first_s!r} is for random kicks; a schedule's kicks give their own times"
                )
            first = _finite("PushSettings.first_s", self.first_s, "a finite time >= 0 in s or None")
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


# --- the wrong body -------------------------------------------------------------------------


@dataclass(frozen=True)
class BodySettings:
    """The wrong body, drawn at reset: each field a (low, high) range (or one number), None the
    model's own; each range is kept as a (low, high) pair. Scales multiply the model's values;
    every change is undone at the next reset.

    Given as this class or a plain mapping of its fields, e.g. ``{"mass_scale": [0.7, 1.3],
    "latency_s": 0.02, "observation_noise": {"torso_angular_velocity": 0.1}}``.
    """

    mass_scale: float | Range | None = None
    """Every body's mass and inertia times this (so the total mass too), > 0."""
    com_offset_m: float | Range | tuple[float | Range, float | Range, float | Range] | None = None
    """The torso's centre of mass moved by this, in its own frame, m: one range for each of x, y
    and z, or one range for all three."""
    friction_scale: float | Range | None = None
    """The feet's sliding friction times this, > 0; the feet's friction then decides their
    contacts (MuJoCo would otherwise take the larger of foot and floor)."""
    knee_stiffness_scale: float | Range | None = None
    """The knee springs' stiffness times this, >= 0."""
    knee_damping_scale: float | Range | None = None
    """The knees' damping times this, >= 0."""
    hip_gain_scale: float | Range | None = None
    """The hip servos' kp and kv times this, > 0 (a weaker or stronger servo, same time constant)."""
    latency_s: float | Range | None = None
    """How late the hip targets reach the servos, s >= 0, rounded to whole physics steps (the
    servos hold the stand's targets until the first arrive; ``info["hip_targets"]`` stays the
    commanded ones, and ``info["body"]["latency_s"]`` is the rounded delay)."""
    observation_noise: float | dict[str, float] | None = None
    """Gaussian noise on the observation, drawn each step: one std for every sensed part (rows of
    :data:`DIRECT_OBSERVATION_PARTS`), or a std per part name of :data:`OBSERVATION_PARTS`."""

    def __post_init__(self) -> None:
        bounds = {
            "mass_scale": (0.0, True),
            "friction_scale": (0.0, True),
            "knee_stiffness_scale": (0.0, False),
            "knee_damping_scale": (0.0, False),
            "hip_gain_scale": (0.0, True),
            "latency_s": (0.0, False),
        }
        for name, (low, open_low) in bounds.items():
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _range(f"BodySettings.{name}", value, low, open_low=open_low))
        if self.com_offset_m is not None:
            object.__setattr__(self, "com_offset_m", _com_ranges(self.com_offset_m))
        if self.observation_noise is not None:
            object.__setattr__(self, "observation_noise", _noise_stds(self.observation_noise))


def _com_ranges(value: object) -> tuple[Range, Range, Range]:
    where = "BodySettings.com_offset_m"
    if isinstance(value, Sequence) and not isinstance(value, str | bytes) and len(value) == 3:
        return tuple(_range(f"{where}[{axis}]", v, -math.inf) for axis, v in zip("xyz", value, strict=True))
    if is_real_number(value) or (_is_pair(value) and all(map(is_real_number, value))):
        one = _range(where, value, -math.inf)
        return one, one, one
    raise ValueError(
        f"{where} must be one offset range in m for all of x, y and z (a number or a (low, high) "
        f"pair), or three of them (x, y, z), got {value!r}"
    )


def _noise_stds(value: object) -> float | dict[str, float]:
    where, what = "BodySettings.observation_noise", "a finite std >= 0"
    valid = [name for name, _ in OBSERVATION_PARTS]
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(valid))
        if unknown:
            raise ValueError(f"{where}: unknown observation parts {unknown}; valid parts are {valid}")
        stds = {name: _finite(f"{where}[{name!r}]", std, what) for name, std in value.items()}
        negative = {name: std for name, std in stds.items() if std < 0.0}
        if negative:
            raise ValueError(f"{where}: stds must be finite and >= 0, got {negative}")
        return stds
    std = _finite(where, value, f"{what}, or a mapping of observation part names {valid} to stds")
    if std < 0.0:
        raise ValueError(f"{where} must be a finite std >= 0, got {value!r}")
    return std


class ModelChanges:
    """A change to the model, its derived constants brought up to date, and its undoing.

    Changing a mass needs ``mj_setConst`` (the total and subtree masses, the constraint
    regularisers, ``stat.meaninertia``...), so instead of listing what that writes, every array of
    the model is compared before and after the change, and the undoing puts back exactly the
    elements that moved (what else changes the model between episodes is left as it is).
    """

    _STAT = ("center", "extent", "meaninertia", "meanmass", "meansize")

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self._names = [
            name
            for name in dir(model)
            if not name.startswith("_") and isinstance(getattr(model, name), np.ndarray)
        ]
        self._scratch = mujoco.MjData(model)  # mj_setConst runs the model at qpos0 in a data of its own
        self._undo: list[tuple[str, np.ndarray, np.ndarray]] = []
        self._undo_stat: dict[str, np.ndarray] = {}

    def apply(self, change: Callable[[mujoco.MjModel], None]) -> None:
        """Run ``change`` on the model and ``mj_setConst``; note what moved, to undo it."""
        model = self.model
        before = {name: getattr(model, name).copy() for name in self._names}
        stat_before = {name: np.copy(getattr(model.stat, name)) for name in self._STAT}
        change(model)
        mujoco.mj_setConst(model, self._scratch)
        self._undo = [
            (name, moved, old[moved])
            for name, old in before.items()
            if (moved := getattr(model, name) != old).any()
        ]
        self._undo_stat = {
            name: old
            for name, old in stat_before.items()
            if not np.array_equal(getattr(model.stat, name), old)
        }

    def undo(self) -> None:
        """Put back every element the last change moved (bit for bit), once."""
        for name, moved, old in self._undo:
            getattr(self.model, name)[moved] = old
        for name, old in self._undo_stat.items():
            setattr(self.model.stat, name, old)
        self._undo, self._undo_stat = [], {}


@dataclass(frozen=True)
class _BodyParts:
    """The model addresses a body changes."""

    torso: int
    feet: np.ndarray
    ground_priority: int
    knee_joints: np.ndarray
    knee_dofs: np.ndarray
    hip_actuators: np.ndarray

    @classmethod
    def of(cls, robot: GhostDog) -> _BodyParts:
        model = robot.model
        joint, geom = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_GEOM
        knees = np.array([mujoco.mj_name2id(model, joint, f"{leg}_knee") for leg in LEGS])
        return cls(
            torso=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY),
            feet=np.array([mujoco.mj_name2id(model, geom, f"{leg}_foot") for leg in LEGS]),
            ground_priority=int(model.geom_priority.max()),
            knee_joints=knees,
            knee_dofs=model.jnt_dofadr[knees].copy(),
            hip_actuators=robot.hip_actuator_ids,
        )


def draw_body(settings: BodySettings, np_random: np.random.Generator) -> dict[str, float]:
    """One episode's body values by name (only those ``settings`` gives), in field order."""
    values: dict[str, float] = {}
    for f in fields(BodySettings):
        bounds = getattr(settings, f.name)
        if bounds is None or f.name == "observation_noise":
            continue
        if f.name == "com_offset_m":
            for axis, axis_bounds in zip("xyz", bounds, strict=True):
                values[f"com_offset_{axis}_m"] = draw(np_random, axis_bounds)
        else:
            values[f.name] = draw(np_random, bounds)
    return values


def apply_body(model: mujoco.MjModel, parts: _BodyParts, values: Mapping[str, float]) -> None:
    """Write a drawn body into the model (on its nominal values: restore first)."""
    if "mass_scale" in values:
        model.body_mass[1:] *= values["mass_scale"]
        model.body_inertia[1:] *= values["mass_scale"]
    if "com_offset_x_m" in values:
        model.body_ipos[parts.torso] += [values[f"com_offset_{axis}_m"] for axis in "xyz"]
    if "friction_scale" in values:
        model.geom_friction[parts.feet, 0] *= values["friction_scale"]
        # above every other geom's: the feet's own friction decides their contacts
        model.geom_priority[parts.feet] = parts.ground_priority + 1
    if "knee_stiffness_scale" in values:
        model.jnt_stiffness[parts.knee_joints] *= values["knee_stiffness_scale"]
    if "knee_damping_scale" in values:
        model.dof_damping[parts.knee_dofs] *= values["knee_damping_scale"]
    if "hip_gain_scale" in values:
        # a position servo: force = kp * ctrl - kp * q - kv * qdot
        model.actuator_gainprm[parts.hip_actuators, 0] *= values["hip_gain_scale"]
        model.actuator_biasprm[parts.hip_actuators, 1:3] *= values["hip_gain_scale"]


class HipLatency:
    """Hip targets delayed by a whole number of physics steps: a FIFO of the last ``n_steps`` rows."""

    def __init__(self, n_steps: int, held_rad: np.ndarray) -> None:
        self.n_steps = n_steps
        self._pending = np.tile(np.asarray(held_rad, dtype=float), (n_steps, 1))
        """The targets not yet applied, oldest first; the servos' held targets to begin with."""

    def __call__(self, targets_rad: np.ndarray) -> np.ndarray:
        """The rows the servos get at these physics steps, (n, 4): the targets of ``n_steps`` earlier."""
        stream = np.concatenate([self._pending, targets_rad])
        n = len(targets_rad)
        self._pending = stream[n:]
        return stream[:n]


class ObservationNoise:
    """Gaussian noise on given observation rows, drawn from the env's generator each call."""

    def __init__(self, stds: float | Mapping[str, float], parts: Sequence[tuple[str, int]]) -> None:
        names = [name for name, _ in parts]
        if isinstance(stds, Mapping):
            missing = sorted(set(stds) - set(names))
            if missing:
                raise ValueError(
                    f"BodySettings.observation_noise names parts {missing} this env does not observe; "
                    f"its parts are {names}"
                )
            per_part = dict(stds)
        else:
            sensed = {name for name, _ in DIRECT_OBSERVATION_PARTS}
            per_part = {name: stds for name in names if name in sensed}
        std = np.concatenate([np.full(size, per_part.get(name, 0.0)) for name, size in parts])
        self.rows = np.flatnonzero(std > 0.0)
        self.std = std[self.rows]

    def __call__(self, obs: np.ndarray, np_random: np.random.Generator) -> None:
        """Add the noise to ``obs`` in place."""
        if len(self.rows):
            obs[self.rows] += self.std * np_random.standard_normal(len(self.rows))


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
        self._body_parts = _BodyParts.of(robot)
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
    "BodySettings",
    "HipLatency",
    "Kick",
    "ModelChanges",
    "ObservationNoise",
    "Perturbations",
    "PushPlan",
    "PushSettings",
    "Range",
    "apply_body",
    "draw",
    "draw_body",
    "episode_settings",
    "kick_torso",
    "settings_from",
]
