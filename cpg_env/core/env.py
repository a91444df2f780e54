"""CPGQuad-v0: the GhostDog-like quadruped in MuJoCo, with a CPG as its open-loop backbone."""

from __future__ import annotations

import math
import operator
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from cpg_env.core.checks import real_array, real_number
from cpg_env.core.contacts import DEFAULT_CONTACT_DEBOUNCE_S
from cpg_env.core.env_config import (
    DEFAULT_CONTROL_DT_S,
    MAX_FREQUENCY_HZ,
    CPGQuadConfig,
    HealthLimits,
    RewardWeights,
    check_choice,
    check_frequency,
)
from cpg_env.core.gait_keeping import FootfallScore
from cpg_env.core.gaits import LEGS, Gait, resolve_gait
from cpg_env.core.generators import make_generator
from cpg_env.core.mapping import load_mapping_table
from cpg_env.core.rendering import OFFSCREEN_MODES, OffscreenFrames, resolve_camera
from cpg_env.core.robot import HIP_RANGE_RAD, GhostDog, load_model

RESET_OPTIONS: tuple[str, ...] = ("gait", "frequency_hz", "schedule")
HAS_DISPLAY = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
RENDER_MODES: tuple[str, ...] = OFFSCREEN_MODES + (("human",) if HAS_DISPLAY else ())
"""The render modes this machine can serve: ``human`` needs a display, so a headless machine does
not advertise it (then Gymnasium's ``check_env`` checks every advertised mode, headless too)."""
_DIVERGENCE_WARNINGS = [
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
]
_divergence_counts = operator.itemgetter(*_DIVERGENCE_WARNINGS)
_FLOAT64 = np.dtype(np.float64)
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
REWARD_NAMES: tuple[str, ...] = tuple(
    f"reward_{name}" for name in ("forward", "healthy", "energy", "action", "drift", "yaw", "gait")
)


@dataclass(frozen=True)
class ScheduleEntry:
    """At ``time_s``, switch to ``gait`` and/or ``frequency_hz`` (None keeps the current one)."""

    time_s: float
    gait: Gait | None = None
    frequency_hz: float | None = None


def parse_schedule(schedule: Sequence[Mapping[str, Any]]) -> tuple[ScheduleEntry, ...]:
    """Validate ``[{"time_s": 5, "gait": "trot", "frequency_hz": 1.5}, ...]`` (times increasing)."""
    # a dict or a string would otherwise be iterated as its keys or its characters
    if isinstance(schedule, str | bytes | Mapping) or not isinstance(schedule, Sequence):
        raise ValueError(
            "schedule must be a list of mappings such as [{'time_s': 5, 'gait': 'pace'}], got "
            f"{type(schedule).__name__} {schedule!r}"
        )
    entries, last = [], -math.inf
    valid = ("time_s", "gait", "frequency_hz")
    for item in schedule:
        if not isinstance(item, Mapping) or "time_s" not in item:
            raise ValueError(
                f"schedule entry {item!r} must be a mapping with time_s and gait and/or frequency_hz"
            )
        unknown = sorted(set(item) - set(valid))
        if unknown:
            raise ValueError(f"schedule entry {item!r}: unknown keys {unknown}; valid keys are {list(valid)}")
        time_s = real_number(f"schedule entry {item!r}: time_s", item["time_s"], "a number of seconds")
        if not (math.isfinite(time_s) and time_s > last and time_s >= 0.0):
            raise ValueError(
                f"schedule times must be finite, >= 0 and increasing, got {time_s!r} after {last!r}"
            )
        last = time_s
        gait = resolve_gait(item["gait"]) if item.get("gait") is not None else None
        frequency = item.get("frequency_hz")
        frequency = check_frequency(frequency) if frequency is not None else None
        if gait is None and frequency is None:
            raise ValueError(
                f"schedule entry {item!r} switches nothing: give it a gait and/or a frequency_hz"
            )
        entries.append(ScheduleEntry(time_s, gait, frequency))
    return tuple(entries)


def frame_skip_control_dt(frame_skip: object, timestep: float, control_dt: float | None = None) -> float:
    """The ``control_dt`` of ``frame_skip`` physics steps of ``timestep`` s (Gymnasium's MuJoCo
    keyword), or a ValueError if it is no whole number >= 1 or disagrees with a ``control_dt`` also given."""
    if not (
        isinstance(frame_skip, int | np.integer) and not isinstance(frame_skip, bool) and frame_skip >= 1
    ):
        raise ValueError(f"frame_skip must be a whole number of physics steps >= 1, got {frame_skip!r}")
    seconds = int(frame_skip) * timestep
    if control_dt is not None and not math.isclose(float(control_dt), seconds, rel_tol=1e-9):
        raise ValueError(
            f"frame_skip={frame_skip!r} is a control_dt of {seconds!r} s (physics timestep {timestep!r} s), "
            f"but control_dt={control_dt!r} was also given; give one of them"
        )
    return seconds


class CPGQuadEnv(gym.Env):
    """A GhostDog-like quadruped whose hips follow a Central Pattern Generator.

    Four position-servoed hips (LF, LH, RH, RF) are driven at every physics substep by
    ``hip_i = offset_i + scale_i * y_i``, where ``y_i`` is leg i's output of the seed's CPG
    (or of the procedural sine gait). Knees are passive springs. The agent adds a small residual
    to the offsets and scales, held over each control step; a zero action is the open-loop gait
    exactly.

    ## Action Space
    ``action_mode="residual"`` (default): ``Box(-1, 1, (8,), float32)``, legs in the order
    LF, LH, RH, RF.

    | index | meaning                                    | effect on leg i               |
    |-------|--------------------------------------------|-------------------------------|
    | 0-3   | offset shift of LF, LH, RH, RF              | offset_i + a_i * max_offset_rad |
    | 4-7   | scale factor of LF, LH, RH, RF              | scale_i * (1 + a_i * max_scale_frac) |

    ``action_mode="direct"``: ``Box(-1, 1, (4,), float32)``, the four hip targets as a fraction of
    their range (a * pi/2), for PPO from scratch; no generator is run.
    Out-of-range actions are clipped; NaN or infinite actions raise ``ValueError``, and so do
    complex, boolean and non-numeric ones (naming the dtype).

    ## Observation Space
    ``Box(-inf, inf, (54,), float32)`` in residual mode, ``(36,)`` in direct mode (rows 0-31, then
    the previous action at 32-35); ``env.observation_structure`` and ``env.observation_slices``
    name the parts:

    | index  | observation                                           | unit        |
    |--------|-------------------------------------------------------|-------------|
    | 0-2    | gravity direction in the torso frame                  | unit vector |
    | 3-5    | torso linear velocity in the torso frame               | m/s         |
    | 6-8    | torso angular velocity in the torso frame              | rad/s       |
    | 9      | torso height                                          | m           |
    | 10-11  | cos, sin of the torso heading (yaw away from +x)      |             |
    | 12-15  | hip angles LF, LH, RH, RF                             | rad         |
    | 16-19  | knee angles                                           | rad         |
    | 20-23  | hip velocities                                        | rad/s       |
    | 24-27  | knee velocities                                       | rad/s       |
    | 28-31  | foot contacts (1 = touching)                          |             |
    | 32-33  | cos, sin of the oscillator phase                      |             |
    | 34-37  | leg outputs y_i / r0                                  |             |
    | 38-45  | cos, sin of each leg's commanded CPG phase (LF..RF)   |             |
    | 46-53  | previous action (residual; direct: 32-35)             |             |

    ## Rewards
    Per control step, with weights from :class:`RewardWeights` (``info`` holds each term with its
    sign, and they add up to the reward exactly):

    - ``reward_forward``: ``forward * v_x`` (v_x = world x displacement / control_dt), or with
      ``target_speed`` set, ``forward * exp(-(v_x - target)^2 / sigma^2)``;
    - ``reward_healthy``: ``healthy`` while not fallen;
    - ``reward_energy``: ``-energy * P``, P the mean mechanical power sum |tau * qdot| (W);
    - ``reward_action``: ``-action * |a|^2``;
    - ``reward_drift``: ``-drift * v_y^2``;
    - ``reward_yaw``: ``-yaw * heading^2``;
    - ``reward_gait``: ``gait * S``, S in [-1, 1] the feet's footfall score against the gait table
      on the CPG's cycle (:mod:`cpg_env.core.gait_keeping`: 1 when every foot lands once a cycle at the
      table's lag, and in the walks stays down at least their ``min_duty``; about 0 when the feet
      double-step). Its weight is 0 by default; it needs the
      CPG's cycle, so ``action_mode="direct"`` refuses a non-zero one.

    ``reward`` is the sum of the ``reward_*`` terms in this order.

    ## Starting State
    The robot stands (knees at rest, hips at 0) with uniform noise of ``reset_noise_scale`` on
    the joint angles and velocities, drawn from ``np_random``. The CPG starts settled with
    LF = r0 sin(2 pi f t), so it gives the sine generator's hip targets from t = 0; with
    ``cpg_start="cold"`` it starts as in the seed (y0 = 0.1, all else 0) and grows at rate g.

    ## Episode End
    Terminated when fallen (torso up-axis z < ``min_upright``, torso lower than
    ``min_body_height_m`` or touching the floor) if ``terminate_when_unhealthy``, and always on a
    non-finite physics state (the last finite observation is returned).
    ``info["termination_reason"]`` names which: ``"upright"``, ``"body_height"``,
    ``"body_contact"`` or ``"non_finite"``. Truncated after ``time_limit_s`` simulated seconds.
    After a ``"non_finite"`` end the physics is back at the standing pose, so ``step`` refuses to
    go on until ``reset``, as it does before the first ``reset`` and after one that raised.

    ## Arguments
    ``CPGQuadEnv(config=None, *, render_mode=None, width=480, height=360, camera_name=None,
    camera_id=None, default_camera_config=None, frame_skip=None, **settings)``.

    Rendering is as in Gymnasium's MuJoCo envs (:mod:`cpg_env.core.rendering`): frames of any size the
    machine's OpenGL renders (the MJCF's 640 x 480 offscreen buffer is grown to fit). The camera is
    the one named by ``camera_name`` or ``camera_id`` (-1: the free camera), else the free camera
    placed by ``default_camera_config`` if one is given, else the MJCF's tracking camera (the free
    camera in an MJCF without it); a config beside a fixed MJCF camera, which would ignore it, is
    an error. A bad camera or camera setting is an error here; the GL context is made at the first
    ``render()`` (a missing one is an error there), because one made before a fork leaves the
    forked child hanging, and Gymnasium's async vector env makes an env in the parent before it
    forks. ``frame_skip`` (physics steps per ``step``, Gymnasium's MuJoCo keyword) sets
    ``control_dt`` to ``frame_skip`` times the MJCF's timestep (2 ms), as a keyword changes a
    ``config``'s field; a ``control_dt`` keyword beside it that disagrees is an error.

    The settings are the fields of :class:`cpg_env.core.env_config.CPGQuadConfig`, where
    each is documented and checked, given as one ``config``, as keywords (``gym.make("CPGQuad-v0",
    gait="pace", r0=0.8)``), or both (the keywords change the config's fields). They are ``gait``
    (name or leg -> phase table), ``frequency_hz`` (in (0, ``MAX_FREQUENCY_HZ`` = 10] Hz; None: the
    gait's tuned frequency in cpg_env/configs/mapping.yaml, else 1.0), ``g``, ``r0``, ``zero_lag``,
    ``mapping`` (a :class:`HipMapping`, or None for cpg_env/configs/mapping.yaml, which is read once, when
    the env is made), ``generator`` ("cpg" | "sine" | "cpg_reset": the CPG with phase resetting at
    LF touchdown, opt-in sensory feedback), ``cpg_start`` ("settled" | "cold": the seed's start,
    whose transient is where g acts), ``switch_ramp_cycles`` (0: a schedule's gait switch changes
    the chain lags at once, as in the seed; > 0: they move there linearly over that many cycles;
    CPG only), ``action_mode`` ("residual" | "direct"), ``max_offset_rad``, ``max_scale_frac``,
    ``control_dt``, ``reward_weights``, ``target_speed``, ``terminate_when_unhealthy``,
    ``health_limits``, ``reset_noise_scale``, ``spine_target_rad``, ``time_limit_s`` and
    ``xml_file``. ``env.config`` holds them, checked.

    In direct mode no rhythm generator is built: the observation is rows 0-31 and the previous
    action, ``info`` has no ``frequency_hz``, ``oscillator_phase`` or ``mapping``, and ``gait``
    only labels the episode (``reset`` refuses the ``frequency_hz`` and ``schedule`` options).

    The commanded phases are the gait table's with the hind legs moved ``hind_delay_cycles``
    earlier (see :class:`HipMapping`), so that the footfalls, which ``info["gait_table"]`` holds,
    follow the table; with a zero delay they are the table.

    ``reset(options=...)`` accepts ``gait``, ``frequency_hz`` and ``schedule`` (a list of
    ``{"time_s", "gait", "frequency_hz"}`` switches applied during the episode). An episode whose
    schedule switches gait uses the shared mapping of cpg_env/configs/mapping.yaml (and its frequency
    until the first switch, unless ``frequency_hz`` is given), not the first gait's own.

    ## Gymnasium's MuJoCo conventions
    The env does not subclass ``gymnasium.envs.mujoco.MujocoEnv``; it provides what code written
    for those envs reaches for, with the same meaning: ``dt`` (= ``control_dt``), ``frame_skip``
    (physics steps per ``step``), ``init_qpos``/``init_qvel`` (the stand keyframe, before reset
    noise), ``state_vector()``, ``set_state(qpos, qvel)``, ``camera_name``/``camera_id``/
    ``default_camera_config``, the ``frame_skip`` keyword, the ``rgb_array``, ``depth_array`` and
    ``rgbd_tuple`` modes (depth in metres, as ``mujoco.Renderer`` gives it), and a
    ``metadata["render_fps"]`` of ``1 / dt``. Why not the base class: it owns the step
    (``do_simulation`` runs ``mj_step`` in a Python loop) and builds its renderer its own way,
    while this env runs each control step's substeps in C through ``mujoco.rollout`` with the CPG
    sampled between them (the hot loop; see scripts/bench_env.py), and its observation, reward and
    episode end are composed from named parts (:class:`cpg_env.core.robot.GhostDog`, the generator, the
    mapping). ``CPGQuad-v0`` is registered with ``max_episode_steps=1000``, the default
    ``time_limit_s`` at the default ``control_dt``; :func:`cpg_env.make` matches the count to
    other settings.

    ## Version History
    - v0: initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": list(RENDER_MODES),
        "render_fps": round(1.0 / DEFAULT_CONTROL_DT_S),
    }
    """``render_fps`` is the class default's; each env sets its own from its ``dt``."""

    def __init__(
        self,
        config: CPGQuadConfig | None = None,
        *,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        camera_name: str | None = None,
        camera_id: int | None = None,
        default_camera_config: Mapping[str, Any] | None = None,
        frame_skip: int | None = None,
        **settings: Any,
    ) -> None:
        if config is not None and not isinstance(config, CPGQuadConfig):
            raise ValueError(
                f"config must be a CPGQuadConfig or None, got {config!r}; pass single settings as "
                "keywords, e.g. CPGQuadEnv(gait='trot')"
            )
        config = CPGQuadConfig.from_kwargs(config, **settings) if settings else config or CPGQuadConfig()
        model = load_model(config.xml_file)
        if frame_skip is not None:
            control_dt = frame_skip_control_dt(frame_skip, model.opt.timestep, settings.get("control_dt"))
            config = CPGQuadConfig.from_kwargs(config, control_dt=control_dt)
        if render_mode is not None:
            if render_mode == "human" and not HAS_DISPLAY:
                raise ValueError(
                    "render_mode='human' needs a display (DISPLAY is not set); on this machine use one of "
                    f"{RENDER_MODES}"
                )
            check_choice("render_mode", render_mode, RENDER_MODES)
        self.config = config
        """The env's settings, checked (:class:`cpg_env.core.env_config.CPGQuadConfig`)."""
        gait = config.gait
        self._default_gait = resolve_gait(gait)
        self._gait_name = gait if isinstance(gait, str) else None
        self._default_frequency_hz = config.frequency_hz
        self.g, self.r0 = config.g, config.r0
        self.max_offset_rad, self.max_scale_frac = config.max_offset_rad, config.max_scale_frac
        self.control_dt, self.time_limit_s = config.control_dt, config.time_limit_s
        self.reset_noise_scale = config.reset_noise_scale
        self.target_speed = config.target_speed
        self.weights, self.limits = config.reward_weights, config.health_limits
        self.terminate_when_unhealthy = config.terminate_when_unhealthy
        self.action_mode = config.action_mode
        self.generator_kind = config.generator if self.action_mode == "residual" else None
        """The rhythm generator's kind; None in direct mode, which runs none."""
        # the gait-keeping term's state, only kept when it is paid (at 0 nothing is computed)
        self._footfall = (
            FootfallScore(self.control_dt, DEFAULT_CONTACT_DEBOUNCE_S) if self.weights.gait != 0.0 else None
        )
        self._fixed_mapping = config.mapping
        self._tuned_mappings = load_mapping_table()
        """cpg_env/configs/mapping.yaml, read once here: each episode's tuned set is looked up, not re-read."""

        self.model = model
        self.data = mujoco.MjData(self.model)
        self.robot = GhostDog(self.model, self.data)
        self.robot.set_spine_target(config.spine_target_rad)
        self.n_substeps = round(self.control_dt / self.model.opt.timestep)
        if self.n_substeps < 1 or not math.isclose(
            self.n_substeps * self.model.opt.timestep, self.control_dt, rel_tol=1e-6
        ):
            raise ValueError(
                f"control_dt={config.control_dt!r} must be a whole multiple of the physics timestep {self.model.opt.timestep}"
            )

        # direct mode drives the hips itself: it builds no generator, and observes no rhythm
        self.generator = None if self.action_mode == "direct" else make_generator(
            config.generator,
            self._default_gait,
            1.0,
            self.g,
            self.r0,
            config.zero_lag,
            config.cpg_start,
            config.switch_ramp_cycles,
        )  # fmt: skip
        self._generator_takes_feedback = self.generator is not None and self.generator.takes_feedback
        n_actions = 8 if self.action_mode == "residual" else 4
        self.action_space = spaces.Box(-1.0, 1.0, (n_actions,), np.float32)
        self._parts = OBSERVATION_PARTS if self.generator is not None else DIRECT_OBSERVATION_PARTS
        self._n_rows = sum(size for _, size in self._parts)
        n_obs = self._n_rows + n_actions
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)

        self.render_mode = render_mode
        if default_camera_config is not None and not isinstance(default_camera_config, Mapping):
            raise ValueError(
                f"default_camera_config must be a mapping such as {{'distance': 3.0}} or None, "
                f"got {default_camera_config!r}"
            )
        self.default_camera_config = dict(default_camera_config or {})
        """Free-camera settings (``distance``, ``azimuth``, ``elevation``, ``lookat``,
        ``trackbodyid``, ``type``), as in Gymnasium's MuJoCo envs: they place the free camera,
        which frames come from when no camera is named (or ``camera_id`` is -1)."""
        self.camera_name, self.camera_id = resolve_camera(
            self.model, camera_name, camera_id, self.default_camera_config
        )
        # the camera is checked now, the GL context made at the first frame (fork-safe)
        self._frames = OffscreenFrames(self.model, width, height, self.camera_id, self.default_camera_config)
        self.width, self.height = self._frames.width, self._frames.height
        self.frame_skip = self.n_substeps
        """Physics steps per control step (Gymnasium's MuJoCo name for it)."""
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.dt)}
        robot = self.robot
        robot.reset_to_stand()
        self.init_qpos, self.init_qvel = self.data.qpos.copy(), self.data.qvel.copy()
        """The stand keyframe's state, which ``reset`` adds its noise to."""
        self._viewer = None
        self._prev_action = np.zeros(n_actions)
        self._schedule: tuple[ScheduleEntry, ...] = ()
        self._obs = np.zeros(n_obs, np.float32)
        """The last finite observation, rewritten in place by :meth:`_get_obs`; only copies go out."""
        self._observer = _ObservationSources(self.robot)
        self._encoded_gait: Gait | None = None
        self._obs_gait: Gait | None = None
        """The gait whose encoding obs[38:46] holds (it is only rewritten when the gait changes)."""
        self._warning_counts = self.data.warning.number  # a view into data
        self._step_refusal: str | None = "step() before reset(): call reset() first, which starts the episode"
        """Why ``step`` is refused until ``reset`` (None: it is not): set here, since there is no
        episode yet, and by a non-finite termination, after which the physics is at the stand pose."""
        self._action_shape = self.action_space.shape

    # --- episode --------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Stand the robot, settle the generator on this episode's gait, return (obs, info)."""
        super().reset(seed=seed)
        # until this reset is through: one that raises leaves no episode to step on
        self._step_refusal = "the last reset() raised an error; call reset() again before stepping"
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(
                f"reset options must be a mapping such as {{'gait': 'trot'}}, got {options!r}; "
                f"valid keys are {list(RESET_OPTIONS)}"
            )
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; valid options are {list(RESET_OPTIONS)}")
        gait = resolve_gait(options["gait"]) if options.get("gait") is not None else self._default_gait
        gait_name = options["gait"] if isinstance(options.get("gait"), str) else (
            None if options.get("gait") is not None else self._gait_name
        )  # fmt: skip
        self._target_table = gait.as_dict()
        self._gait = gait
        if self.generator is None:
            rhythm = sorted(key for key in ("frequency_hz", "schedule") if options.get(key) is not None)
            if rhythm:
                raise ValueError(
                    f"reset options {rhythm} set the rhythm generator, which action_mode='direct' does "
                    "not run; use action_mode='residual', or only the gait option (a label here)"
                )
            self.mapping, self._mapping_info, self._schedule = None, None, ()
        else:
            self._reset_rhythm(gait, gait_name, options)
        self.robot.reset_to_stand()
        self._add_reset_noise()
        self._warnings_at_reset = self._divergence_warnings()
        self.t = 0.0
        self._prev_action = np.zeros(self.action_space.shape[0])
        self._last_hip_targets = self._hip_targets_now()
        _, _, height, _, heading = self.robot.torso_pose()
        contacts = self.robot.foot_contacts()
        phase = math.nan
        if self.generator is not None:
            self._legs_now = self.generator.leg_outputs
            self._obs_gait = None  # a new obs buffer content: write the gait encoding afresh
            phase = self.generator.oscillator_phase
            if self._footfall is not None:
                self._footfall.reset(gait.phases, phase, contacts, gait.min_duty)
        self._get_obs(contacts, height, heading, phase)
        self._step_refusal = None
        return self._obs.copy(), self._info()

    def _reset_rhythm(self, gait: Gait, gait_name: str | None, options: Mapping[str, Any]) -> None:
        """Settle the generator on the episode's gait, frequency and mapping, and its schedule."""
        schedule = options.get("schedule")
        self._schedule = () if schedule is None else parse_schedule(schedule)
        self._next_switch = 0
        # The mapping stays fixed through an episode, so one that switches gait gets the shared
        # set, tuned to serve every gait; a per-gait set is only good for its own gait.
        switches_gait = any(entry.gait is not None for entry in self._schedule)
        tuned = self._tuned_mappings.for_gait(None if switches_gait else gait_name)
        self.mapping = self._fixed_mapping or tuned.mapping
        frequency = options.get("frequency_hz")
        if frequency is None:
            frequency = self._default_frequency_hz
        if frequency is None:
            frequency = tuned.frequency_hz_or_default
        frequency = check_frequency(frequency)

        # the feet should land on the table; the CPG runs it less the hind legs' measured delay
        self.generator.reset(self.mapping.commanded(gait), frequency)
        self._offsets, self._scales = self.mapping.offsets(), self.mapping.scales()
        # the residual as three 8-vector operations, (a * gain + base) * factor: offsets + a_i *
        # max_offset_rad (times 1.0, exact) and scales * (1 + a_i * max_scale_frac)
        self._residual_gain = np.repeat([self.max_offset_rad, self.max_scale_frac], 4)
        self._residual_base = np.concatenate([self._offsets, np.ones(4)])
        self._residual_factor = np.concatenate([np.ones(4), self._scales])
        self._residual = np.empty((2, 4))
        self._residual_views()
        self._mapping_info = asdict(self.mapping)

    def step(self, action):
        """Hold the residual for one control step while the generator drives every substep."""
        if self._step_refusal is not None:  # no episode yet, or one that ended on a non-finite state
            raise RuntimeError(self._step_refusal)
        action = self._check_action(action)
        if self._schedule:
            self._apply_schedule()
        robot = self.robot
        x_before, y_before = robot.body_xy()
        energy_j, hip_targets = self._simulate_control_step(action)
        self.t += self.control_dt
        x_after, y_after, height, upright, heading = robot.torso_pose()

        # MuJoCo checks qpos, qvel and qacc at every step (NaN, inf or > 1e10) and warns when it
        # resets a bad state, so a step that raised no warning left a finite state: only after a
        # warning are the state and the divergence counters read (a measured 0.015 of bench_env's ratio)
        if robot.last_step_warned and (not robot.state_is_finite() or self._physics_diverged()):
            # Never hand out NaNs: end the episode on the last finite observation.
            info = self._info(x_after, y_after) | {"termination_reason": "non_finite"}
            info |= dict.fromkeys(REWARD_NAMES, 0.0)
            robot.reset_to_stand()
            # the physics was put back to the standing pose: a step from there is no episode's
            self._step_refusal = (
                "the episode ended on a non-finite physics state (termination_reason 'non_finite'); "
                "call reset() before stepping again"
            )
            self._warnings_at_reset = self._divergence_warnings()
            return self._obs.copy(), 0.0, True, False, info

        # on Python floats: the same IEEE operations as on a (2,) array, at a fraction of the cost
        x_velocity = (x_after - x_before) / self.control_dt
        y_velocity = (y_after - y_before) / self.control_dt
        power_w = energy_j / self.control_dt
        reason = self._fall_reason(upright, height)
        foot_contacts = robot.foot_contacts()  # for the reward, observation, info and the generator
        phase = self.generator.oscillator_phase if self.generator is not None else math.nan
        terms = self._reward_terms(x_velocity, y_velocity, power_w, action, reason is None, heading)
        if self._footfall is None:
            reward = sum(terms.values())
            terms["reward_gait"] = 0.0  # (not added: the sum stays bit-identical to the six terms')
        else:
            terms["reward_gait"] = self.weights.gait * self._footfall.update(foot_contacts, phase)
            reward = sum(terms.values())
        self._prev_action = action
        self._last_hip_targets = hip_targets
        self._get_obs(foot_contacts, height, heading, phase)
        terminated = reason is not None and self.terminate_when_unhealthy
        truncated = self.t >= self.time_limit_s - 1e-9 and not terminated
        info = self._info(x_after, y_after, foot_contacts, phase)
        info |= terms
        info["x_velocity"] = x_velocity
        info["y_velocity"] = y_velocity
        info["mechanical_power_w"] = power_w
        info["termination_reason"] = reason if terminated else None
        info["fallen"] = reason is not None
        # a feedback generator's sensory input, after the step's phase is recorded, so a phase reset
        # can never move the phase at which the touchdown that caused it is scored
        if self._generator_takes_feedback:
            self.generator.sense(foot_contacts)
        if self.render_mode == "human":
            self.render()
        return self._obs.copy(), float(reward), terminated, truncated, info

    @property
    def episode_gait(self) -> Gait:
        """The gait this episode started in (a schedule may switch the generator's later)."""
        return self._gait

    @property
    def observation_structure(self) -> dict[str, int]:
        """Each part of the observation and its size, in order, as Gymnasium's MuJoCo envs
        publish it (``previous_action`` is 8 in residual mode, 4 in direct)."""
        return dict(self._parts) | {"previous_action": self.action_space.shape[0]}

    @property
    def observation_slices(self) -> dict[str, slice]:
        """Each part of the observation as a slice into it (``obs[env.observation_slices["foot_contacts"]]``)."""
        slices = {name: OBSERVATION_SLICES[name] for name, _ in self._parts}  # the body's come first
        return slices | {"previous_action": slice(self._n_rows, self._n_rows + self.action_space.shape[0])}

    # --- the parts ------------------------------------------------------------------------

    def _check_action(self, action) -> np.ndarray:
        # (an ndarray of float64 is what asarray would return as it is; skip its argument parsing)
        if type(action) is np.ndarray and action.dtype is _FLOAT64:
            a = action
        else:
            try:
                a = action if type(action) is np.ndarray else np.asarray(action)
            except ValueError as error:  # a ragged nesting
                raise self._not_real_numbers(action, str(error)) from None
            # a dtype kind is cheap to check; asarray to float64 would drop a complex action's
            # imaginary part, read True as 1 and give a bare "could not convert" for strings
            if a.dtype.kind not in "fiu":
                raise self._not_real_numbers(action, f"dtype {a.dtype}")
            a = np.asarray(a, np.float64)
        if a.shape != self._action_shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {np.shape(action)}")
        # On Python floats, for a handful of numbers, this is cheaper than numpy's reductions.
        # A sum is non-finite if any term is (or if it overflows: then ask numpy).
        values = a.tolist()
        if not math.isfinite(sum(values)) and not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {values}")
        if min(values) < -1.0 or max(values) > 1.0:
            # the clip ufunc (the ndarray method), not np.minimum of np.maximum, which slow the
            # physics that follows (see robot._Substeps.run)
            return a.clip(-1.0, 1.0)
        return a.copy()  # a fresh array: it is kept as the previous action

    def _not_real_numbers(self, action: object, what: str) -> ValueError:
        return ValueError(
            f"action must be real numbers (a float or int array of shape {self.action_space.shape}), "
            f"got {what}: {action!r}"
        )

    def _residual_mapping(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Offsets and scales with the residual applied (a zero action leaves them untouched)."""
        # the same IEEE operations as offsets + a * max_offset_rad and
        # scales * (1.0 + a * max_scale_frac), on one 8-vector (the factor 1.0 is exact)
        # into the env's own (2, 4) buffer, whose rows are the offsets and the scales (read them
        # before the next call)
        mapped = self._residual_flat
        np.multiply(action, self._residual_gain, out=mapped)
        np.add(mapped, self._residual_base, out=mapped)
        np.multiply(mapped, self._residual_factor, out=mapped)
        return self._residual_rows

    def _residual_views(self) -> None:
        self._residual_flat, self._residual_rows = self._residual.reshape(8), tuple(self._residual)

    def _simulate_control_step(self, action: np.ndarray) -> tuple[float, np.ndarray]:
        """Run the physics substeps; return the mechanical energy (J) and the last hip targets."""
        if self.action_mode == "direct":
            targets = np.broadcast_to(action * HIP_RANGE_RAD[1], (self.n_substeps, 4))
        else:
            offsets, scales = self._residual_mapping(action)
            legs = self.generator.advance(self.control_dt, self.n_substeps)
            # the legs at the step's end, for the observation (the generator's own leg_outputs
            # to rounding, without recomputing them)
            self._legs_now = legs[-1]
            targets = np.multiply(legs, scales)  # offsets + scales * legs, the second op in place
            np.add(targets, offsets, out=targets)
        # the last row is only read (info copies it), so a view of this step's fresh targets will do
        return self.robot.step_hip_targets(targets), targets[-1]

    def _hip_targets_now(self) -> np.ndarray:
        if self.action_mode == "direct":
            return np.zeros(4)
        return self._offsets + self._scales * self.generator.leg_outputs

    def _apply_schedule(self) -> None:
        while (
            self._next_switch < len(self._schedule)
            and self.t >= self._schedule[self._next_switch].time_s - 1e-9
        ):
            entry = self._schedule[self._next_switch]
            if entry.gait is not None:
                self._target_table = entry.gait.as_dict()
                if self._footfall is not None:
                    self._footfall.set_table(entry.gait.phases, entry.gait.min_duty)
            commanded = None if entry.gait is None else self.mapping.commanded(entry.gait)
            self.generator.switch(commanded, entry.frequency_hz)
            self._next_switch += 1

    def _physics_diverged(self) -> bool:
        """MuJoCo silently resets a diverged state (bad qpos/qvel/qacc); its warning counters tell."""
        return self._divergence_warnings() > self._warnings_at_reset

    def _divergence_warnings(self) -> int:
        return sum(_divergence_counts(self._warning_counts.tolist()))

    def _fall_reason(self, upright: float, height: float) -> str | None:
        """Why the robot counts as fallen, or None; ``upright`` and ``height`` are the torso's
        (:meth:`GhostDog.torso_upright`, :meth:`GhostDog.body_height`), read once per step."""
        if upright < self.limits.min_upright:
            return "upright"
        if height < self.limits.min_body_height_m:
            return "body_height"
        if self.robot.body_touches_floor():
            return "body_contact"
        return None

    def _reward_terms(
        self,
        x_velocity: float,
        y_velocity: float,
        power_w: float,
        action: np.ndarray,
        healthy: bool,
        heading: float,
    ) -> dict[str, float]:
        w = self.weights
        if self.target_speed is None:
            forward = w.forward * x_velocity
        else:
            forward = w.forward * math.exp(-(((x_velocity - self.target_speed) / w.tracking_sigma_m_s) ** 2))
        return {
            "reward_forward": forward,
            "reward_healthy": w.healthy if healthy else 0.0,
            "reward_energy": -w.energy * power_w,
            "reward_action": -w.action * float(action @ action),
            "reward_drift": -w.drift * y_velocity**2,
            "reward_yaw": -w.yaw * heading**2,
        }

    def _add_reset_noise(self) -> None:
        if self.reset_noise_scale == 0.0:
            mujoco.mj_forward(self.model, self.data)
            return
        s = self.reset_noise_scale
        # the free joint's 7 position / 6 velocity coordinates stay as the stand pose put them
        self.data.qpos[7:] += self.np_random.uniform(-s, s, self.model.nq - 7)
        self.data.qvel[6:] += self.np_random.uniform(-s, s, self.model.nv - 6)
        mujoco.mj_forward(self.model, self.data)

    def _get_obs(self, foot_contacts: np.ndarray, height: float, heading: float, phase: float) -> np.ndarray:
        """Write the observation into ``self._obs`` and return it (the env's own array: hand out
        copies), from the step's foot contacts, torso height and heading, and oscillator phase.

        Rows 0-37 are gathered from :class:`_ObservationSources` in one go: each small numpy
        call costs about as much as the data it moves, so fewer calls is faster.
        """
        obs, generator, n = self._obs, self.generator, self._n_rows
        if generator is None:  # direct: rows 0-31, then the previous action
            obs[:n] = self._observer.read_body(height, heading, foot_contacts)
        else:
            obs[:38] = self._observer.read(height, heading, foot_contacts, phase, self._legs_now, self.r0)
            if self._obs_gait is not generator.gait:  # the encoding changes only at gait switches
                obs[38:46] = self._gait_encoding()
                self._obs_gait = generator.gait
        obs[n:] = self._prev_action
        return obs

    def _gait_encoding(self) -> np.ndarray:
        """cos, sin of each leg's commanded phase, interleaved (cached per gait: it changes only at
        switches)."""
        gait = self.generator.gait
        if self._encoded_gait is not gait:
            phases = 2.0 * np.pi * np.asarray(gait.phases)
            self._gait_code = np.column_stack([np.cos(phases), np.sin(phases)]).ravel()
            self._encoded_gait = gait
        return self._gait_code

    def _info(
        self,
        x: float | None = None,
        y: float | None = None,
        foot_contacts: np.ndarray | None = None,
        phase: float | None = None,
    ) -> dict[str, Any]:
        """The per-step info (fresh containers); the torso's x, y, the foot contacts and the
        oscillator phase if the caller has them already."""
        generator = self.generator
        if x is None or y is None:
            x, y = self.robot.body_xy()
        # one literal per mode: building the residual mode's dict in one go is 0.2 us cheaper per
        # step than adding its rhythm keys to the shared ones (measured; bench_env sits at its bar)
        if generator is None:  # direct: the gait only labels the episode, and there is no rhythm
            return {
                "t_s": self.t,
                "gait": self._gait.name,
                "gait_table": self._target_table.copy(),
                "x_position": x,
                "y_position": y,
                "foot_contacts": self.robot.foot_contacts() if foot_contacts is None else foot_contacts,
                "hip_targets": self._last_hip_targets.copy(),
            }
        return {
            "t_s": self.t,
            "gait": generator.gait.name,
            "gait_table": self._target_table.copy(),
            "frequency_hz": generator.frequency_hz,
            "oscillator_phase": generator.oscillator_phase if phase is None else phase,
            "x_position": x,
            "y_position": y,
            "foot_contacts": self.robot.foot_contacts() if foot_contacts is None else foot_contacts,
            "hip_targets": self._last_hip_targets.copy(),
            "mapping": self._mapping_info.copy(),
        }

    # --- rendering ------------------------------------------------------------------------

    def render(self):
        """``rgb_array``: an (height, width, 3) uint8 frame from the camera (the tracking one by
        default); ``depth_array``: an (height, width) float32 depth image in metres;
        ``rgbd_tuple``: both, as ``(rgb, depth)``. The first frame makes the GL context."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            return self._render_human()
        return self._frames.render(self.data, self.render_mode)

    @property
    def dt(self) -> float:
        """Seconds per ``step``: ``frame_skip`` physics steps (Gymnasium's MuJoCo ``dt``)."""
        return self.control_dt

    def state_vector(self) -> np.ndarray:
        """qpos and qvel, concatenated, as in Gymnasium's MuJoCo envs."""
        return np.concatenate([self.data.qpos.flat, self.data.qvel.flat])

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Set the physics' qpos and qvel and recompute what follows from them (``mj_forward``), as
        Gymnasium's MuJoCo envs do; the generator and the episode clock are left alone."""
        qpos, qvel = real_array("qpos", qpos), real_array("qvel", qvel)
        if qpos.shape != (self.model.nq,) or qvel.shape != (self.model.nv,):
            raise ValueError(
                f"set_state needs qpos of shape ({self.model.nq},) and qvel of shape ({self.model.nv},), "
                f"got {qpos.shape} and {qvel.shape}"
            )
        if not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))):
            raise ValueError("set_state needs finite qpos and qvel")
        self.data.qpos[:], self.data.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.model, self.data)

    def _render_human(self) -> None:
        if self._viewer is None:
            if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
                raise RuntimeError(
                    "render_mode='human' needs a display (DISPLAY is not set); use render_mode='rgb_array' "
                    "on headless machines"
                )
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
        self._viewer.sync()

    def close(self) -> None:
        """Release the renderer and viewer."""
        self._frames.close()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def __getstate__(self):
        # the viewer holds a GL context, which cannot be pickled (the frames drop their own)
        state = self.__dict__.copy()
        state["_viewer"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if hasattr(self, "_residual"):  # pickling turned the views of the residual buffer into copies
            self._residual_views()


class _ObservationSources:
    """Observation rows 0-37 (see :class:`CPGQuadEnv`), from as few numpy calls as possible.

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
    "LEGS",
    "MAX_FREQUENCY_HZ",
    "CPGQuadConfig",
    "CPGQuadEnv",
    "HealthLimits",
    "RewardWeights",
    "ScheduleEntry",
    "check_frequency",
    "frame_skip_control_dt",
    "parse_schedule",
]
