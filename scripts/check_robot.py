"""Print the GhostDog model's figures: mass, standing height, and open-loop walking speeds.

python scripts/check_robot.py [--duration-s 20] [--xml ghostdog.xml]
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

import mujoco
import numpy as np

from cpg_env.core.robot import LEG_LENGTH_M, LEGS, GhostDog, ghostdog_hip_targets, load_model

CONTROL_TIMESTEP_S = 0.02


def trot_hip_targets(frequency_hz: float) -> Callable[[float], np.ndarray]:
    """Trot (LF+RH, then LH+RF) with GhostDog's front/hind amplitudes and offsets."""
    phases = np.array([0.0, 0.5, 0.0, 0.5])
    front = np.array([leg.endswith("F") for leg in LEGS])
    scale, offset = np.where(front, 0.5, 0.8), np.where(front, 0.1, -0.2)
    return lambda t: offset + scale * np.sin(2 * math.pi * (frequency_hz * t - phases))


def rollout(
    robot: GhostDog, hip_targets: Callable[[float], np.ndarray], duration_s: float
) -> dict[str, float]:
    """Stand, run the targets (recomputed every substep) and report speed and the worst tilt."""
    robot.reset_to_stand()
    model, data = robot.model, robot.data
    start, min_up, touched = robot.body_position(), 1.0, False
    for _ in range(round(duration_s / model.opt.timestep)):
        robot.set_hip_targets(hip_targets(data.time))
        mujoco.mj_step(model, data)
        min_up = min(min_up, robot.torso_upright())
        touched = touched or robot.body_touches_floor()
    moved = robot.body_position() - start
    return {
        "forward_speed_m_s": moved[0] / duration_s,
        "lateral_drift_m": moved[1],
        "min_upright": min_up,
        "body_touched_floor": float(touched),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=20.0)
    parser.add_argument("--xml", default="ghostdog.xml")
    args = parser.parse_args()

    model = load_model(args.xml)
    robot = GhostDog(model, mujoco.MjData(model))
    robot.reset_to_stand()
    print(f"total mass        {robot.total_mass_kg:.2f} kg")
    print(f"timestep          {model.opt.timestep * 1e3:.1f} ms")
    print(f"stand keyframe z  {robot.body_height():.4f} m   LEG_LENGTH_M {LEG_LENGTH_M:.4f} m")
    settled = rollout(robot, lambda t: np.zeros(4), 2.0)
    print(
        f"settled height    {robot.body_height():.4f} m (hips held at 0 for 2 s, drift {settled['lateral_drift_m']:+.4f} m)"
    )
    for name, targets in [
        ("GhostDog bound 1.7 Hz", ghostdog_hip_targets),
        ("trot 1.0 Hz", trot_hip_targets(1.0)),
    ]:
        r = rollout(robot, targets, args.duration_s)
        print(
            f"{name:22s} {r['forward_speed_m_s']:+.3f} m/s over {args.duration_s:g} s, "
            f"lateral drift {r['lateral_drift_m']:+.2f} m, min upright {r['min_upright']:.2f}, "
            f"body touched floor: {bool(r['body_touched_floor'])}"
        )


if __name__ == "__main__":
    main()
