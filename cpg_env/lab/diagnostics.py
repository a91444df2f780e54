"""Why a gait does or does not entrain: the body's own figures, measured in MuJoCo.

Four measurements, each a reason a foot can miss its one footfall per CPG cycle:

* **vertical spring-mass frequency** of the front and the hind leg pairs standing (knee springs
  against their load): a gait near it rides that bounce instead of the CPG;
* **swing-foot clearance**: how high the foot gets between lift-off and touchdown, and how much of
  its hip's forward swing it spends on the ground (a foot still down while its hip swings forward
  drags, and lands again half a cycle later: the hind double step);
* **hip servo tracking lag**: how far the hip angle trails its target, in cycles of the gait;
* **front/hind load split**: the share of the weight on the front feet, standing and during the gait.

The gait figures come from the benchmark's own rollout (:func:`cpg_env.lab.rollout.rollout`) with a
recorder that reads what the trace does not hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.mapping import HipMapping
from cpg_env.core.robot import FOOT_RADIUS_M, GhostDog, load_model
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.metrics import DEFAULT_CONTACT_DEBOUNCE_S, LEGS, debounce_contacts, debounce_samples
from cpg_env.lab.rollout import default_warmup_s, rollout

STAND_SETTLE_S = 1.5
"""How long the robot stands with its hips at the mapping's offsets before it is measured."""


@dataclass(frozen=True)
class Stance:
    """The standing robot's load split and vertical spring-mass frequencies, front and hind."""

    front_load_fraction: float
    """Share of the weight on LF and RF."""
    vertical_frequency_hz: tuple[float, float]
    """(front, hind) sqrt(k / m) / 2 pi of each leg pair: k = 2 k_knee / d^2 with d the knee's
    lever arm (horizontal knee-to-foot distance), m the pair's share of the weight. Damping lowers
    the ringing frequency a little; the knee's damping ratio is a few percent."""


def stance(mapping: HipMapping, xml_file: str = "ghostdog.xml") -> Stance:
    """Stand with the hips at the mapping's offsets for ``STAND_SETTLE_S`` and measure."""
    model = load_model(xml_file)
    data = mujoco.MjData(model)
    robot = GhostDog(model, data)
    robot.reset_to_stand()
    robot.set_hip_targets(mapping.offsets())
    for _ in range(round(STAND_SETTLE_S / model.opt.timestep)):
        mujoco.mj_step(model, data)
    forces = robot.foot_forces_n()
    feet = robot.foot_positions()
    frequencies = []
    for pair in ((0, 3), (1, 2)):
        pair_mass_kg = forces[list(pair)].sum() / -model.opt.gravity[2]
        stiffness = 0.0
        for leg in pair:
            knee = model.jnt_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{LEGS[leg]}_knee")]
            arm_m = abs(feet[leg, 0] - data.xpos[knee, 0])
            stiffness += (
                float(
                    model.jnt_stiffness[
                        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{LEGS[leg]}_knee")
                    ]
                )
                / arm_m**2
            )
        frequencies.append(
            math.sqrt(stiffness / pair_mass_kg) / (2 * math.pi) if pair_mass_kg > 0 else math.nan
        )
    total = forces.sum()
    return Stance(
        front_load_fraction=float(forces[[0, 3]].sum() / total) if total > 0 else math.nan,
        vertical_frequency_hz=(frequencies[0], frequencies[1]),
    )


class _BodyRecorder:
    """Per control step: hip angles, foot heights and foot forces (what the trace lacks)."""

    def begin_episode(self, env: gym.Env, observation: np.ndarray, info: Any, label: str) -> None:
        self.hips, self.feet_z, self.forces = [], [], []
        self._record(env)

    def record_step(
        self, env: gym.Env, observation: np.ndarray, action: np.ndarray, reward: float, info: Any
    ) -> None:
        self._record(env)

    def end_episode(self, env: gym.Env) -> None:
        pass

    def _record(self, env: gym.Env) -> None:
        robot = env.unwrapped.robot
        self.hips.append(robot.hip_angles())
        self.feet_z.append(robot.foot_positions()[:, 2] - FOOT_RADIUS_M)
        self.forces.append(robot.foot_forces_n())


@dataclass(frozen=True)
class GaitBody:
    """One gait episode's body figures (per-leg arrays in LEGS order)."""

    gait: str
    frequency_hz: float
    front_load_fraction: float
    """Share of the summed foot forces carried by LF and RF, averaged over the scored window."""
    swing_clearance_m: np.ndarray
    """Mean over swings of the highest the foot bottom gets between lift-off and touchdown."""
    forward_swing_contact_fraction: np.ndarray
    """Fraction of the samples with the hip target moving forward in which the foot is down."""
    hip_lag_cycles: np.ndarray
    """Lag of the hip angle behind its target (cross-correlation peak), in cycles of the gait."""
    fell: bool


def gait_body(
    gait: str,
    mapping: HipMapping,
    frequency_hz: float,
    *,
    seed: int = 0,
    episode_s: float = 10.0,
    xml_file: str = "ghostdog.xml",
) -> GaitBody:
    """Run the open-loop gait once and measure the body through it (after the warm-up)."""
    env = CPGQuadEnv(
        gait=gait, frequency_hz=frequency_hz, mapping=mapping, time_limit_s=episode_s, xml_file=xml_file
    )
    recorder = _BodyRecorder()
    try:
        trace, extras = rollout(env, ZeroResidual(name="cpg_tuned"), seed, recorder=recorder)
    finally:
        env.close()
    dt = extras.control_dt_s
    steady = trace.t_s >= trace.t_s[0] + default_warmup_s(episode_s)
    contacts = debounce_contacts(trace.contacts, debounce_samples(dt, DEFAULT_CONTACT_DEBOUNCE_S))[steady]
    forces = np.asarray(recorder.forces)[steady]
    feet_z = np.asarray(recorder.feet_z)[steady]
    hips = np.asarray(recorder.hips)[steady]
    targets = extras.hip_targets_rad[steady]
    total = forces.sum(axis=1)
    front = forces[:, [0, 3]].sum(axis=1)
    loaded = total > 0
    clearance = np.full(len(LEGS), np.nan)
    for leg in range(len(LEGS)):
        highs = [feet_z[a:b, leg].max() for a, b in _air_runs(contacts[:, leg])]
        if highs:
            clearance[leg] = float(np.mean(highs))
    forward = np.diff(targets, axis=0, prepend=targets[:1]) > 0
    scuff = np.array(
        [contacts[forward[:, leg], leg].mean() if forward[:, leg].any() else np.nan for leg in range(4)]
    )
    lag = np.array([_lag_s(targets[:, leg], hips[:, leg], dt) * frequency_hz for leg in range(len(LEGS))])
    return GaitBody(
        gait=gait,
        frequency_hz=float(frequency_hz),
        front_load_fraction=float(np.mean(front[loaded] / total[loaded])) if loaded.any() else math.nan,
        swing_clearance_m=clearance,
        forward_swing_contact_fraction=scuff,
        hip_lag_cycles=lag,
        fell=trace.fell,
    )


def _air_runs(down: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) of each whole run of samples in the air, bounded by contact on both sides."""
    edges = np.flatnonzero(np.diff(down.astype(np.int8)))
    lift = [e + 1 for e in edges if down[e]]
    land = [e + 1 for e in edges if not down[e]]
    return [(a, next(b for b in land if b > a)) for a in lift if any(b > a for b in land)]


def _lag_s(target: np.ndarray, actual: np.ndarray, dt: float, max_lag_s: float = 0.2) -> float:
    """The delay of ``actual`` behind ``target`` that best lines them up (whole samples)."""
    a, b = target - target.mean(), actual - actual.mean()
    shifts = range(round(max_lag_s / dt) + 1)
    scores = [float(np.dot(a[: a.size - k], b[k:])) / (a.size - k) for k in shifts]
    return float(np.argmax(scores) * dt)


def diagnosis_row(body: GaitBody, standing: Stance) -> dict[str, Any]:
    """One gait's figures as a flat row (per-leg values joined LF LH RH RF)."""

    def legs(values: np.ndarray, fmt: str) -> str:
        return " ".join("–" if not math.isfinite(v) else format(v, fmt) for v in values)

    return {
        "gait": body.gait,
        "frequency_hz": round(body.frequency_hz, 3),
        "spring_mass_front_hz": round(standing.vertical_frequency_hz[0], 2),
        "spring_mass_hind_hz": round(standing.vertical_frequency_hz[1], 2),
        "front_load_standing": round(standing.front_load_fraction, 3),
        "front_load_in_gait": round(body.front_load_fraction, 3),
        "swing_clearance_mm": legs(1000 * body.swing_clearance_m, ".0f"),
        "down_in_forward_swing": legs(body.forward_swing_contact_fraction, ".2f"),
        "hip_lag_cycles": legs(body.hip_lag_cycles, ".3f"),
        "fell": body.fell,
    }


__all__ = ["GaitBody", "Stance", "diagnosis_row", "gait_body", "stance"]
