"""Benchmark CPGQuad-v0's native vector env and residual PPO on it, old settings against new.

    python scripts/bench_vector_env.py [--sizes 1 2 4 8 16 32 64] [--threads 1 2] [--steps 4000]
        [--repeats 3] [--async-max 16] [--ppo] [--ppo-steps 300000] [--out bench_vector_env.json]

Env throughput: env steps per second against the number of envs N and of threads, for the native
vector env (:class:`cpg_env.core.vector_env.CPGQuadVectorEnv`), Gymnasium's sync and async vector envs
over ``gym.make`` envs, one single env (one core), and the physics alone (every robot's control
step in one ``mujoco.batch`` call on its gait's hip targets, no env around it: the limit the
native env can reach), beside a bare ``mj_step`` loop on one robot (scripts/bench_env.py's). The
last two bound the native env: it cannot beat the physics alone, which is the bare loop times the
cores' share of the physics, so against the single env it is bounded by that share times the
single env's own overhead over the bare loop (printed as the ceiling). Each repeat times every configuration in turn, so that a slowdown of the
shared machine hits them alike; the figures are each configuration's best repeat, and the ratios
are against the single env's best in the same run. The envs run the shipped trot training settings, with the initial
policy's exploration as actions (Gaussian, std 0.2).

``--ppo``: residual PPO on trot, trained with the old settings (today's: 4 envs x 512 steps in a
DummyVecEnv, batch 256, 10 epochs, 1 torch thread) and the new (the shipped config), seed 0 each,
then each run's checkpoints evaluated deterministically (:func:`agents.analysis.checkpoint_curve.checkpoint_curve`,
the comparison's first seeds): end-to-end env steps per second, and the env steps and training
wall time to the first checkpoint at +20 % of the hand-tuned CPG's speed that kept the gait
(:func:`agents.analysis.checkpoint_curve.steps_to_keep_and_reach`).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import cpg_env  # noqa: F401  (registers CPGQuad-v0)
from agents.analysis.checkpoint_curve import (
    DEFAULT_CHECKPOINT_SEEDS,
    checkpoint_curve,
    steps_to_keep_and_reach,
)
from agents.analysis.comparison import DEFAULT_SEEDS
from agents.config import DEFAULT_CONFIG, Config, resolve_config
from agents.residual_ppo import train
from agents.runs import PROGRESS_FILE
from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.vector_env import CPGQuadVectorEnv, default_num_threads

OLD_SETTINGS: dict[str, Any] = {
    "env": {"vec_env": "dummy", "n_envs": 4},
    "ppo": {"n_steps": 512, "batch_size": 256, "n_epochs": 10},
    "train": {"torch_threads": 1},
}
"""The training settings before the native vector env (the shipped config until then)."""
SPEED_GAIN = 0.20
"""The residual's target: this much faster than the hand-tuned CPG, with the gait kept."""
ACTION_STD = 0.2
"""The actions the env benchmark steps with: the initial policy's exploration (log std -1.6)."""


def env_settings() -> dict[str, Any]:
    """The env settings of the shipped trot training config."""
    return resolve_config(DEFAULT_CONFIG, gait="trot").env.env_kwargs()


def actions_for(n_envs: int, n_actions: int, n_steps: int) -> np.ndarray:
    """(n_steps, n_envs, n_actions) exploration actions, the same for every vectoriser."""
    rng = np.random.default_rng(0)
    return np.clip(rng.normal(0.0, ACTION_STD, (n_steps, n_envs, n_actions)), -1.0, 1.0)


def time_vector_env(env: gym.vector.VectorEnv, actions: np.ndarray) -> float:
    """Env steps per second of ``env`` over ``actions`` (it autoresets), after a few warm-up steps."""
    env.reset(seed=0)
    for step_actions in actions[:3]:
        env.step(step_actions)
    start = time.perf_counter()
    for step_actions in actions:
        env.step(step_actions)
    return actions.shape[0] * actions.shape[1] / (time.perf_counter() - start)


def time_single_env(actions: np.ndarray) -> float:
    """Env steps per second of one single env on this core (the env itself, without gym.make's
    wrappers: the fastest single env there is)."""
    env = CPGQuadEnv(**env_settings())
    env.reset(seed=0)
    start = time.perf_counter()
    for action in actions[:, 0]:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return actions.shape[0] / elapsed


def time_physics(n_envs: int, threads: int, n_steps: int) -> float:
    """Env steps per second of the physics alone: every robot's control step in one batch call,
    walking on the hip targets of its CPG gait (zero residual), computed beforehand."""
    env = CPGQuadVectorEnv(n_envs, num_threads=threads, **env_settings())
    env.reset(seed=0)
    offsets, scales = env._residual_base[:, None, :4], env._residual_factor[:, None, 4:]
    targets = np.array([env._cpg.advance() * scales + offsets for _ in range(n_steps + 1)])
    physics = env._physics
    physics.step_hip_targets(targets[-1])
    start = time.perf_counter()
    for step_targets in targets[:-1]:
        physics.step_hip_targets(step_targets)
    elapsed = time.perf_counter() - start
    env.close()
    return n_steps * n_envs / elapsed


def time_bare_loop(n_steps: int) -> float:
    """Env steps per second of a bare ``mujoco.mj_step`` loop on one robot on this core, writing
    its CPG gait's hip targets (zero residual, computed beforehand) at every substep, as
    scripts/bench_env.py's bare loop: the physics a single env cannot go below."""
    env = CPGQuadEnv(**env_settings())
    env.reset(seed=0)
    no_residual = np.zeros(env.action_space.shape)
    targets = []
    for _ in range(n_steps):
        offsets, scales = env.drive.residual(no_residual)
        targets.append(offsets + scales * env.generator.advance(env.dt, env.frame_skip))
    model, data, hips = env.model, env.data, env.robot.hip_actuator_ids
    start = time.perf_counter()
    for step_targets in targets:
        for substep_targets in step_targets:
            data.ctrl[hips] = substep_targets
            mujoco.mj_step(model, data)
    elapsed = time.perf_counter() - start
    env.close()
    return n_steps / elapsed


def env_throughput(
    sizes: Sequence[int], threads: Sequence[int], env_steps: int, repeats: int, async_max: int
) -> list[dict[str, Any]]:
    """Every configuration's best env steps/s over ``repeats`` turns, with its ratio to the single env."""
    settings = env_settings()
    n_actions = CPGQuadEnv(**settings).action_space.shape[0]
    jobs: dict[tuple[str, int, int], Callable[[], float]] = {}
    for n in sizes:
        vector_steps = max(10, env_steps // n)
        actions = actions_for(n, n_actions, vector_steps)
        for t in threads:
            jobs["native", n, t] = lambda n=n, t=t, a=actions: time_vector_env(
                CPGQuadVectorEnv(n, num_threads=t, max_episode_steps=1000, **settings), a
            )
            jobs["physics alone", n, t] = lambda n=n, t=t, k=vector_steps: time_physics(n, t, k)
        jobs["sync", n, 1] = lambda n=n, a=actions: time_vector_env(
            gym.make_vec("CPGQuad-v0", num_envs=n, vectorization_mode="sync", **settings), a
        )
        if n <= async_max:
            jobs["async", n, n] = lambda n=n, a=actions: time_vector_env(
                gym.make_vec("CPGQuad-v0", num_envs=n, vectorization_mode="async", **settings), a
            )
    single_actions = actions_for(1, n_actions, env_steps)
    jobs["single env", 1, 1] = lambda: time_single_env(single_actions)
    jobs["bare mj_step loop", 1, 1] = lambda: time_bare_loop(env_steps)
    best = dict.fromkeys(jobs, 0.0)
    for _ in range(repeats):
        for key, job in jobs.items():
            best[key] = max(best[key], job())
    single = best["single env", 1, 1]
    return [
        {"vectoriser": name, "n_envs": n, "threads": t, "env_steps_per_s": sps, "vs_single_env": sps / single}
        for (name, n, t), sps in best.items()
    ]


# --- end-to-end PPO -------------------------------------------------------------------------


def ppo_config(
    settings: dict[str, Any] | None, total_steps: int, run_root: Path, checkpoint_every: int
) -> Config:
    """The shipped trot config (``settings`` None: as shipped), sized for the benchmark."""
    overrides = {section: dict(values) for section, values in (settings or {}).items()}
    # training's own speed: the periodic evaluations (the same episodes for either) are left out
    overrides["eval"] = {"every_steps": 0}
    overrides.setdefault("train", {}).update(
        total_timesteps=total_steps,
        checkpoint_every_steps=checkpoint_every,
        run_root=str(run_root),
        progress_bar=False,
        tensorboard=False,
    )
    return resolve_config(DEFAULT_CONFIG, gait="trot", overrides=overrides)


def wall_time_at(run: Path, env_steps: int) -> float:
    """Training wall time (s) when the run had ``env_steps`` (progress.csv's row of that rollout)."""
    with open(run / PROGRESS_FILE, newline="") as file:
        for row in csv.DictReader(file):
            if int(row["timesteps"]) >= env_steps:
                return float(row["wall_time_s"])
    return math.nan


def ppo_run(label: str, config: Config, seeds: Sequence[int], episode_s: float = 20.0) -> dict[str, Any]:
    """Train ``config``, evaluate its checkpoints on ``episode_s`` episodes; its speed and its time to
    the target."""
    start, cpu_start, load_start = time.perf_counter(), time.process_time(), os.getloadavg()[0]
    run = train(config, command=f"scripts/bench_vector_env.py --ppo ({label})")
    wall_s, cpu_s = time.perf_counter() - start, time.process_time() - cpu_start
    points = checkpoint_curve(run, gait="trot", seeds=seeds, episode_s=episode_s)
    cpg_speed = points[0].speed_mean_m_s  # step 0 of a zero-initialised residual: the CPG itself
    steps = steps_to_keep_and_reach(points, (1.0 + SPEED_GAIN) * cpg_speed)
    return {
        "label": label,
        "run": str(run),
        "n_envs": config.env.n_envs,
        "vec_env": config.env.vec_env,
        "n_steps": config.ppo.n_steps,
        "batch_size": config.ppo.batch_size,
        "n_epochs": config.ppo.n_epochs,
        "torch_threads": config.train.torch_threads,
        "env_steps": config.train.total_timesteps,
        "train_wall_s": wall_s,
        "train_cpu_s": cpu_s,
        "load_1min": [load_start, os.getloadavg()[0]],
        "env_steps_per_s": config.train.total_timesteps / wall_s,
        "cpg_speed_m_s": cpg_speed,
        "steps_to_target": steps,
        "wall_s_to_target": wall_time_at(run, steps) if steps is not None else None,
        "curve": [
            {"env_steps": p.env_steps, "speed_m_s": p.speed_mean_m_s, "kept": p.kept, "episodes": p.episodes}
            for p in points
        ],
    }


def end_to_end(
    total_steps: int,
    checkpoint_every: int,
    n_seeds: int,
    run_root: Path,
    episode_s: float = 20.0,
    shapes: Sequence[tuple[int, int]] = (),
) -> list[dict[str, Any]]:
    """Residual PPO on trot with the old settings, then the shipped ones, then the shipped ones
    with each of ``shapes`` (n_envs, n_steps) instead of theirs."""
    seeds = tuple(DEFAULT_SEEDS[:n_seeds])
    results = []
    candidates = [("old", OLD_SETTINGS), ("new", None)]
    candidates += [(f"{n}x{k}", {"env": {"n_envs": n}, "ppo": {"n_steps": k}}) for n, k in shapes]
    for label, settings in candidates:
        config = ppo_config(settings, total_steps, run_root / label, checkpoint_every)
        rollout = config.env.n_envs * config.ppo.n_steps
        every = math.ceil(checkpoint_every / rollout) * rollout  # a checkpoint at a rollout's end
        config = ppo_config(settings, total_steps, run_root / label, every)
        results.append(ppo_run(label, config, seeds, episode_s))
    return results


# --- output ---------------------------------------------------------------------------------


def print_env_table(rows: Sequence[dict[str, Any]]) -> None:
    """The throughput table, by vectoriser, N and threads."""
    print(f"{'vectoriser':17s} {'N':>4s} {'threads':>8s} {'env steps/s':>12s} {'x single env':>13s}")
    for row in rows:
        print(
            f"{row['vectoriser']:17s} {row['n_envs']:4d} {row['threads']:8d} "
            f"{row['env_steps_per_s']:12,.0f} {row['vs_single_env']:13.2f}"
        )


def print_ppo(results: Sequence[dict[str, Any]]) -> None:
    """End-to-end speed, time to target and the two learning curves side by side."""
    for r in results:
        to_target = (
            f"{r['steps_to_target']:,} steps, {r['wall_s_to_target']:.0f} s"
            if r["steps_to_target"] is not None
            else f"not reached in {r['env_steps']:,} steps"
        )
        print(
            f"{r['label']}: {r['vec_env']} {r['n_envs']} x {r['n_steps']}, batch {r['batch_size']}, "
            f"{r['n_epochs']} epochs, {r['torch_threads']} torch thread(s): {r['env_steps_per_s']:,.0f} env "
            f"steps/s end to end ({r['train_wall_s']:.0f} s, {r['train_cpu_s']:.0f} CPU s; load "
            f"{r['load_1min'][0]:.2f} -> {r['load_1min'][1]:.2f}); +{SPEED_GAIN:.0%} and kept: {to_target}"
        )
    if len(results) >= 2:
        print(f"hand-tuned CPG: {results[0]['cpg_speed_m_s']:.3f} m/s; curve (speed m/s, kept/seeds):")
        curves = [{p["env_steps"]: p for p in r["curve"]} for r in results]
        for steps in sorted(set().union(*curves)):
            cells = [
                f"{r['label']} " + (f"{c['speed_m_s']:.3f} {c['kept']}/{c['episodes']}" if c else "-")
                for r, c in zip(results, (curve.get(steps) for curve in curves), strict=True)
            ]
            print(f"  {steps:>9,}  " + "   ".join(f"{cell:>18s}" for cell in cells))


def print_physics_limit(env_rows: Sequence[dict[str, Any]], new: dict[str, Any]) -> None:
    """The physics alone at the new settings' N on every CPU, and the share of it the training reaches."""
    threads = default_num_threads(new["n_envs"])
    limit = [
        r["env_steps_per_s"]
        for r in env_rows
        if (r["vectoriser"], r["n_envs"], r["threads"]) == ("physics alone", new["n_envs"], threads)
    ]
    if limit:
        print(
            f"physics alone, {new['n_envs']} robots on {threads} threads: {limit[0]:,.0f} env steps/s; "
            f"the new training runs at {new['env_steps_per_s'] / limit[0]:.0%} of it"
        )


def print_two_core_ceiling(env_rows: Sequence[dict[str, Any]], n_envs: int = 16, threads: int = 2) -> None:
    """What the physics allows the native env against the single env: the physics alone of
    ``n_envs`` robots on ``threads`` threads over the bare loop on one core (the cores' share of
    the physics), times the single env's own overhead over that bare loop."""
    rate = {(r["vectoriser"], r["n_envs"], r["threads"]): r["env_steps_per_s"] for r in env_rows}
    physics, bare = rate.get(("physics alone", n_envs, threads)), rate.get(("bare mj_step loop", 1, 1))
    single, native = rate.get(("single env", 1, 1)), rate.get(("native", n_envs, threads))
    if None in (physics, bare, single, native):
        return
    print(
        f"ceiling at {n_envs} robots on {threads} threads: the physics alone runs {physics / bare:.2f}x the "
        f"bare loop on one core; the single env costs {bare / single:.3f}x that bare loop; so the native env "
        f"can reach at most {physics / bare:.2f} x {bare / single:.3f} = {physics / single:.2f}x the single env, "
        f"and reaches {native / single:.2f}x ({native / physics:.0%} of the physics alone)"
    )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the benchmarks, print the tables and write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sizes", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32, 64], help="numbers of envs"
    )
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="native env thread counts")
    parser.add_argument("--steps", type=int, default=4000, help="env steps per measurement")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--async-max", type=int, default=16, help="largest N for the async env (a process each)"
    )
    parser.add_argument("--ppo", action="store_true", help="also train residual PPO, old settings and new")
    parser.add_argument("--ppo-steps", type=int, default=300_000, help="env steps of each PPO run")
    parser.add_argument(
        "--ppo-shapes",
        nargs="*",
        default=[],
        metavar="NxK",
        help="also train the shipped settings with N native envs x K steps a rollout (e.g. 64x32)",
    )
    parser.add_argument("--checkpoint-every", type=int, default=20_000, help="env steps between checkpoints")
    parser.add_argument(
        "--eval-seeds", type=int, default=DEFAULT_CHECKPOINT_SEEDS, help="seeds per checkpoint"
    )
    parser.add_argument("--eval-episode-s", type=float, default=20.0, help="evaluation episode length")
    parser.add_argument(
        "--run-root", type=Path, default=None, help="folder for the PPO runs (default: a temp one)"
    )
    parser.add_argument("--out", type=Path, default=None, help="write every figure to this JSON file")
    args = parser.parse_args(argv)
    if min(*args.sizes, *args.threads, args.steps, args.repeats, args.ppo_steps, args.eval_seeds) < 1:
        parser.error("--sizes, --threads, --steps, --repeats, --ppo-steps and --eval-seeds must be >= 1")
    if not args.eval_episode_s > 0:
        parser.error(f"--eval-episode-s must be > 0, got {args.eval_episode_s}")
    try:
        shapes = [tuple(int(v) for v in shape.split("x")) for shape in args.ppo_shapes]
    except ValueError:
        parser.error(f"--ppo-shapes takes NxK pairs such as 64x32, got {args.ppo_shapes}")
    if any(len(shape) != 2 or min(shape) < 1 for shape in shapes):
        parser.error(f"--ppo-shapes takes NxK pairs of integers >= 1, got {args.ppo_shapes}")
    load = os.getloadavg()[0]
    figures: dict[str, Any] = {
        "env": env_throughput(args.sizes, args.threads, args.steps, args.repeats, args.async_max)
    }
    figures["env_load_1min"] = [load, os.getloadavg()[0]]
    print_env_table(figures["env"])
    print(f"(1-minute load {load:.2f} before, {os.getloadavg()[0]:.2f} after)")
    print_two_core_ceiling(figures["env"])
    if args.ppo:
        root = args.run_root or Path(tempfile.mkdtemp(prefix="bench_vector_env_"))
        figures["ppo"] = end_to_end(
            args.ppo_steps, args.checkpoint_every, args.eval_seeds, root, args.eval_episode_s, shapes
        )
        print_ppo(figures["ppo"])
        for result in figures["ppo"][1:]:
            print_physics_limit(figures["env"], result)
    if args.out is not None:
        args.out.write_text(json.dumps(figures, indent=2))
    return figures


if __name__ == "__main__":
    main()
