"""What each key of ``CPGQuad-v0``'s ``info`` means: the env's reference, and the docs' table
(docs/_ext/cpgquad_docs.py checks it against a real env's keys, so neither can drift)."""

from __future__ import annotations

INFO_KEYS: dict[str, str] = {
    "t_s": "simulated time since reset (s)",
    "gait": "the gait running now (a schedule switches it)",
    "gait_table": "its footfall table, leg -> lag behind LF (cycles)",
    "x_position": "torso x, forward (m)",
    "y_position": "torso y, lateral (m)",
    "foot_contacts": "touch sensor per foot, LF, LH, RH, RF",
    "hip_targets": "the hip servo targets at the last substep (rad)",
    "frequency_hz": "the CPG's frequency now (Hz)",
    "oscillator_phase": "angle of the LF oscillator (y0, y1) in (-pi, pi] (rad)",
    "mapping": "the episode's hip mapping, field -> value (rad, cycles, fractions)",
    "reward_forward": 'the forward (or speed-tracking) term, with its sign ("Rewards")',
    "reward_healthy": "the healthy term, with its sign",
    "reward_energy": "the energy term, with its sign",
    "reward_action": "the action term, with its sign",
    "reward_drift": "the drift term, with its sign",
    "reward_yaw": "the yaw term, with its sign",
    "reward_gait": "the gait term, with its sign",
    "x_velocity": "torso x displacement over the step / control_dt (m/s)",
    "y_velocity": "the same sideways (m/s)",
    "mechanical_power_w": "mean over the step's substeps of the sum of abs(tau * qdot) (W)",
    "termination_reason": 'why the episode terminated ("Episode End"), else None',
    "fallen": "whether the robot is fallen now, whether or not that terminates",
}
"""Every key of a plain env's ``info`` (``reset``'s and ``step``'s), and its meaning."""

PERTURBATION_INFO_KEYS: dict[str, str] = {
    "push_dv": "with pushes on: this step's kick, the torso's world (x, y) velocity change (m/s), zeros when none",
    "push_impulse_ns": "with pushes on: the kick's impulse, total mass times push_dv (N s)",
    "body": "with a body on: the episode's drawn values and the total mass (kg)",
    "terrain": "with terrain on: the episode's ground kind (flat, slope, rough or steps)",
    "terrain_slope_deg": "with terrain on: the floor's tilt, uphill along +x (deg)",
    "terrain_roughness_m": "with terrain on: the rough ground's height amplitude (m)",
    "terrain_step_height_m": "with terrain on: the steps' riser height (m)",
    "terrain_seed": "with terrain on: the seed the episode's ground was drawn from",
}
"""The keys ``info`` gains with perturbations or terrain on (:mod:`cpg_env.core.perturbations`,
:mod:`cpg_env.core.terrain`)."""

__all__ = ["INFO_KEYS", "PERTURBATION_INFO_KEYS"]
