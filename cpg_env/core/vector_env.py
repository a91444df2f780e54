"""CPGQuad-v0's native vector env: every robot stepped in one MuJoCo call, every CPG in one product.

``gym.make_vec("CPGQuad-v0", num_envs=16, vectorization_mode="vector_entry_point")`` makes one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cpg_env.core import vector_conventions as conventions
from cpg_env.core.batched import CPGBatch, GhostDogBatch
from cpg_env.core.env import OBSERVATION_SLICES, CPGQuadEnv
from cpg_env.core.env_config import CPGQuadConfig
from cpg_env.core.observation import cos_sin_columns, gait_encoding
from cpg_env.core.rewards import RewardBatch
from cpg_env.core.robot import HIP_RANGE_RAD
from cpg_env.core.vector_conventions import AUTORESET_MODES, default_num_threads, info_row
from cpg_env.core.vector_perturbations import VectorPerturbations

_REASON_NAMES = np.array([None, "upright", "body_height", "body_contact", "non_finite"], dtype=object)
"""``info["termination_reason"]`` by code (0: none)."""


class CPGQuadVectorEnv(VectorEnv):
    """``num_envs`` CPGQuad-v0 robots as one Gymnasium vector env, stepped together.

    Env i with seed s gives the same trajectory as ``gym.make("CPGQuad-v0")`` with the same
    settings reset with seed s, bit for bit on one machine, through autoresets: observations,
    rewards, terminations, truncations and ``info`` (as arrays, with Gymnasium's ``_key`` masks,
    exactly as :class:`gymnasium.vector.SyncVectorEnv` would batch them).

    How: env i is a plain :class:`cpg_env.core.env.CPGQuadEnv`, whose own ``reset`` starts each
    episode. Each step batches what is the same operation for every robot, in the single env's order:

    * the residual on each env's offsets and scales, and the hip targets, as array operations;
    * every ``generator="cpg"`` network advanced by one stacked product (:class:`CPGBatch`);
    * every robot's physics in one ``mujoco.batch`` call on ``num_threads`` threads
      (:class:`GhostDogBatch`), and the torso, contact and energy readings off it;
    * the observation rows, filled by name (:data:`cpg_env.core.env.OBSERVATION_SLICES`).

    Per env, with its own objects: a refused or clipped action's check, a tracked speed's kernel and
    the gait-keeping score (the other reward terms in :class:`cpg_env.core.rewards.RewardBatch`'s
    batched form), generators other than ``"cpg"`` (advanced and fed the contacts one by one), and
    a step in which MuJoCo warned.

    Perturbations and terrain (``pushes``, ``body``, ``terrain``: settings and reset options) run
    as in the single env, from each env's own objects (:mod:`cpg_env.core.vector_perturbations`):
    its reset draws the body and ground into its own MjModel, which the batch then runs it on; its
    kicks, servo delay, noise and ground height are applied to its rows. None costs nothing.

    Refused, with an error naming it: the ``schedule`` reset option (a mid-episode switch changes a
    network's operator; run schedules on ``gym.make`` or a sync vector env), a render mode, and in
    :meth:`from_envs` wrappers that change ``step``. Every env needs the same action mode,
    ``control_dt`` and ``xml_file``, and terrain in all or none (one step shape, one model layout).

    ## Arguments
    ``CPGQuadVectorEnv(num_envs=None, config=None, *, configs=None, max_episode_steps=None,
    autoreset_mode="NextStep", num_threads=None, **settings)``: ``config`` and ``settings`` are
    :class:`cpg_env.core.env.CPGQuadEnv`'s, for every env; ``configs`` gives each env its own (a
    :class:`CPGQuadConfig`, or a mapping of settings that change ``config`` and ``settings``),
    and then ``num_envs`` (if given) must be its length. ``max_episode_steps`` truncates as
    ``gym.make``'s TimeLimit does (``gym.make_vec`` passes the registered 1000); ``autoreset_mode``
    is one of Gymnasium's :class:`AutoresetMode` (``metadata["autoreset_mode"]`` holds it);
    ``num_threads`` defaults to :func:`default_num_threads`.

    ``reset(seed=..., options=...)``: ``seed`` an int (env i gets seed + i) or one per env;
    ``options`` go to every env's reset (``gait``, ``frequency_hz``, ``pushes``, ``body``,
    ``terrain``), and ``reset_mask`` resets only
    the envs it marks, as in Gymnasium's vector envs.
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int | None = None,
        config: CPGQuadConfig | None = None,
        *,
        configs: Sequence[CPGQuadConfig | Mapping[str, Any]] | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        render_mode: str | None = None,
        **settings: Any,
    ) -> None:
        if num_envs is not None and not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if configs is None:
            envs = [CPGQuadEnv(config, render_mode=render_mode, **settings) for _ in range(num_envs or 1)]
        else:
            if num_envs is not None and num_envs != len(configs):
                raise ValueError(f"num_envs={num_envs} but configs has {len(configs)} entries, one per env")
            envs = [self._make_env(entry, config, settings, render_mode) for entry in configs]
        self._setup(envs, max_episode_steps, autoreset_mode, num_threads)

    @staticmethod
    def _make_env(
        entry: CPGQuadConfig | Mapping[str, Any],
        config: CPGQuadConfig | None,
        settings: Mapping[str, Any],
        render_mode: str | None,
    ) -> CPGQuadEnv:
        if isinstance(entry, CPGQuadConfig):
            return CPGQuadEnv(entry, render_mode=render_mode)
        if not isinstance(entry, Mapping):
            raise ValueError(
                f"each of configs must be a CPGQuadConfig or a mapping of settings, got {entry!r}"
            )
        return CPGQuadEnv(config, render_mode=render_mode, **(dict(settings) | dict(entry)))

    @classmethod
    def from_envs(
        cls,
        envs: Sequence[gym.Env],
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
    ) -> CPGQuadVectorEnv:
        """A vector env over envs already made: :class:`CPGQuadEnv` instances, each perhaps inside
        wrappers that change only ``reset`` (such as a gait sampler); their resets run as they are."""
        vector_env = cls.__new__(cls)
        vector_env._setup(list(envs), max_episode_steps, autoreset_mode, num_threads)
        return vector_env

    def _setup(
        self,
        envs: list[gym.Env],
        max_episode_steps: int | None,
        autoreset_mode: AutoresetMode | str,
        num_threads: int | None,
    ) -> None:
        if not envs:
            raise ValueError("a vector env needs at least one env")
        for env in envs:
            conventions.check_reset_only_wrappers(env, CPGQuadEnv)
        self.envs = tuple(envs)
        """The envs, as given (wrappers included): their ``reset`` starts each episode."""
        bases: tuple[CPGQuadEnv, ...] = tuple(env.unwrapped for env in envs)
        self._bases = bases
        first = bases[0]
        for i, base in enumerate(bases):
            conventions.check_same_step(i, base, first)
        n = len(bases)
        self.autoreset_mode, num_threads = conventions.check_vector_settings(
            autoreset_mode, max_episode_steps, num_threads, n
        )
        self.num_envs, self.num_threads, self.max_episode_steps = n, num_threads, max_episode_steps
        self.metadata = {**first.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        self.single_observation_space, self.single_action_space = first.observation_space, first.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.control_dt, self.n_substeps = first.dt, first.frame_skip
        self.action_mode = first.config.action_mode

        self._physics = GhostDogBatch([base.robot for base in bases], self.n_substeps, num_threads)
        self._perturbations = VectorPerturbations(bases, self._physics)
        kinds = [base.generator_kind for base in bases]
        self._cpg_rows = np.array([i for i, kind in enumerate(kinds) if kind == "cpg"], dtype=np.intp)
        self._own_rows = [i for i, kind in enumerate(kinds) if kind not in (None, "cpg")]
        self._feedback_rows = [i for i in self._own_rows if bases[i].generator.takes_feedback]
        self._all_cpg = len(self._cpg_rows) == n
        self._cpg = CPGBatch(len(self._cpg_rows), self.control_dt, self.n_substeps)
        self._cpg_row_of = {int(i): row for row, i in enumerate(self._cpg_rows)}

        self._limits_upright = np.array([b.config.health_limits.min_upright for b in bases])
        self._limits_height = np.array([b.config.health_limits.min_body_height_m for b in bases])
        self._terminates = np.array([b.config.terminate_when_unhealthy for b in bases])
        self._time_limits = np.array([b.config.time_limit_s for b in bases])
        self._r0 = np.array([b.config.r0 for b in bases])[:, None]
        self._reward = RewardBatch([b.reward for b in bases])
        n_act = self.single_action_space.shape[0]
        # each env's residual as its own drive's FastResidual applies it: (a * gain + base) * factor
        self._residual_gain, self._residual_base, self._residual_factor = (
            np.zeros((n, n_act)) for _ in range(3)
        )
        self._t = np.zeros(n)
        self._elapsed = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, *self.single_observation_space.shape), np.float32)
        self._hip_targets = np.zeros((n, 4))
        self._encoding = np.zeros((n, 8))
        self._legs = np.zeros((n, self.n_substeps, 4))
        self._phase = np.full(n, math.nan)
        self._episode_infos = conventions.EpisodeInfos()
        self._ended = np.zeros(n, dtype=bool)
        """Which envs ended at their last step (and have not been reset since)."""
        self._needs_reset = True
        rows = first.observation_structure
        self._action_rows = slice(sum(rows.values()) - n_act, sum(rows.values()))
        self._rhythm = first.generator is not None

    # --- episodes ---------------------------------------------------------------------------

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env (or those ``options["reset_mask"]`` marks); return (obs, infos)."""
        seeds = conventions.seeds_for(self.num_envs, seed)
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"reset options must be a mapping such as {{'gait': 'trot'}}, got {options!r}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options.get("schedule") is not None:
            raise ValueError(
                "CPGQuadVectorEnv does not run the reset option 'schedule' (a mid-episode switch changes "
                "a network's operator mid-episode); use gym.make('CPGQuad-v0') or "
                "gym.make_vec(..., vectorization_mode='sync') for schedules"
            )
        ids = (
            range(self.num_envs)
            if mask is None
            else np.flatnonzero(conventions.check_reset_mask(mask, self.num_envs, self._needs_reset)).tolist()
        )
        infos: dict[str, Any] = {}
        for i in ids:
            _, info = self._reset_env(i, seeds[i], options or None)
            infos = self._add_info(infos, info, i)
        self._needs_reset = False
        return self._obs.copy(), infos

    def _reset_env(self, i: int, seed: int | None = None, options: Mapping[str, Any] | None = None):
        """Env i's own reset, then its state taken into the batches."""
        obs, info = self.envs[i].reset(seed=seed, options=options)
        base = self._bases[i]
        if base.drive.schedule:  # (a wrapper could have passed one on)
            raise ValueError("CPGQuadVectorEnv does not run reset schedules; use gym.make('CPGQuad-v0')")
        self._physics.load(i)
        self._perturbations.start(i)
        row = self._cpg_row_of.get(i)
        if row is not None:
            self._cpg.load(row, base.generator.network)
        if base.generator is not None:
            residual = base.drive.residual
            self._residual_gain[i], self._residual_base[i] = residual.gain, residual.base
            self._residual_factor[i] = residual.factor
            self._phase[i] = info["oscillator_phase"]
        self._t[i], self._elapsed[i], self._ended[i] = base.t, 0, False
        self._obs[i] = obs
        if base.generator is not None:  # the episode's own (clean) encoding: schedules are refused
            self._encoding[i] = gait_encoding(base.generator.gait)
        self._hip_targets[i] = info["hip_targets"]
        # what the episode's step infos repeat, batched by Gymnasium's own rule
        keys = ("gait", "gait_table", "frequency_hz", "mapping") if self._rhythm else ("gait", "gait_table")
        keys += (*base.ground.info(), *(("body",) if "body" in info else ()))
        self._episode_infos.add(self, {key: info[key] for key in keys}, i)
        return obs, info

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env (autoresetting as ``metadata["autoreset_mode"]`` says); return the batch."""
        if self._needs_reset:
            raise gym.error.ResetNeeded("Cannot call CPGQuadVectorEnv.step() before calling reset()")
        mode, ended = self.autoreset_mode, self._ended.copy()
        if mode == AutoresetMode.DISABLED and ended.any():
            raise RuntimeError(
                f"envs {np.flatnonzero(ended).tolist()} ended at the last step; with autoreset_mode "
                "'Disabled' reset them (options={'reset_mask': ...}) before stepping again"
            )
        # next-step autoreset: an env that ended is reset instead of stepped, and its action ignored
        resetting = ended if mode == AutoresetMode.NEXT_STEP else np.zeros_like(ended)
        actions = self._check_actions(actions, resetting)
        stepped = ~resetting
        step = self._step_all(actions, stepped)
        rewards, terminated, truncated = step["reward"], step["terminated"], step["truncated"]
        rewards[resetting], terminated[resetting], truncated[resetting] = 0.0, False, False
        done = (terminated | truncated) & stepped
        if mode == AutoresetMode.SAME_STEP and done.any():
            # an env that ended is reset at once: its step's info and observation go to final_*
            full = self._step_infos(step, stepped)
            infos = conventions.restrict(full, stepped & ~done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done).tolist():
                final_obs[i] = self._obs[i].copy()
            infos |= {"final_obs": final_obs, "_final_obs": done.copy()}
            infos |= {"final_info": conventions.restrict(full, done), "_final_info": done.copy()}
            for i in np.flatnonzero(done).tolist():
                infos = self._add_info(infos, self._reset_env(i)[1], i)
            done[:] = False
        else:
            infos = self._step_infos(step, stepped)
        for i in np.flatnonzero(resetting).tolist():
            infos = self._add_info(infos, self._reset_env(i)[1], i)
        self._ended = done
        return self._obs.copy(), rewards, terminated, truncated, infos

    # --- one step of every env --------------------------------------------------------------

    def _check_actions(self, actions: Any, resetting: np.ndarray) -> np.ndarray:
        """The actions as (num_envs, n) float64, clipped; bad ones refused as the single env refuses
        them (its own check, naming the env). Resetting envs' actions are ignored (zeros)."""
        a = np.array(actions, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {np.shape(actions)}")
        if resetting.any():
            a[resetting] = 0.0
        if not (np.all(np.isfinite(a)) and a.min() >= -1.0 and a.max() <= 1.0):
            for i, base in enumerate(self._bases):
                try:
                    a[i] = base._check_action(a[i])
                except ValueError as error:
                    raise ValueError(f"env {i}: {error}") from error
        return a

    def _step_all(self, actions: np.ndarray, stepped: np.ndarray) -> dict[str, Any]:
        """Every env's control step, as CPGQuadEnv.step computes it; its results by name (the
        perturbations only for the ``stepped`` envs: the others are reset after it)."""
        physics, n, perturbed = self._physics, self.num_envs, self._perturbations.any
        x_before, y_before = physics.torso_xpos[:, 0].copy(), physics.torso_xpos[:, 1].copy()
        if perturbed:
            self._perturbations.kick(self._t, stepped)
        legs_now = None
        if self._rhythm:
            mapped = actions * self._residual_gain
            mapped += self._residual_base
            mapped *= self._residual_factor
            legs = self._advance_generators()
            legs_now = legs[:, -1]
            targets = legs * mapped[:, None, 4:]  # offsets + scales * legs, the second op in place
            targets += mapped[:, None, :4]
        else:
            targets = np.broadcast_to((actions * HIP_RANGE_RAD[1])[:, None, :], (n, self.n_substeps, 4))
        energy_j = physics.step_hip_targets(self._perturbations.delayed(targets) if perturbed else targets)
        self._t += self.control_dt
        self._elapsed += 1
        x, y, height, upright, heading = physics.torso_pose()
        if perturbed:  # above the ground under the torso
            height = self._perturbations.heights(x, y, height)
        # MuJoCo warned in these robots' steps: only then can the state be non-finite (as the single env)
        non_finite = np.zeros(n, dtype=bool)
        for i in np.flatnonzero(physics.last_step_warned).tolist():
            base = self._bases[i]
            non_finite[i] = not base.robot.state_is_finite() or base._divergence.diverged()

        dt = self.control_dt
        x_velocity, y_velocity, power_w = (x - x_before) / dt, (y - y_before) / dt, energy_j / dt
        # the first reason that holds, in the single env's order (upright, height, body contact)
        reason = np.where(physics.body_touches_floor(), 3, 0)
        reason[height < self._limits_height] = 2
        reason[upright < self._limits_upright] = 1
        contacts = physics.foot_contacts()
        if self._rhythm:
            self._phase[self._cpg_rows] = self._cpg.oscillator_phases()
            for i in self._own_rows:
                self._phase[i] = self._bases[i].generator.oscillator_phase
        fine = ~non_finite
        rewards, terms = self._reward(
            x_velocity,
            y_velocity,
            power_w,
            actions,
            reason == 0,
            heading,
            contacts,
            self._phase.tolist(),
            fine,
        )
        if non_finite.any():  # a non-finite step returns the last finite observation
            kept = self._obs[non_finite]
            self._observe(actions, contacts, height, heading, legs_now)
            self._obs[non_finite] = kept
            self._hip_targets[fine] = targets[fine, -1]
        else:
            self._observe(actions, contacts, height, heading, legs_now)
            self._hip_targets[...] = targets[:, -1]
        if perturbed:
            self._perturbations.add_noise(self._obs, fine & stepped)
        fallen = reason != 0
        terminated = (fallen & self._terminates) | non_finite
        truncated = (self._t >= self._time_limits - 1e-9) & ~terminated
        if self.max_episode_steps is not None:  # gym.make's TimeLimit, outside the env
            truncated |= self._elapsed >= self.max_episode_steps
        reason[~terminated] = 0
        reason[non_finite] = 4
        for i in self._feedback_rows:  # after the step's phase is recorded, as the single env
            if fine[i]:
                self._bases[i].generator.sense(contacts[i])
        return {
            "reward": rewards,
            "terminated": terminated,
            "truncated": truncated,
            "terms": terms,
            "x": x,
            "y": y,
            "contacts": contacts,
            "x_velocity": x_velocity,
            "y_velocity": y_velocity,
            "power_w": power_w,
            "reason": reason,
            "fallen": fallen,
            "non_finite": non_finite,
        }

    def _advance_generators(self) -> np.ndarray:
        """Every env's leg outputs at each substep, (num_envs, n_substeps, 4)."""
        if self._all_cpg:
            return self._cpg.advance()
        legs = self._legs
        if len(self._cpg_rows):
            legs[self._cpg_rows] = self._cpg.advance()
        for i in self._own_rows:
            legs[i] = self._bases[i].generator.advance(self.control_dt, self.n_substeps)
        return legs

    def _observe(
        self,
        actions: np.ndarray,
        contacts: np.ndarray,
        height: np.ndarray,
        heading: list[float],
        legs_now: np.ndarray | None,
    ) -> None:
        """Write every env's observation into ``self._obs``: CPGQuadEnv's rows, by name."""
        obs, physics, rows = self._obs, self._physics, OBSERVATION_SLICES
        robot = self._bases[0].robot
        root = robot.root_dof
        gravity_velocity = physics.gravity_and_velocity_in_body()
        obs[:, rows["gravity_in_torso"]] = gravity_velocity[:, :3]
        obs[:, rows["torso_linear_velocity"]] = gravity_velocity[:, 3:]
        obs[:, rows["torso_angular_velocity"]] = physics.qvel[:, root + 3 : root + 6]
        obs[:, rows["torso_height"]] = height[:, None]
        obs[:, rows["heading_cos_sin"]] = cos_sin_columns(heading)
        obs[:, rows["hip_angles"].start : rows["knee_angles"].stop] = physics.qpos[:, robot.joint_qpos_ids]
        obs[:, rows["hip_velocities"].start : rows["knee_velocities"].stop] = physics.qvel[
            :, robot.joint_dof_ids
        ]
        obs[:, rows["foot_contacts"]] = contacts
        if legs_now is not None:
            obs[:, rows["oscillator_phase_cos_sin"]] = cos_sin_columns(self._phase.tolist())
            obs[:, rows["leg_outputs"]] = legs_now / self._r0
            obs[:, rows["gait_encoding"]] = self._encoding  # as the drive writes it, every step
        obs[:, self._action_rows] = actions

    # --- info ---------------------------------------------------------------------------------

    def _step_infos(self, step: Mapping[str, Any], present: np.ndarray) -> dict[str, Any]:
        """The ``present`` envs' step infos, batched as SyncVectorEnv batches the single env's."""
        every_env = {
            "t_s": self._t,
            **({"oscillator_phase": self._phase} if self._rhythm else {}),
            "x_position": step["x"],
            "y_position": step["y"],
            "foot_contacts": step["contacts"],
            "hip_targets": self._hip_targets,
            **step["terms"],
            "termination_reason": _REASON_NAMES[step["reason"]],
        }
        moved = {  # a non-finite step's info has no motion keys
            "x_velocity": step["x_velocity"],
            "y_velocity": step["y_velocity"],
            "mechanical_power_w": step["power_w"],
            "fallen": step["fallen"],
        }
        infos = self._perturbations.add_infos(self._episode_infos.copy_for(present), present)
        if present.all() and not step["non_finite"].any():  # the usual step: every column, every env
            return conventions.add_every_column(infos, every_env | moved)
        infos = conventions.add_columns(infos, every_env, present)
        return conventions.add_columns(infos, moved, present & ~step["non_finite"])

    # --- Gymnasium's vector env attributes ---------------------------------------------------

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:
        """Each env's ``np_random_seed``."""
        return self.get_attr("np_random_seed")

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """Each env's ``np_random``."""
        return self.get_attr("np_random")

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Each env's attribute ``name`` (an env's episode state, such as ``t``, its MjData or its
        CPG, is the batches' between its resets: read a step's from its info)."""
        return tuple(getattr(env, name) for env in self.envs)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Each env's method ``name`` called (or attribute ``name`` read), as :meth:`get_attr` sees them."""
        values = []
        for env in self.envs:
            attr = getattr(env, name)
            values.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(values)

    def close_extras(self, **kwargs: Any) -> None:
        """Close every env and release the physics batch."""
        self._physics.close()
        for env in self.envs:
            env.close()


__all__ = ["AUTORESET_MODES", "CPGQuadVectorEnv", "default_num_threads", "info_row"]
