"""CPGQuad-v0: the GhostDog-like quadruped in MuJoCo, with a CPG as its open-loop backbone."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from cpg_env.core.drives import ActionCheck, make_drive
from cpg_env.core.env_config import (
    DEFAULT_CONTROL_DT_S,
    MAX_FREQUENCY_HZ,
    CPGQuadConfig,
    HealthLimits,
    RewardWeights,
    check_frequency,
)
from cpg_env.core.gaits import LEGS, Gait, resolve_gait
from cpg_env.core.mapping import load_mapping_table
from cpg_env.core.mujoco_conventions import (
    HAS_DISPLAY,
    RENDER_MODES,
    DivergenceWatch,
    MujocoConventions,
    check_render_mode,
    frame_skip_control_dt,
)
from cpg_env.core.observation import (
    DIRECT_OBSERVATION_PARTS,
    OBSERVATION_PARTS,
    OBSERVATION_SLICES,
    ObservationSources,
)
from cpg_env.core.perturbations import Perturbations, episode_settings
from cpg_env.core.rewards import REWARD_NAMES, Reward
from cpg_env.core.robot import GhostDog
from cpg_env.core.schedule import RESET_OPTIONS, ScheduleEntry, check_reset_options, parse_schedule
from cpg_env.core.terrain import Ground


class CPGQuadEnv(MujocoConventions, gym.Env):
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
    | 9      | torso height (with terrain: above the ground under it) | m           |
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

    ## Info
    ``reset`` and ``step`` return ``info`` with the keys of :data:`cpg_env.core.info_keys.INFO_KEYS`
    (``step`` adds the reward terms and the step's motion; direct mode has no ``frequency_hz``,
    ``oscillator_phase`` or ``mapping``), and with perturbations or terrain on those of
    :data:`~cpg_env.core.info_keys.PERTURBATION_INFO_KEYS`.

    ## Arguments
    ``CPGQuadEnv(config=None, *, render_mode=None, width=480, height=360, camera_name=None,
    camera_id=None, default_camera_config=None, frame_skip=None, **settings)``.

    Rendering, cameras and ``frame_skip`` are as in Gymnasium's MuJoCo envs: see
    :class:`cpg_env.core.mujoco_conventions.MujocoConventions`, which documents them.

    The settings are the fields of :class:`cpg_env.core.env_config.CPGQuadConfig`, where each is
    documented and checked, given as one ``config``, as keywords (``gym.make("CPGQuad-v0",
    gait="pace", r0=0.8)``), or both (the keywords change the config's fields); ``env.config``
    holds them, checked: each setting has this one name.

    In direct mode no rhythm generator is built: ``gait`` only labels the episode (``reset``
    refuses the ``frequency_hz`` and ``schedule`` options).

    The commanded phases are the gait table's with the hind legs ``hind_delay_cycles`` earlier
    (:class:`HipMapping`), so that the footfalls follow the table (``info["gait_table"]``).

    ``reset(options=...)`` accepts ``gait``, ``frequency_hz``, ``schedule`` (a list of
    ``{"time_s", "gait", "frequency_hz"}`` switches applied during the episode), and ``pushes``,
    ``body`` and ``terrain`` (below). A schedule's gait switch brings the new gait's own mapping
    and tuned frequency (an entry's ``frequency_hz``, or the env's ``frequency_hz`` or ``mapping``
    setting, wins), moved in over ``switch_ramp_cycles`` with the chain lags (the sine table and an
    unramped CPG take them at once); ``info["mapping"]`` and ``info["frequency_hz"]`` say where they are.

    ## Perturbations and terrain
    Off by default (nothing is drawn, nothing moves); settings and ``reset`` options: ``pushes``
    and ``body`` (:mod:`cpg_env.core.perturbations`: kicks; masses, friction, springs, gains,
    latency and noise drawn at each reset), ``terrain`` (:mod:`cpg_env.core.terrain`: a slope,
    rough ground or steps; the torso height is then above the ground under it). ``info`` has them.

    ## Gymnasium's MuJoCo conventions
    ``dt``, ``frame_skip``, ``init_qpos``/``init_qvel``, ``state_vector()``, ``set_state()``, the
    cameras and render modes, with the same meaning (:mod:`cpg_env.core.mujoco_conventions`, which
    says why the env does not subclass ``MujocoEnv``). ``CPGQuad-v0`` is registered with
    ``max_episode_steps=1000``; :func:`cpg_env.make` matches the count to other settings.

    ## How it is built
    As Gymnasium's ``ant_v5.py``: ``step`` reads the torso's position, simulates, reads it again,
    and composes the step from named parts: the drive (:mod:`~cpg_env.core.drives`), observation
    rows, reward, ground and perturbations, and the MuJoCo plumbing (:mod:`~cpg_env.core.mujoco_conventions`).

    ## Version History
    - v0: initial release; since December 2026 a schedule's gait switch brings that gait's mapping
      and frequency (before: the shared mapping), and perturbations and terrain exist (off by default).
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
        self.ground = Ground(config.xml_file, config.terrain)
        """The floor: the MJCF's own, or terrain (:mod:`cpg_env.core.terrain`)."""
        self.model, self.terrain = self.ground.model, self.ground.terrain
        if frame_skip is not None:
            dt = frame_skip_control_dt(frame_skip, self.model.opt.timestep, settings.get("control_dt"))
            config = CPGQuadConfig.from_kwargs(config, control_dt=dt)
        check_render_mode(render_mode)
        self.config = config
        """The env's settings, checked (:class:`cpg_env.core.env_config.CPGQuadConfig`)."""
        self.data = mujoco.MjData(self.model)
        self.robot = GhostDog(self.model, self.data)
        self.robot.set_spine_target(config.spine_target_rad)
        self._init_mujoco(render_mode, width, height, camera_name, camera_id, default_camera_config)
        self._default_gait = resolve_gait(config.gait)
        # cpg_env/configs/mapping.yaml, read once here: each episode's tuned set is looked up, not re-read
        self.drive = make_drive(config, load_mapping_table())
        """The hip drive (:mod:`cpg_env.core.drives`): what an action means, and what runs the hips."""
        self.reward = Reward(config.reward_weights, config.target_speed, config.control_dt)
        """The reward's terms and the gait-keeping score's state (:mod:`cpg_env.core.rewards`)."""
        n_actions = self.drive.n_actions
        self.action_space = spaces.Box(-1.0, 1.0, (n_actions,), np.float32)
        self._parts = self.drive.observation_parts
        self._n_rows = sum(size for _, size in self._parts)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self._n_rows + n_actions,), np.float32)
        self._check_action = ActionCheck(self.action_space.shape)
        self.robot.reset_to_stand()
        self.init_qpos, self.init_qvel = self.data.qpos.copy(), self.data.qvel.copy()
        """The stand keyframe's state, which ``reset`` adds its noise to."""
        self._prev_action = np.zeros(n_actions)
        self._obs = np.zeros(self.observation_space.shape, np.float32)
        """The last finite observation, rewritten in place by :meth:`_observe`; only copies go out."""
        self._sources = ObservationSources(self.robot, self._parts, n_actions)
        self.perturbations = Perturbations(self.robot, self._parts)
        """This episode's kicks, body, servo delay and observation noise (:mod:`cpg_env.core.perturbations`)."""
        self._divergence = DivergenceWatch(self.data)
        self._step_refusal: str | None = "step() before reset(): call reset() first, which starts the episode"
        """Why ``step`` is refused until ``reset`` (None: it is not): set here, since there is no
        episode yet, and by a non-finite termination, after which the physics is at the stand pose."""

    @property
    def generator(self):
        """The rhythm generator (:mod:`cpg_env.core.generators`); None in direct mode, which runs none."""
        return self.drive.generator

    @property
    def generator_kind(self) -> str | None:
        """The rhythm generator's kind (one of GENERATORS in cpg_env/core/generators.py); None in direct mode."""
        return self.drive.generator_kind

    @property
    def mapping(self):
        """This episode's :class:`HipMapping` (None in direct mode)."""
        return self.drive.mapping

    @property
    def episode_gait(self) -> Gait:
        """The gait this episode started in (a schedule may switch the generator's later)."""
        return self._gait

    # --- episode --------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Stand the robot, settle the drive on this episode's gait, return (obs, info)."""
        super().reset(seed=seed)
        # until this reset is through: one that raises leaves no episode to step on
        self._step_refusal = "the last reset() raised an error; call reset() again before stepping"
        options = check_reset_options(options)
        pushes, body = episode_settings(options, self.config)
        gait = resolve_gait(options["gait"]) if options.get("gait") is not None else self._default_gait
        self._gait, self._target_table = gait, gait.as_dict()
        self.drive.reset(gait, options)
        self.perturbations.restore()  # the last episode's body undone before the new ground is laid
        # the ground's seed drawn before the reset noise, so that a seed's pose is the same on any ground
        if self.ground.begin_episode(options.get("terrain"), self.np_random):
            self.ground.show(self._frames, self._viewer)
        self._ground_info = self.ground.info()
        self.robot.reset_to_stand()
        self.ground.place_robot(self.data, self.robot.root_qpos, self.robot.foot_positions())
        self._add_reset_noise()
        # drawn after the reset noise, so that a seed starts from the same pose with them or without
        if self.perturbations.start(pushes, body, self.np_random):
            mujoco.mj_forward(self.model, self.data)  # the new masses' contact forces and sensors
        self._divergence.mark()
        self.t = 0.0
        self._prev_action = np.zeros(self.action_space.shape[0])
        self._last_hip_targets = self.drive.hip_targets_now()
        x, y, height, _, heading = self.robot.torso_pose()
        height = self.ground.height_above(x, y, height)
        contacts, phase = self.robot.foot_contacts(), self.drive.phase
        self.reward.reset(gait, phase, contacts)
        self._observe(contacts, height, heading, phase)
        self._step_refusal = None
        return self._obs.copy(), self._info(*self.robot.body_xy(), contacts, phase)

    def step(self, action):
        """Hold the action for one control step while the drive sets the hips at every substep."""
        if self._step_refusal is not None:  # no episode yet, or one that ended on a non-finite state
            raise RuntimeError(self._step_refusal)
        action = self._check_action(action)
        for gait in self.drive.switches(self.t):  # a schedule's gait switch: the feet are scored on it
            self._target_table = gait.as_dict()
            self.reward.switch(gait)
        x_before, y_before = self.robot.body_xy()
        self.perturbations.kick(self.t)
        hip_targets = self.drive.hip_targets(action, self.dt, self.frame_skip)
        energy_j = self.robot.step_hip_targets(self.perturbations.delayed(hip_targets))
        self.t += self.dt
        x_after, y_after, height, upright, heading = self.robot.torso_pose()
        height = self.ground.height_above(x_after, y_after, height)  # above the ground under it
        if self._divergence.step_diverged(self.robot):
            return self._end_on_divergence(x_after, y_after)

        # on Python floats: the same IEEE operations as on a (2,) array, at a fraction of the cost
        x_velocity, y_velocity = (x_after - x_before) / self.dt, (y_after - y_before) / self.dt
        power_w = energy_j / self.dt
        reason = self.config.health_limits.fall_reason(upright, height, self.robot.body_touches_floor)
        contacts, phase = self.robot.foot_contacts(), self.drive.phase
        reward, terms = self.reward(
            x_velocity, y_velocity, power_w, action, reason is None, heading, contacts, phase
        )
        # the last row is only read (info copies it), so a view of this step's fresh targets will do
        self._prev_action, self._last_hip_targets = action, hip_targets[-1]
        self._observe(contacts, height, heading, phase)
        terminated = reason is not None and self.config.terminate_when_unhealthy
        truncated = self.t >= self.config.time_limit_s - 1e-9 and not terminated
        info = self._info(x_after, y_after, contacts, phase)
        info.update(terms, x_velocity=x_velocity, y_velocity=y_velocity, mechanical_power_w=power_w)
        info.update(termination_reason=reason if terminated else None, fallen=reason is not None)
        # a feedback generator's sensory input, after the step's phase is recorded, so a phase reset
        # can never move the phase at which the touchdown that caused it is scored
        self.drive.sense(contacts)
        if self.render_mode == "human":
            self.render()
        return self._obs.copy(), float(reward), terminated, truncated, info

    # --- the parts ------------------------------------------------------------------------

    def _end_on_divergence(self, x: float, y: float):
        """End the episode on the last finite observation (never hand out NaNs), paying nothing."""
        info = self._info(x, y, self.robot.foot_contacts(), self.drive.phase)
        info |= {"termination_reason": "non_finite"} | dict.fromkeys(REWARD_NAMES, 0.0)
        self.robot.reset_to_stand()
        # the physics was put back to the standing pose: a step from there is no episode's
        self._step_refusal = (
            "the episode ended on a non-finite physics state (termination_reason 'non_finite'); "
            "call reset() before stepping again"
        )
        self._divergence.mark()
        return self._obs.copy(), 0.0, True, False, info

    def _add_reset_noise(self) -> None:
        s = self.config.reset_noise_scale
        if s != 0.0:
            # the free joint's 7 position / 6 velocity coordinates stay as the stand pose put them
            self.data.qpos[7:] += self.np_random.uniform(-s, s, self.model.nq - 7)
            self.data.qvel[6:] += self.np_random.uniform(-s, s, self.model.nv - 6)
        mujoco.mj_forward(self.model, self.data)

    def _observe(self, contacts: np.ndarray, height: float, heading: float, phase: float) -> None:
        """Write the observation into ``self._obs`` (the env's own array: hand out copies): the
        drive's rows, then the previous action."""
        self.drive.observe(self._obs, self._sources, height, heading, contacts, phase, self._prev_action)
        self.perturbations.add_noise(self._obs, self.np_random)

    def _info(self, x: float, y: float, contacts: np.ndarray, phase: float) -> dict[str, Any]:
        """The per-step info (fresh containers), from the torso's x, y, the contacts and the phase."""
        info = {
            "t_s": self.t,
            "gait": self.drive.gait.name,
            "gait_table": self._target_table.copy(),
            "x_position": x,
            "y_position": y,
            "foot_contacts": contacts,
            "hip_targets": self._last_hip_targets.copy(),
        }
        info.update(self._ground_info, **self.drive.info(phase))  # (the ground's: the episode's, immutable)
        return info | self.perturbations.info() if self.perturbations.active else info


__all__ = [
    "DIRECT_OBSERVATION_PARTS",
    "HAS_DISPLAY",
    "LEGS",
    "MAX_FREQUENCY_HZ",
    "OBSERVATION_PARTS",
    "OBSERVATION_SLICES",
    "RENDER_MODES",
    "RESET_OPTIONS",
    "REWARD_NAMES",
    "CPGQuadConfig",
    "CPGQuadEnv",
    "HealthLimits",
    "RewardWeights",
    "ScheduleEntry",
    "check_frequency",
    "frame_skip_control_dt",
    "parse_schedule",
]
