"""Benchmark CPGQuad-v0's step cost against a bare MuJoCo loop on the same model.

    python scripts/bench_env.py [--steps 2000] [--repeats 5] [--block 100]

Prints env steps per second, simulated seconds per wall second, the overhead ratio against a
bare loop of ``mujoco.mj_step`` doing the same substeps and the same ctrl updates (the env's
own hip targets, replayed), and Gymnasium's Ant-v5 steps per second as a familiar reference.

The env and the bare loop take turns, ``--block`` control steps each, through the same
trajectory: the machine is shared, and a slowdown that lasts longer than a block then hits both
alike. Each repeat's ratio is its total env time over its total bare time; the figure is the
median over repeats, printed with the lowest and highest. Throughputs are the best repeat's.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np

from cpg_env.core.env import CPGQuadEnv


def replayed_targets(env: CPGQuadEnv, n_steps: int) -> np.ndarray:
    """The hip targets of ``n_steps`` zero-action control steps from seed 0, (n_steps, n_substeps, 4)."""
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    targets = np.empty((n_steps, env.frame_skip, 4))
    for step in range(n_steps):
        offsets, scales = env.drive.residual(action)
        targets[step] = offsets + scales * env.generator.advance(env.dt, env.frame_skip)
    return targets


def time_interleaved(env: CPGQuadEnv, targets: np.ndarray, block: int) -> tuple[float, float]:
    """Wall seconds of the env and of the bare loop over the same steps, taking turns by block.

    The env steps with zero actions from seed 0 (resetting on episode end); the bare loop writes
    the same hip targets into its own MjData and steps it.
    """
    model, data = env.model, mujoco.MjData(env.model)
    hip_ids = env.robot.hip_actuator_ids
    mujoco.mj_resetDataKeyframe(model, data, 0)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    env_s = bare_s = 0.0
    for first in range(0, len(targets), block):
        chunk = targets[first : first + block]
        start = time.perf_counter()
        for _ in range(len(chunk)):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        env_s += time.perf_counter() - start
        start = time.perf_counter()
        for step_targets in chunk:
            for substep_targets in step_targets:
                data.ctrl[hip_ids] = substep_targets
                mujoco.mj_step(model, data)
        bare_s += time.perf_counter() - start
    return env_s, bare_s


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
    """Run the timings and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="control steps per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--block", type=int, default=100, help="control steps per turn of env and bare loop")
    parser.add_argument("--gait", default="trot")
    args = parser.parse_args(argv)
    if min(args.steps, args.repeats, args.block) < 1:
        parser.error("--steps, --repeats and --block must be >= 1")
    env = CPGQuadEnv(gait=args.gait)
    targets = replayed_targets(env, args.steps)
    ratios, env_s, bare_s, ant_s = [], math.inf, math.inf, math.inf
    for _ in range(args.repeats):
        env_time, bare_time = time_interleaved(env, targets, args.block)
        ratios.append(env_time / bare_time)
        env_s, bare_s = min(env_s, env_time), min(bare_s, bare_time)
        ant_s = min(ant_s, time_ant(args.steps))
    figures = {
        "env_steps_per_s": args.steps / env_s,
        "sim_s_per_wall_s": args.steps * env.dt / env_s,
        "bare_steps_per_s": args.steps / bare_s,
        "overhead_ratio": statistics.median(ratios),
        "overhead_ratio_min": min(ratios),
        "overhead_ratio_max": max(ratios),
        "ant_v5_steps_per_s": args.steps / ant_s,
    }
    print(
        f"CPGQuad-v0 ({args.gait}, control_dt {env.dt} s, {env.frame_skip} substeps of "
        f"{env.model.opt.timestep} s; {args.repeats} repeats of {args.steps} steps, in turns of {args.block})"
    )
    print(f"  env steps/s                  {figures['env_steps_per_s']:10.0f}")
    print(f"  simulated s per wall s       {figures['sim_s_per_wall_s']:10.1f}")
    print(f"  bare mj_step loop steps/s    {figures['bare_steps_per_s']:10.0f}")
    print(
        f"  overhead ratio env / bare    {figures['overhead_ratio']:10.3f}   (target <= 1.25; "
        f"repeats {figures['overhead_ratio_min']:.3f} to {figures['overhead_ratio_max']:.3f})"
    )
    print(f"Gymnasium Ant-v5 steps/s       {figures['ant_v5_steps_per_s']:10.0f}")
    return figures


if __name__ == "__main__":
    main()
