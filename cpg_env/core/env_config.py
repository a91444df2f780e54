"""The environment's settings: one frozen dataclass that :class:`cpg_env.core.env.CPGQuadEnv` takes and
that a training config (:class:`agents.config.EnvConfig`) extends, so each default is written once.

Every field is checked here, when the settings are made, with an error that names the bad value
and the valid ones; the env only adds what needs its MuJoCo model (``control_dt`` against the
physics timestep).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, Literal

import numpy as np

from cpg_env.core.body import BodySettings
from cpg_env.core.checks import dataclass_from, is_real_number, real_number
from cpg_env.core.cpg import (
    MAX_FREQUENCY_HZ,
    ZERO_LAG_MODES,
    ZeroLagMode,
    check_frequency,
    check_g,
    check_positive_finite,
)
from cpg_env.core.gaits import GaitSpec, resolve_gait
from cpg_env.core.generators import CPG_STARTS, GENERATORS
from cpg_env.core.mapping import HipMapping
from cpg_env.core.perturbations import PushSettings, settings_from
from cpg_env.core.robot import DEFAULT_XML, HIP_RANGE_RAD, SPINE_RANGE_RAD
from cpg_env.core.terrain import TerrainSettings

ACTION_MODES: tuple[str, ...] = ("residual", "direct")
DEFAULT_CONTROL_DT_S = 0.02
DEFAULT_TIME_LIMIT_S = 20.0
DEFAULT_MAX_EPISODE_STEPS = 1000
"""``CPGQuad-v0``'s registered ``max_episode_steps``: DEFAULT_TIME_LIMIT_S of DEFAULT_CONTROL_DT_S steps."""
R0_RANGE: tuple[float, float] = (1e-3, 1e3)
"""The amplitudes r0 the env takes. The observation holds the leg outputs divided by r0 (float32),
and the cold start's fixed kick y0 = 0.1 over a tiny r0 overflowed it (inf at r0 = 1e-300); hip
targets are scale * r0, and past 1e10 MuJoCo zeroes a servo's target instead of clipping it (at
r0 = 1e300). The range is 1000 times either side of the default, where the tuned scales sit."""
MAX_OFFSET_RAD = HIP_RANGE_RAD[1]
"""The largest ``max_offset_rad``: half the hip range. A larger shift at a residual action of +-1
moves a hip's swing centre past its servo's reach, so the hip stays pinned at the limit."""


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms; each term is in ``info`` as ``reward_<name>``, with its sign."""

    forward: float = 2.0
    """Per m/s of forward (world +x) speed, or the peak of the speed-tracking kernel."""
    healthy: float = 0.5
    """Per control step while not fallen."""
    energy: float = 0.002
    """Per watt of mechanical power sum |tau * qdot| (hips and spine)."""
    action: float = 0.02
    """Per unit of the squared action norm."""
    drift: float = 0.5
    """Per (m/s)^2 of lateral (world y) velocity."""
    yaw: float = 0.5
    """Per rad^2 of heading away from +x."""
    tracking_sigma_m_s: float = 0.25
    """Width of the exp(-(v - v*)^2 / sigma^2) tracking kernel, when ``target_speed`` is set."""
    gait: float = 0.0
    """Per control step, times the feet's footfall score in [-1, 1] against the gait table
    (:class:`cpg_env.core.gait_keeping.FootfallScore`: 1 when every foot lands once a cycle at the
    table's lag). 0 leaves the other terms' rewards exactly as they are."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (is_real_number(value) and math.isfinite(value)):
                raise ValueError(f"RewardWeights.{f.name} must be a finite number, got {value!r}")
        if self.tracking_sigma_m_s <= 0:
            raise ValueError(f"RewardWeights.tracking_sigma_m_s must be > 0, got {self.tracking_sigma_m_s!r}")


@dataclass(frozen=True)
class HealthLimits:
    """When the robot counts as fallen."""

    min_upright: float = 0.5
    """Smallest z of the torso's up axis (1 = upright, 0 = on its side)."""
    min_body_height_m: float = 0.10
    """Lowest torso height."""

    def __post_init__(self) -> None:
        # a nan limit would compare False every step and silently disable the fall check
        for f in fields(self):
            value = getattr(self, f.name)
            if not (is_real_number(value) and math.isfinite(value)):
                raise ValueError(f"HealthLimits.{f.name} must be a finite number, got {value!r}")
        # the up axis's z lies in [-1, 1]: above 1 every step is a fall (-1 never is: the check is off)
        if not -1.0 <= self.min_upright <= 1.0:
            raise ValueError(
                f"HealthLimits.min_upright must lie in [-1, 1] (the z of the torso's up axis), got {self.min_upright!r}"
            )

    def fall_reason(
        self, upright: float, height: float, body_touches_floor: Callable[[], bool]
    ) -> str | None:
        """Why the robot counts as fallen, or None, from the torso's up-axis z and height (read
        once per step) and, only when those pass, whether the body touches the floor."""
        if upright < self.min_upright:
            return "upright"
        if height < self.min_body_height_m:
            return "body_height"
        return "body_contact" if body_touches_floor() else None


WORLD_SETTINGS: tuple[str, ...] = ("pushes", "body", "terrain")
"""The :class:`CPGQuadConfig` fields that set the world the robot is in (kicks, the wrong body, the
ground) rather than its task: a policy trained in one world is judged in the world an evaluation
chooses, so the evaluation agents of trained runs leave these out of the settings they pin."""


@dataclass(frozen=True)
class CPGQuadConfig:
    """The settings of a ``CPGQuad-v0`` env (everything but rendering); see :class:`CPGQuadEnv`.

    ``gym.make("CPGQuad-v0", gait="pace")`` and ``CPGQuadEnv(CPGQuadConfig(gait="pace"))`` make
    the same env. Nested settings (``reward_weights``, ``health_limits``, ``mapping``, ``pushes``,
    ``body``) also take plain mappings of their fields.
    """

    gait: GaitSpec = "trot"
    """Gait name from cpg_env/configs/gaits.yaml, or a leg -> phase table such as ``{"LF": 0, "LH": 0.5, ...}``."""
    frequency_hz: float | None = None
    """Stride frequency in (0, MAX_FREQUENCY_HZ] Hz; None: the gait's tuned frequency in
    cpg_env/configs/mapping.yaml, else 1.0."""
    g: float = 5.0
    """The seed's g: how fast the oscillator's amplitude converges to r0, in (0, MAX_G_PER_S] 1/s."""
    r0: float = 1.0
    """The seed's r0: the oscillator's amplitude (neuron outputs are scaled by it), in R0_RANGE."""
    zero_lag: ZeroLagMode = "exact"
    """A zero-lag chain: ``exact`` (no lag) or ``seed`` (the seed's formula, a small lag)."""
    mapping: HipMapping | None = None
    """Hip offsets, scales and the hind footfall delay; None: the gait's tuned set in cpg_env/configs/mapping.yaml."""
    generator: Literal["cpg", "sine", "cpg_reset", "cpg_feedback", "cpg_leg_feedback"] = "cpg"
    """The seed's open-loop CPG, the procedural sine gait, the CPG with phase resetting at LF touchdown,
    the CPG with touchdown phase feedback on every foot, or the CPG with touchdown feedback that
    moves each hind leg's rhythm on its own (both in cpg_env/core/feedback.py)."""
    cpg_start: Literal["settled", "cold"] = "settled"
    """``settled``: the CPG starts on its limit cycle; ``cold``: the seed's start (y0 = 0.1), which grows at rate g."""
    switch_ramp_cycles: float = 0.0
    """0: a schedule's gait switch changes the chain lags at once, as in the seed (and the new gait's
    mapping and frequency with them); > 0: lags, mapping and frequency move there linearly over that
    many cycles (CPG only; 0.5 did best on the shipped transitions, cpg_env.commands.benchmark.RAMP_CYCLES).
    Any finite length is taken: a ramp longer than the rest of the episode ends it part-way, as a
    slow morph would."""
    action_mode: Literal["residual", "direct"] = "residual"
    """``residual``: 8 offset/scale residuals on the CPG; ``direct``: 4 hip targets (from scratch)."""
    max_offset_rad: float = 0.15
    """Hip offset shift at a residual action of +-1, in [0, MAX_OFFSET_RAD] (pi/2, half the hip range)."""
    max_scale_frac: float = 0.25
    """Relative hip amplitude change at a residual action of +-1, in [0, 1): at an action of -1 a
    leg's scale is (1 - max_scale_frac) times its own, which must stay > 0 (as a scale trim's)."""
    control_dt: float = DEFAULT_CONTROL_DT_S
    """Seconds per agent step (a whole number of physics steps)."""
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    """Weights of the reward terms."""
    target_speed: float | None = None
    """Forward speed to track in m/s (any finite one: a negative target tracks walking backwards, one
    beyond the robot's reach gives a tracking term near 0); None rewards speed itself."""
    terminate_when_unhealthy: bool = True
    """End the episode when the robot falls (True or False)."""
    health_limits: HealthLimits = field(default_factory=HealthLimits)
    """When the robot counts as fallen."""
    reset_noise_scale: float = 0.01
    """Uniform noise on the joint angles and velocities at reset; any finite scale >= 0, as in
    Gymnasium's MuJoCo envs (one far beyond the joints' ranges diverges the physics, which ends
    the episode at once with ``termination_reason`` ``"non_finite"``)."""
    spine_target_rad: float = 0.0
    """Spine servo target, within the spine's range SPINE_RANGE_RAD (cpg_env/core/robot.py)."""
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    """Simulated seconds per episode before the env truncates it."""
    xml_file: str | os.PathLike = DEFAULT_XML
    """The MJCF: a path, or a file name in cpg_env/assets/."""
    pushes: PushSettings | None = None
    """Kicks on the torso (:class:`cpg_env.core.perturbations.PushSettings`); None: none."""
    body: BodySettings | None = None
    """The wrong body, drawn at each reset (:class:`cpg_env.core.body.BodySettings`); None: the model's own."""
    terrain: TerrainSettings | None = None
    """None: the MJCF's own flat floor, untouched. Settings (or a mapping of their fields): the
    model gets a heightfield beside its floor, and each episode stands on flat ground, a slope (the
    floor tilted), rough ground or steps (:mod:`cpg_env.core.terrain`; ``reset(options={"terrain":
    ...})`` changes them per episode)."""

    def __post_init__(self) -> None:
        resolve_gait(self.gait)  # an unknown name or a bad table is an error now, not at reset
        if self.frequency_hz is not None:
            self._set("frequency_hz", check_frequency(self.frequency_hz))
        self._set("g", check_g(self.g))
        self._set("r0", check_positive_finite("r0", self.r0))
        if not R0_RANGE[0] <= self.r0 <= R0_RANGE[1]:
            raise ValueError(
                f"r0 must lie in [{R0_RANGE[0]:g}, {R0_RANGE[1]:g}] (R0_RANGE: the observation divides the "
                f"leg outputs by r0, and hip targets are scale * r0), got {self.r0!r}"
            )
        check_choice("zero_lag", self.zero_lag, ZERO_LAG_MODES)
        self._set("mapping", _dataclass_arg("mapping", self.mapping, HipMapping, none_ok=True))
        check_choice("generator", self.generator, GENERATORS)
        check_choice("cpg_start", self.cpg_start, CPG_STARTS)
        self._set("switch_ramp_cycles", non_negative("switch_ramp_cycles", self.switch_ramp_cycles))
        check_choice("action_mode", self.action_mode, ACTION_MODES)
        self._set(
            "max_offset_rad",
            in_range(
                "max_offset_rad",
                self.max_offset_rad,
                0.0,
                MAX_OFFSET_RAD,
                "a finite angle in rad",
                " rad (half the hip range HIP_RANGE_RAD: a larger shift pins the hip at its limit)",
            ),
        )
        max_scale_frac = finite("max_scale_frac", self.max_scale_frac, "a finite number in [0, 1)")
        if not 0.0 <= max_scale_frac < 1.0:
            raise ValueError(
                f"max_scale_frac must lie in [0, 1), got {self.max_scale_frac!r}: at an action of -1 a "
                "leg's scale is (1 - max_scale_frac) times its own, which would reach 0 or flip sign"
            )
        self._set("max_scale_frac", max_scale_frac)
        self._set("control_dt", check_positive_finite("control_dt", self.control_dt))
        self._set("reward_weights", _dataclass_arg("reward_weights", self.reward_weights, RewardWeights))
        if self.target_speed is not None:
            self._set(
                "target_speed", finite("target_speed", self.target_speed, "a finite speed in m/s or None")
            )
        if not isinstance(self.terminate_when_unhealthy, bool | np.bool_):
            raise ValueError(
                f"terminate_when_unhealthy must be True or False, got {self.terminate_when_unhealthy!r}"
            )
        self._set("terminate_when_unhealthy", bool(self.terminate_when_unhealthy))
        self._set("health_limits", _dataclass_arg("health_limits", self.health_limits, HealthLimits))
        self._set("reset_noise_scale", non_negative("reset_noise_scale", self.reset_noise_scale))
        self._set(
            "spine_target_rad",
            in_range(
                "spine_target_rad",
                self.spine_target_rad,
                *SPINE_RANGE_RAD,
                "a finite angle in rad",
                " rad (the spine servo's range SPINE_RANGE_RAD, to which it would be clipped)",
            ),
        )
        self._set("time_limit_s", check_positive_finite("time_limit_s", self.time_limit_s))
        if self.control_dt > self.time_limit_s:
            raise ValueError(
                f"control_dt={self.control_dt!r} s is longer than time_limit_s={self.time_limit_s!r} s: "
                "an episode must hold at least one control step"
            )
        if not isinstance(self.xml_file, str | os.PathLike):
            raise ValueError(
                f"xml_file must be a path or a file name in cpg_env/assets/, got {self.xml_file!r}"
            )
        self._set("pushes", settings_from("pushes", self.pushes, PushSettings))
        self._set("body", settings_from("body", self.body, BodySettings))
        if self.terrain is not None:
            self._set("terrain", TerrainSettings.from_value(self.terrain))
        if self.reward_weights.gait != 0.0 and self.action_mode == "direct":
            raise ValueError(
                f"reward_weights.gait={self.reward_weights.gait!r} needs the CPG's cycle, which "
                "action_mode='direct' does not run; use action_mode='residual' or gait=0"
            )

    @property
    def max_episode_steps(self) -> int:
        """Control steps in ``time_limit_s``: the ``max_episode_steps`` a TimeLimit around this env
        needs so that it truncates where the env does (1000 for the defaults, as registered)."""
        return math.ceil(self.time_limit_s / self.control_dt - 1e-9)

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)  # frozen: normalise a checked value in place

    @classmethod
    def from_kwargs(cls, base: CPGQuadConfig | None = None, **settings: Any) -> CPGQuadConfig:
        """``base`` (None: the defaults) with ``settings`` changed; an unknown name is an error
        that lists the valid ones."""
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(settings) - set(valid))
        if unknown:
            raise ValueError(f"unknown CPGQuad-v0 settings {unknown}; valid settings are {valid}")
        values = {name: getattr(base, name) for name in valid} if base is not None else {}
        return cls(**(values | settings))


def check_choice(name: str, value: object, valid: tuple[str, ...]) -> None:
    """A ValueError naming ``value`` and the ``valid`` ones, unless it is one of them."""
    if value not in valid:
        raise ValueError(f"{name} must be one of {valid}, got {value!r}")


def non_negative(name: str, value: object) -> float:
    """``value`` as a finite float >= 0, or a ValueError naming it."""
    number = real_number(name, value, "a finite number >= 0")
    if not (math.isfinite(number) and number >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return number


def finite(name: str, value: object, what: str = "a finite number") -> float:
    """``value`` as a finite float, or a ValueError ``{name} must be {what}``."""
    number = real_number(name, value, what)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return number


def in_range(
    name: str, value: object, low: float, high: float, what: str = "a finite number", why: str = ""
) -> float:
    """``value`` as a float in [low, high], or a ValueError naming it, the range and ``why``."""
    number = finite(name, value, what)
    if not low <= number <= high:
        raise ValueError(f"{name} must lie in [{low:.6g}, {high:.6g}]{why}, got {value!r}")
    return number


def _dataclass_arg(name: str, value: object, cls: type, none_ok: bool = False):
    """``value`` as a ``cls``: None gives the defaults (or stays None), a plain mapping its fields."""
    if value is None:
        return None if none_ok else cls()
    return dataclass_from(name, value, cls)


__all__ = [
    "ACTION_MODES",
    "MAX_FREQUENCY_HZ",
    "MAX_OFFSET_RAD",
    "R0_RANGE",
    "WORLD_SETTINGS",
    "CPGQuadConfig",
    "HealthLimits",
    "RewardWeights",
    "check_choice",
    "check_frequency",
    "finite",
    "in_range",
    "non_negative",
]
