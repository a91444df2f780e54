"""Measure the executor: a sweep's speed-up on a process pool and on local Ray, Ray's overhead per
task, and the largest payload a task sends or brings back.

    python scripts/bench_executor.py                  # 2 workers, 72-episode frequency sweep (~3 min on 2 cores)
    python scripts/bench_executor.py --workers 8 --seeds 16 --ray auto   # on a running cluster

One run prints: the sweep's wall time serially, on a pool of --workers processes and on Ray
(--ray: a fresh local cluster of --workers CPUs by default, or a running cluster's address), each
"cold" (the first map, starting the workers counted) and "warm" (the fastest of --repeats later
maps, the backends taking turns), and the speed-ups over serial, after checking that every map
gave the serial rows bit for bit; each backend's time per no-op task (a map of --noop-tasks);
the CPU-seconds the machine was busy during each warm map and how many more than serial's (what
the backend's own processes and hand-offs cost); the machine's ceiling (the speed-up of --workers
processes of pure arithmetic, before and after: a VM's cores and other load set it); and the pickled size of the biggest task and result of the
sweep, the benchmark, the tuner and the transition runs.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import numpy as np

from agents.analysis.baselines import CPGBaseline, SineBaseline
from cpg_env.batch.executor import (
    Executor,
    PoolExecutor,
    RayExecutor,
    RayNotInstalledError,
    SerialExecutor,
    import_ray,
)
from cpg_env.core.mapping import HipMapping
from cpg_env.lab.benchmark import BenchmarkEpisode, benchmark_episode
from cpg_env.lab.rollout import default_warmup_s
from cpg_env.lab.sweeps import DEFAULT_VALUES, sweep_episode
from cpg_env.lab.transitions import TransitionPlan, _seed_transitions
from cpg_env.tuning.objective import Objective
from cpg_env.tuning.search_space import SearchSpace


def noop(task: int) -> int:
    """The no-op task of the overhead figure."""
    return task


def burn(n: int) -> int:
    """Pure-Python arithmetic: the calibration task (no memory traffic, no imports)."""
    total = 0
    for i in range(n):
        total += i * i
    return total


def ceiling(workers: int, n: int = 10_000_000) -> float:
    """The speed-up ``workers`` processes get on this machine right now on pure arithmetic: the
    most any backend can reach (a VM's cores, and whatever else runs, set it below ``workers``)."""
    with PoolExecutor(workers) as pool:
        pool.map(burn, [1] * workers)  # started
        serial_s, _ = timed(lambda: [burn(n) for _ in range(workers)])
        parallel_s, _ = timed(lambda: pool.map(burn, [n] * workers))
    return serial_s / parallel_s


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--workers", type=int, default=2, help="pool processes, and the local Ray cluster's CPUs")
    p.add_argument("--ray", default="local", help="Ray address ('local': a fresh cluster; 'auto'; host:port)")
    p.add_argument("--gaits", nargs="+", default=["trot", "pace"])
    p.add_argument(
        "--values",
        nargs="+",
        type=float,
        default=list(DEFAULT_VALUES["frequency_hz"]),
        help="frequencies (Hz)",
    )
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--episode-s", type=float, default=20.0)
    p.add_argument("--noop-tasks", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3, help="timed maps per backend (the fastest counts)")
    return p.parse_args(argv)


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def cpu_busy_s() -> float:
    """Seconds the machine's CPUs have been busy (every process, steal excluded); nan without psutil.

    A map's busy seconds less the serial map's are what the backend itself costs: its daemons,
    the driver, the hand-offs, and the work running slower beside them."""
    try:
        import psutil
    except ImportError:
        return float("nan")
    t = psutil.cpu_times()
    return float(
        sum(v for k, v in t._asdict().items() if k not in ("idle", "iowait", "steal", "guest", "guest_nice"))
    )


def measure(
    backends: dict[str, Callable[[], Executor]], fn: Callable, tasks: list, repeats: int, noop_tasks: int
) -> dict[str, dict[str, float]]:
    """Per backend: the first map's seconds with the executor's start ("cold"), the fastest of
    ``repeats`` later maps ("warm"; the backends take turns, so a busy machine slows them alike)
    with the CPU-seconds the machine was busy during it, and ms per no-op task; every map's rows
    are checked against the serial ones."""
    serial = SerialExecutor().map(fn, tasks)
    executors: dict[str, Executor] = {"serial": SerialExecutor()}
    figures: dict[str, dict[str, float]] = {"serial": {}}
    try:
        for name, make in backends.items():
            start = time.perf_counter()
            executors[name] = make()
            rows = executors[name].map(fn, tasks)
            figures[name] = {"cold_s": time.perf_counter() - start}
            np.testing.assert_equal(rows, serial)
            print(f"{name}: cold {figures[name]['cold_s']:.1f} s", flush=True)
        for _ in range(repeats):
            for name, executor in executors.items():
                busy = cpu_busy_s()
                seconds, rows = timed(lambda executor=executor: executor.map(fn, tasks))
                busy = cpu_busy_s() - busy
                np.testing.assert_equal(rows, serial)
                if seconds < figures[name].get("warm_s", np.inf):
                    figures[name] |= {"warm_s": seconds, "busy_s": busy}
        figures["serial"]["cold_s"] = figures["serial"]["warm_s"]
        for name, executor in executors.items():
            seconds, _ = timed(lambda executor=executor: executor.map(noop, range(noop_tasks)))
            figures[name]["noop_per_task_ms"] = 1e3 * seconds / noop_tasks
    finally:
        for executor in executors.values():
            executor.close()
    return figures


def largest(objects: Sequence[Any]) -> int:
    return max(len(pickle.dumps(o, protocol=pickle.HIGHEST_PROTOCOL)) for o in objects)


def payloads(episode_s: float) -> dict[str, tuple[int, int]]:
    """Per batch job: the biggest pickled (task with its function, result), in bytes."""
    out = {}
    run = partial(sweep_episode, param="frequency_hz", episode_s=episode_s, env_kwargs={})
    tasks = [("trot", 1.8, 0)]
    out["sweep episode"] = (largest([(run, t) for t in tasks]), largest([run(t) for t in tasks]))
    tasks = [
        BenchmarkEpisode(
            agent, {"gait": "trot", "time_limit_s": 20.0}, 2000, default_warmup_s(20.0), 0.0, keep
        )
        for agent in (SineBaseline(), CPGBaseline())
        for keep in (True, False)
    ]
    out["benchmark episode (20 s; first seed brings its trace back)"] = (
        largest([(benchmark_episode, t) for t in tasks]),
        largest([benchmark_episode(t) for t in tasks]),
    )
    objective = Objective(SearchSpace(), ("trot",), (0, 1, 2), 20.0)
    # GhostDog's mapping, where tune() starts
    x = objective.space.encode(objective.space.clip(HipMapping()), None)
    out["tuning candidate (3 seeds x 20 s)"] = (
        largest([(objective.episodes, x)]),
        largest([objective.episodes(x)]),
    )
    task = ([SineBaseline(), CPGBaseline()], TransitionPlan(), 0, True, {})
    out["transitions seed (2 agents, traces kept)"] = (
        largest([(_seed_transitions, task)]),
        largest([_seed_transitions(task)]),
    )
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run the measurements and print them."""
    args = parse_args(argv)
    fn = partial(sweep_episode, param="frequency_hz", episode_s=args.episode_s, env_kwargs={})
    tasks = [(g, v, s) for g in args.gaits for v in args.values for s in range(args.seeds)]
    print(
        f"sweep: {len(tasks)} episodes of {args.episode_s:g} s ({len(args.gaits)} gaits x {len(args.values)} "
        f"frequencies x {args.seeds} seeds), {args.workers} workers",
        flush=True,
    )
    backends: dict[str, Callable[[], Executor]] = {"pool": lambda: PoolExecutor(args.workers)}
    try:
        import_ray()
        backends[f"ray ({args.ray})"] = lambda: RayExecutor(args.ray, args.workers)
    except RayNotInstalledError as err:
        print(f"ray: skipped ({err})")
    before = ceiling(args.workers)
    figures = measure(backends, fn, tasks, args.repeats, args.noop_tasks)
    after = ceiling(args.workers)
    print(
        f"machine ceiling ({args.workers} processes of pure arithmetic vs 1): {before:.2f}× before, {after:.2f}× after",
        flush=True,
    )
    serial_s = figures["serial"]["warm_s"]
    print(
        f"\nfastest of {args.repeats} maps each, the backends taking turns; cold = the first map, starting the workers\n"
    )
    print(
        f"| backend ({args.workers} workers) | cold (s) | speed-up | warm (s) | speed-up | "
        "CPU busy in the warm map (core-s) | beyond serial's | no-op task (ms) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    serial_busy = figures["serial"]["busy_s"]
    for name, f in figures.items():
        extra = f["busy_s"] - serial_busy
        print(
            f"| {name} | {f['cold_s']:.1f} | {serial_s / f['cold_s']:.2f}× | {f['warm_s']:.1f} | "
            f"{serial_s / f['warm_s']:.2f}× | {f['busy_s']:.2f} | {extra:+.2f} ({100 * extra / serial_busy:+.1f} %) | "
            f"{f['noop_per_task_ms']:.2f} |"
        )
    print("\nrows bit-identical to serial on every backend: yes\n")
    print("| payload (pickled) | task (bytes) | result (bytes) |")
    print("|---|---|---|")
    for name, (task_b, result_b) in payloads(args.episode_s).items():
        print(f"| {name} | {task_b:,} | {result_b:,} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
