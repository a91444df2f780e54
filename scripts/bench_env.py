"""Benchmark CPGQuad-v0's step cost against a bare MuJoCo loop on the same model.

    python scripts/bench_env.py [--steps 2000] [--repeats 3]

Prints env steps per second, simulated seconds per wall second, the overhead ratio against a
bare loop of ``mujoco.mj_step`` doing the same substeps and the same ctrl updates (the env's
own hip targets, replayed), and Gymnasium's Ant-v5 steps per second as a familiar reference.
Best of ``--repeats`` for every figure: the machine is shared, and the minimum is the run least
disturbed by other work.
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import mujoco
import numpy as np

from cpg_env.env import CPGQuadEnv


def time_env(env: CPGQuadEnv, n_steps: int) -> tuple[float, np.ndarray]:
    """Wall seconds for ``n_steps`` zero-action steps (resetting on episode end), and the hip targets used."""
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    targets = np.empty((n_steps, env.n_substeps, 4))
    start = time.perf_counter()
    for _ in range(n_steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    # replay the same targets in the bare loop: rebuild them outside the timed region
    env.reset(seed=0)
    for step in range(n_steps):
        offsets, scales = env._residual_mapping(action)
        targets[step] = offsets + scales * env.generator.advance(env.control_dt, env.n_substeps)
    return elapsed, targets


def time_bare_loop(env: CPGQuadEnv, targets: np.ndarray) -> float:
    """Wall seconds for the same substeps and ctrl writes with nothing else."""
    model, data = env.model, mujoco.MjData(env.model)
    hip_ids = env.robot.hip_actuator_ids
    mujoco.mj_resetDataKeyframe(model, data, 0)
    start = time.perf_counter()
    for step_targets in targets:
        for substep_targets in step_targets:
            data.ctrl[hip_ids] = substep_targets
            mujoco.mj_step(model, data)
    return time.perf_counter() - start


def time_ant(n_steps: int) -> float:
    """Wall seconds for ``n_steps`` random-action steps of Gymnasium's Ant-v5."""
    env = gym.make("Ant-v5")
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (n_steps, *env.action_space.shape))
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return elapsed


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Run the three timings and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="control steps per timing")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--gait", default="trot")
    args = parser.parse_args(argv)
    env = CPGQuadEnv(gait=args.gait)
    env_s = bare_s = ant_s = math.inf
    for _ in range(args.repeats):
        elapsed, targets = time_env(env, args.steps)
        env_s = min(env_s, elapsed)
        bare_s = min(bare_s, time_bare_loop(env, targets))
        ant_s = min(ant_s, time_ant(args.steps))
    figures = {
        "env_steps_per_s": args.steps / env_s,
        "sim_s_per_wall_s": args.steps * env.control_dt / env_s,
        "bare_steps_per_s": args.steps / bare_s,
        "overhead_ratio": env_s / bare_s,
        "ant_v5_steps_per_s": args.steps / ant_s,
    }
    print(
        f"CPGQuad-v0 ({args.gait}, control_dt {env.control_dt} s, {env.n_substeps} substeps of {env.model.opt.timestep} s)"
    )
    print(f"  env steps/s                  {figures['env_steps_per_s']:10.0f}")
    print(f"  simulated s per wall s       {figures['sim_s_per_wall_s']:10.1f}")
    print(f"  bare mj_step loop steps/s    {figures['bare_steps_per_s']:10.0f}")
    print(f"  overhead ratio env / bare    {figures['overhead_ratio']:10.3f}   (target <= 1.25)")
    print(f"Gymnasium Ant-v5 steps/s       {figures['ant_v5_steps_per_s']:10.0f}")
    return figures


if __name__ == "__main__":
    main()
