"""The executor without Ray: serial and process-pool maps keep input order and give the serial
results; asking for Ray without it installed says how to install it. (Ray itself: test_ray_cluster.py.)"""

import argparse
import sys

import numpy as np
import pytest

from agents.analysis.baselines import CPGBaseline, SineBaseline
from cpg_env.batch.executor import (
    RAY_INSTALL_HINT,
    PoolExecutor,
    RayNotInstalledError,
    SerialExecutor,
    add_executor_arguments,
    executor_from_args,
    make_executor,
    payload_bytes,
)
from cpg_env.core.env import parse_schedule
from cpg_env.lab.benchmark import run_benchmark
from cpg_env.lab.transitions import TransitionPlan, transitions_over_seeds


def square(x: int) -> int:
    return x * x


def fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("three")
    return x


def test_make_executor_picks_the_backend():
    assert isinstance(make_executor(1), SerialExecutor)
    with make_executor(2) as pool:
        assert isinstance(pool, PoolExecutor) and pool.workers == 2


def test_serial_and_pool_keep_the_input_order():
    tasks = list(range(20))[::-1]
    with SerialExecutor() as serial, PoolExecutor(2) as pool:
        assert serial.map(square, tasks) == [t * t for t in tasks]
        assert pool.map(square, tasks) == [t * t for t in tasks]
        assert pool.map(square, [5]) == [25]  # the pool is reused across maps


def test_a_task_error_is_raised_by_every_backend():
    for executor in (SerialExecutor(), PoolExecutor(2)):
        with executor, pytest.raises(ValueError, match="three"):
            executor.map(fail_on_three, range(6))


def test_the_command_line_flags():
    parser = argparse.ArgumentParser()
    add_executor_arguments(parser, workers=2)
    assert vars(parser.parse_args([])) == {"workers": 2, "ray": None}
    assert parser.parse_args(["--ray"]).ray == "local"
    assert parser.parse_args(["--ray", "auto", "--workers", "3"]).ray == "auto"


def test_ray_without_ray_installed_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(RayNotInstalledError, match="cpgquad\\[ray\\]"):
        make_executor(2, "auto")
    with pytest.raises(SystemExit, match="cpgquad\\[ray\\]") as exit_info:
        executor_from_args(argparse.Namespace(workers=1, ray="local"))
    assert RAY_INSTALL_HINT in str(exit_info.value)
    assert isinstance(executor_from_args(argparse.Namespace(workers=1, ray=None)), SerialExecutor)


def test_sweep_script_ray_flag_without_ray_exits_with_the_hint(load_script, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(SystemExit, match="pip install"):
        load_script("sweep_params").main(["--param", "r0", "--values", "1", "--out", str(tmp_path), "--ray"])


def test_benchmark_on_a_pool_gives_the_serial_rows_and_first_episodes():
    args = ([SineBaseline(), CPGBaseline()], ["trot", "pace"], [0, 1], 1.0)
    serial = run_benchmark(*args, warmup_s=0.2)
    with PoolExecutor(2) as pool:
        pooled = run_benchmark(*args, warmup_s=0.2, executor=pool)
    np.testing.assert_equal(pooled.rows, serial.rows)
    assert pooled.episodes.keys() == serial.episodes.keys()
    for key, (trace, _) in serial.episodes.items():
        np.testing.assert_array_equal(pooled.episodes[key][0].x_m, trace.x_m)
    assert [(r["gait"], r["agent"], r["seed"]) for r in serial.rows] == [
        (g, a, s) for g in ("trot", "pace") for a in ("sine", "cpg") for s in (0, 1)
    ]
    assert payload_bytes(list(serial.episodes.values())) > payload_bytes(serial.rows)


def test_transitions_on_a_pool_give_the_serial_rows():
    plan = TransitionPlan(
        switches=parse_schedule([{"time_s": 1.5, "gait": "trot", "frequency_hz": 1.85}]), duration_s=3.0
    )
    serial_rows, serial_first = transitions_over_seeds([CPGBaseline()], plan, [0, 1])
    with PoolExecutor(2) as pool:
        rows, first = transitions_over_seeds([CPGBaseline()], plan, [0, 1], executor=pool)
    np.testing.assert_equal(rows, serial_rows)
    assert first.episodes.keys() == serial_first.episodes.keys()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"workers": "2"}, r"workers must be an integer >= 1, got str '2'"),
        ({"workers": 2.0}, r"workers must be an integer >= 1, got float 2\.0"),
        ({"workers": True}, r"workers must be an integer >= 1, got bool True"),
        ({"workers": 0}, r"workers must be an integer >= 1, got 0"),
        ({"max_retries": -1}, r"max_retries must be an integer >= 0, got -1"),
        (
            {"ray": 6379},
            r"ray must be None, 'local', 'auto' or a cluster address such as 'host:6379', got 6379",
        ),
    ],
)
def test_make_executor_refuses_a_bad_count_or_address_naming_it(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_executor(**kwargs)


def test_a_numpy_worker_count_is_a_count():
    with make_executor(np.int64(2)) as pool:
        assert isinstance(pool, PoolExecutor) and pool.workers == 2
