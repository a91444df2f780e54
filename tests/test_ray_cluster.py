"""A real two-node Ray cluster on loopback: sweeps match the serial run bit for bit, a task whose
worker process dies is retried, a training grid's trials resume after their worker died, hold
what a node can give, and a grid that asks more than any node has fails within a minute, saying
so (also on a fresh local cluster).

Skipped without the Ray extra (``pip install -e ".[ray]"``). The nodes are started with the
``ray`` CLI under a temporary --temp-dir and stopped (and their processes killed) afterwards,
also when a test fails.
"""

import contextlib
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray", reason='Ray is an optional extra: pip install -e ".[ray]"')
cloudpickle = pytest.importorskip("ray.cloudpickle")

from agents.config import DEFAULT_CONFIG  # noqa: E402
from agents.grid import (  # noqa: E402
    GridResourcesError,
    GridSpec,
    grid_markdown,
    grid_trials,
    run_grid,
    run_trial,
    trial_run_dir,
)
from agents.runs import COMMAND_FILE, step_checkpoints  # noqa: E402
from cpg_env.batch.executor import INLINE_FN_BYTES, RayExecutor, _pickled_size  # noqa: E402
from cpg_env.lab.sweeps import sweep, sweep_episode  # noqa: E402

# The cluster's workers cannot import this file: ship its functions by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

RAY = str(Path(sys.executable).with_name("ray"))
CONFIG = str(DEFAULT_CONFIG)
SWEEP = (["trot", "pace"], "frequency_hz", [1.2, 1.8], [0, 1], 1.0)
TINY = {
    "env": {"n_envs": 1, "time_limit_s": 2.0},
    "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 2},
    "train": {
        "total_timesteps": 256,
        "checkpoint_every_steps": 64,
        "log_every_steps": 64,
        "progress_bar": False,
        "tensorboard": False,
    },
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


TAG = "CPGQUAD_RAY_TEST_NODES"
"""Set in the environment of the ``ray start`` commands: the processes of our nodes inherit it
(its value, our temp dir), which tells them from any other Ray on the machine."""


TOKEN_VAR = "RAY_AUTH_TOKEN"


def _reset_token_cache() -> None:
    """Make this process's Ray read its token afresh (it caches what it read first)."""
    from ray._raylet import AuthenticationTokenLoader

    AuthenticationTokenLoader.instance().reset_cache()


def _is_ours(proc: Path, temp_dir: str) -> bool:
    """Whether the process carries our tag, names our temp dir, or holds a file in it open (Ray's
    agents retitle themselves over their environment, but keep their logs in the temp dir open)."""
    if f"{TAG}={temp_dir}".encode() in (proc / "environ").read_bytes().split(b"\0"):
        return True
    if temp_dir.encode() in (proc / "cmdline").read_bytes():
        return True
    for fd in (proc / "fd").iterdir():
        with contextlib.suppress(OSError):
            if os.readlink(fd).startswith(temp_dir):
                return True
    return False


def _our_processes(temp_dir: str) -> list[int]:
    """Pids of the processes of our nodes."""
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit() and int(proc.name) != os.getpid():
            with contextlib.suppress(OSError):
                if _is_ours(proc, temp_dir):
                    pids.append(int(proc.name))
    return pids


def _stop_nodes(temp_dir: str, env: dict) -> None:
    """``ray stop``, for our nodes only: SIGTERM, a grace period, then SIGKILL, by pid.

    (``ray stop --force`` would end every Ray node of this user on the machine, not just ours.)
    """
    for sig, wait_s in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 2.0)):
        for pid in _our_processes(temp_dir):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
        deadline = time.monotonic() + wait_s
        while _our_processes(temp_dir) and time.monotonic() < deadline:
            time.sleep(0.2)
    left = _our_processes(temp_dir)
    assert not left, f"Ray test node processes left running: {left}"


@pytest.fixture(scope="module")
def ray_cluster():
    """The address of a two-node cluster on 127.0.0.1 (a head and one worker node, 1 CPU each)."""
    temp_dir = tempfile.mkdtemp(prefix="rayt")  # short: Ray's socket paths must fit 107 bytes
    # Ray 2.61 starts clusters with token authentication on, and a fresh machine has no
    # ~/.ray/auth_token: the nodes and this driver share a token made for this cluster alone.
    token, previous_token = secrets.token_hex(32), os.environ.get(TOKEN_VAR)
    os.environ[TOKEN_VAR] = token
    _reset_token_cache()
    env = os.environ | {"RAY_USAGE_STATS_ENABLED": "0", TAG: temp_dir}
    port = _free_port()
    address = f"127.0.0.1:{port}"
    common = ["--num-cpus", "1", "--object-store-memory", str(80 * 2**20), "--node-ip-address", "127.0.0.1"]
    try:
        subprocess.run(
            [RAY, "start", "--head", "--port", str(port), "--temp-dir", temp_dir, "--include-dashboard=false",
             "--disable-usage-stats", *common],
            check=True, env=env, timeout=180, capture_output=True,
        )  # fmt: skip
        subprocess.run(
            [RAY, "start", "--address", address, *common],
            check=True,
            env=env,
            timeout=180,
            capture_output=True,
        )
        yield address
    finally:
        if ray.is_initialized():
            ray.shutdown()
        try:
            _stop_nodes(temp_dir, env)
        finally:
            shutil.rmtree(temp_dir, ignore_errors=True)
            if previous_token is None:
                os.environ.pop(TOKEN_VAR, None)
            else:
                os.environ[TOKEN_VAR] = previous_token
            _reset_token_cache()


@pytest.fixture
def on_cluster(ray_cluster):
    """A RayExecutor connected to the test cluster (disconnected after)."""
    with RayExecutor(ray_cluster) as executor:
        yield executor


def test_the_cluster_has_two_nodes_and_a_sweep_gives_the_serial_rows(on_cluster):
    assert len([n for n in ray.nodes() if n["Alive"]]) == 2
    assert on_cluster.workers == 2
    np.testing.assert_equal(sweep(*SWEEP, executor=on_cluster), sweep(*SWEEP, workers=1))


def _offset_by(task: int, table: np.ndarray) -> float:
    return float(table[task])


def test_a_small_function_travels_inline_and_a_big_one_through_the_store(on_cluster):
    small = partial(_offset_by, table=np.arange(10.0))
    big = partial(_offset_by, table=np.arange(50_000.0))  # 400 kB: over INLINE_FN_BYTES
    assert _pickled_size(small) < INLINE_FN_BYTES < _pickled_size(big)
    assert _pickled_size(lambda task: task) == float("inf")  # the standard pickle refuses it
    assert on_cluster.map(small, [3, 1, 2]) == [3.0, 1.0, 2.0]
    assert on_cluster.map(big, [49_999, 7]) == [49_999.0, 7.0]
    assert on_cluster.map(lambda task: task + 1, [1, 2]) == [2, 3]  # cloudpickled via the store


def _die_on_first_attempt(task, marker: str, run):
    """``run(task)``, except that the first attempt of the first task kills its worker process."""
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return run(task)
    os.close(fd)
    os._exit(1)


def test_a_task_whose_worker_died_is_retried_and_the_rows_still_match(on_cluster, tmp_path):
    gaits, param, values, seeds, episode_s = SWEEP
    tasks = [(g, v, s) for g in gaits for v in values for s in seeds]
    run = partial(sweep_episode, param=param, episode_s=episode_s, env_kwargs={})
    marker = tmp_path / "died"
    rows = on_cluster.map(partial(_die_on_first_attempt, marker=str(marker), run=run), tasks)
    assert marker.exists()  # a worker did die
    np.testing.assert_equal(rows, sweep(*SWEEP, workers=1))


def test_sweep_script_runs_on_the_cluster(load_script, ray_cluster, tmp_path):
    script = load_script("sweep_params")
    common = [
        "--gaits",
        "trot",
        "--param",
        "r0",
        "--values",
        "0.75",
        "1.25",
        "--seeds",
        "2",
        "--episode-s",
        "1",
    ]
    script.main([*common, "--workers", "1", "--out", str(tmp_path / "serial")])
    script.main([*common, "--ray", ray_cluster, "--out", str(tmp_path / "ray")])
    assert (tmp_path / "ray" / "sweep_r0.csv").read_text() == (
        tmp_path / "serial" / "sweep_r0.csv"
    ).read_text()


def _train_half_then_die(marker: str):
    """A trainable whose first attempt at a trial trains half its steps (checkpointed), then kills its worker."""

    def trainable(params):
        from ray import tune

        spec, trial = params["spec"], params["trial"]
        try:
            fd = os.open(f"{marker}.{trial.name}", os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            tune.report(run_trial(spec, trial))
            return
        os.close(fd)
        half = {"train": TINY["train"] | {"total_timesteps": 128}}
        run_trial(GridSpec(spec.name, spec.run_root, spec.config_path, dict(spec.overrides) | half), trial)
        os._exit(1)

    return trainable


def test_a_grid_trial_resumes_after_its_worker_died(ray_cluster, tmp_path, ctrl_c_raises):
    spec = GridSpec("grid", str(tmp_path), CONFIG, overrides=TINY)
    trials = grid_trials(["trot"], [0], {"ppo.learning_rate": [1e-4, 3e-4]})
    rows = run_grid(
        spec,
        trials,
        address=ray_cluster,
        max_failures=1,
        trainable=_train_half_then_die(str(tmp_path / "died")),
    )
    assert [r["status"] for r in rows] == ["done", "done"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # Tune's handler is gone
    for trial, row in zip(trials, rows, strict=True):
        run_dir = trial_run_dir(spec, trial)
        assert run_dir.parent == tmp_path / "grid"
        assert [steps for steps, _ in step_checkpoints(run_dir)] == [64, 128, 192, 256]
        sessions = (run_dir / COMMAND_FILE).read_text().splitlines()
        assert len(sessions) == 2 and sessions[1].endswith("(resumed)")
        assert row["timesteps"] == 256 and row["sessions"] == 2


def test_a_grid_asking_for_more_cpus_than_any_node_has_fails_within_a_minute_naming_both(
    ray_cluster, tmp_path, ctrl_c_raises
):
    # 2 CPUs in all, but 1 on each node: a 2-CPU trial could never start (Tune only warns, for ever)
    spec = GridSpec("grid", str(tmp_path), CONFIG, overrides=TINY)
    started = time.monotonic()
    with pytest.raises(
        GridResourcesError,
        match=re.escape(
            "each trial asks for {'CPU': 2.0}, but no node of the cluster has that much (no trial could "
            "start in 2 s): 2 node(s) with [1.0, 1.0] CPUs (2 in all). Ask for at most 1"
        ),
    ):
        run_grid(
            spec, grid_trials(["trot"], [0], {}), address=ray_cluster, cpus_per_trial=2, schedule_timeout_s=2
        )
    assert time.monotonic() - started < 60
    assert not ray.is_initialized()


def test_train_grid_on_a_fresh_local_cluster_refuses_more_cpus_than_it_has_at_once(
    load_script, tmp_path, capsys, ctrl_c_raises
):
    started = time.monotonic()
    argv = ["--run-root", str(tmp_path), "--cpus-per-trial", "1000", "--total-timesteps", "64"]
    assert load_script("train_grid").main(argv) == 2
    err = capsys.readouterr().err
    assert re.search(
        r"error: each trial asks for \{'CPU': 1000\.0\}, but no node of the cluster has that much: "
        r"1 node\(s\) with \[\d+\.0\] CPUs",
        err,
    ), err
    assert time.monotonic() - started < 60


def test_a_trial_with_more_envs_than_a_node_has_cpus_runs_on_what_the_node_has(
    ray_cluster, tmp_path, ctrl_c_raises
):
    # the default used to be one CPU per env: 2 envs on these 1-CPU nodes waited for ever
    two_envs = {"env": TINY["env"] | {"n_envs": 2}, "train": TINY["train"] | {"total_timesteps": 128}}
    spec = GridSpec("grid", str(tmp_path), CONFIG, overrides=TINY | two_envs)
    (row,) = run_grid(spec, grid_trials(["trot"], [0], {}), address=ray_cluster)
    assert (row["status"], row["timesteps"]) == ("done", 128)


def _report_without_training(params):
    from ray import tune

    tune.report({"trained": False})


def test_a_grid_trial_that_trained_nothing_is_not_called_done(ray_cluster, tmp_path, ctrl_c_raises):
    spec = GridSpec("grid", str(tmp_path), CONFIG, overrides=TINY)
    (row,) = run_grid(
        spec, grid_trials(["trot"], [0], {}), address=ray_cluster, trainable=_report_without_training
    )
    assert (row["status"], row["timesteps"], row["error"]) == ("not trained", 0, "")
    assert "| not trained | 0 |" in grid_markdown([row])
