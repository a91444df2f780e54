"""One way to run many independent tasks: serially, in a local process pool, or on a Ray cluster.

Every batch job of the project (sweeps, tuning, the benchmark, the transition runs) is a list of
tasks, each carrying its own seeds, mapped through a module-level function. An :class:`Executor`
maps it and gives the results back **in input order**, so a run's results are bit-identical to
the serial run's whatever the backend and the worker count::

    with make_executor(workers=2) as executor:              # a spawn process pool
        rows = executor.map(sweep_episode, tasks)
    with make_executor(ray="auto") as executor:             # an existing Ray cluster
        rows = executor.map(sweep_episode, tasks)

``make_executor(workers, ray)`` picks the backend: ``ray`` None and ``workers`` 1 runs in this
process, ``workers > 1`` in a process pool (spawn: a forked MuJoCo/OpenGL process inherits state
it cannot use), and ``ray`` an address (``"auto"``, ``"host:6379"``, ``"ray://host:10001"``) or
``"local"`` (a fresh cluster on this machine, ``workers`` CPUs if > 1) on Ray, where a task whose
worker process dies is retried (``max_retries``). Ray is the optional extra
``pip install "cpgquad[ray]"``; scripts take ``--workers N`` and ``--ray [ADDRESS]``
(:func:`add_executor_arguments`, :func:`executor_from_args`).

On a cluster, every node must have the project installed (``pip install -e ".[ray]"``): tasks
are pickled by reference to ``cpg_env`` / ``agents``, not shipped as code.
"""

from __future__ import annotations

import argparse
import multiprocessing
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")
R = TypeVar("R")

RAY_LOCAL = "local"
"""The ``ray`` address that starts a fresh Ray cluster on this machine (``--ray`` alone)."""
RAY_INSTALL_HINT = 'pip install "cpgquad[ray]"  (from a checkout: pip install -e ".[ray]")'
DEFAULT_MAX_RETRIES = 3
"""Ray: times a task is rerun after its worker process (or node) died."""


class RayNotInstalledError(ImportError):
    """``--ray`` asked for, but Ray is not installed."""


def import_ray() -> Any:
    """The ``ray`` module, or a :class:`RayNotInstalledError` saying how to install it."""
    try:
        import ray
    except ImportError as err:
        raise RayNotInstalledError(
            f"running on Ray needs the optional extra: {RAY_INSTALL_HINT} ({err})"
        ) from err
    return ray


class Executor(ABC):
    """Maps a function over tasks; results come back in input order. A context manager."""

    workers: int = 1
    """Tasks that run at once (on Ray: the cluster's CPUs when it was connected)."""

    @abstractmethod
    def imap(self, fn: Callable[[T], R], tasks: Iterable[T]) -> Iterator[R]:
        """``fn(task)`` for each task, yielded in input order as each is done (the first
        task's exception is raised when its turn comes)."""

    def map(self, fn: Callable[[T], R], tasks: Iterable[T]) -> list[R]:
        """``[fn(task) for task in tasks]``, computed by the backend."""
        return list(self.imap(fn, tasks))

    def close(self) -> None:
        """Stop the workers this executor started (idempotent)."""
        return None

    @property
    def parallel(self) -> bool:
        """Whether tasks leave this process (and so must pickle)."""
        return True

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """Runs every task in this process, one after the other."""

    def imap(self, fn: Callable[[T], R], tasks: Iterable[T]) -> Iterator[R]:
        for task in tasks:
            yield fn(task)

    @property
    def parallel(self) -> bool:
        return False

    def __repr__(self) -> str:
        return "SerialExecutor()"


class PoolExecutor(Executor):
    """A local pool of ``workers`` spawned processes (started on the first map, reused after).

    A worker process that dies breaks the pool (``BrokenProcessPool``): only Ray retries.
    """

    def __init__(self, workers: int) -> None:
        self.workers = check_count("workers", workers, 1)
        self._pool: ProcessPoolExecutor | None = None

    def imap(self, fn: Callable[[T], R], tasks: Iterable[T]) -> Iterator[R]:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"))
        return self._pool.map(fn, list(tasks), chunksize=1)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __repr__(self) -> str:
        return f"PoolExecutor(workers={self.workers})"


INLINE_FN_BYTES = 100_000
"""Ray: a mapped function pickled smaller than this is sent with every task, not stored once."""


def _pickled_size(obj: Any) -> float:
    """Pickled bytes of ``obj`` (inf if the standard pickle cannot take it: store it then)."""
    import pickle

    try:
        return len(pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))
    except Exception:  # lambdas, closures: Ray's cloudpickle takes them, through the store
        return float("inf")


def _call(fn: Callable[[Any], Any], task: Any) -> Any:
    """The one Ray task: ``fn(task)`` (``fn`` inline if small, else once per map via the object store)."""
    return fn(task)


class RayExecutor(Executor):
    """Tasks as Ray tasks (1 CPU each) on the cluster at ``address``.

    ``address``: ``"local"`` (or None) starts a fresh cluster here, of ``workers`` CPUs if > 1
    (else all of them), shut down on :meth:`close`; ``"auto"`` or an address connects to a
    running one (``ray start --head``, ``ray up``, Ray on Slurm), which :meth:`close` leaves
    running. If this process is already connected (``ray.init`` was called), that connection is
    used and left open. A task whose worker process or node died is rerun up to ``max_retries``
    times; an exception the task raises is not retried, it is raised here.
    """

    def __init__(
        self,
        address: str | None = RAY_LOCAL,
        workers: int = 1,
        max_retries: int = DEFAULT_MAX_RETRIES,
        runtime_env: dict[str, Any] | None = None,
    ) -> None:
        ray = import_ray()
        self.max_retries = check_count("max_retries", max_retries, 0)
        workers = check_count("workers", workers, 1)
        self.address = address or RAY_LOCAL
        self._owns_connection = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"runtime_env": runtime_env} if runtime_env else {}
            if self.address == RAY_LOCAL:
                kwargs |= {"include_dashboard": False}
                if workers > 1:
                    kwargs["num_cpus"] = int(workers)
            ray.init(address=self.address, logging_level="WARNING", configure_logging=True, **kwargs)
            self._owns_connection = True
        self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remote = ray.remote(num_cpus=1, max_retries=self.max_retries)(_call)

    def imap(self, fn: Callable[[T], R], tasks: Iterable[T]) -> Iterator[R]:
        ray = import_ray()
        # A small function rides inside each task spec, which Ray inlines; fetching it from the
        # object store instead cost each task ~0.25 ms more (measured). A big one (a benchmark
        # task's policy, ~800 kB) goes to the store once per map.
        fn_arg = fn if _pickled_size(fn) < INLINE_FN_BYTES else ray.put(fn)
        refs = [self._remote.remote(fn_arg, task) for task in tasks]
        done = 0
        try:
            for ref in refs:
                yield ray.get(ref)
                done += 1
        finally:
            for ref in refs[done + 1 :]:  # abandoned (an error, or the caller stopped): free the CPUs
                ray.cancel(ref, force=False)

    def close(self) -> None:
        if self._owns_connection:
            import_ray().shutdown()
            self._owns_connection = False

    def __repr__(self) -> str:
        return f"RayExecutor(address={self.address!r}, workers={self.workers})"


def check_count(name: str, value: object, lowest: int) -> int:
    """``value`` as an int >= ``lowest``, or a ValueError naming it (a bool, a float or a string
    such as ``"2"`` is not a count)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer >= {lowest}, got {type(value).__name__} {value!r}")
    if value < lowest:
        raise ValueError(f"{name} must be an integer >= {lowest}, got {value!r}")
    return int(value)


def make_executor(
    workers: int = 1, ray: str | None = None, *, max_retries: int = DEFAULT_MAX_RETRIES
) -> Executor:
    """Serial (``workers`` 1), a spawn process pool (``workers > 1``), or Ray (``ray`` an
    address, or ``"local"`` for a fresh cluster of ``workers`` CPUs)."""
    workers = check_count("workers", workers, 1)
    max_retries = check_count("max_retries", max_retries, 0)
    if ray is not None and not isinstance(ray, str):
        raise ValueError(
            f"ray must be None, {RAY_LOCAL!r}, 'auto' or a cluster address such as 'host:6379', got {ray!r}"
        )
    if ray is not None:
        return RayExecutor(ray, workers, max_retries)
    return PoolExecutor(workers) if workers > 1 else SerialExecutor()


@contextmanager
def executor_or(executor: Executor | None, workers: int = 1) -> Iterator[Executor]:
    """``executor`` as it is (left open), or a fresh one of ``workers`` (closed after)."""
    if executor is not None:
        yield executor
        return
    with make_executor(workers) as made:
        yield made


def add_executor_arguments(parser: argparse.ArgumentParser, workers: int = 1) -> None:
    """``--workers N`` and ``--ray [ADDRESS]`` on a script's command line."""
    group = parser.add_argument_group("where the episodes run")
    group.add_argument(
        "--workers",
        type=int,
        default=workers,
        help=f"local processes running tasks (1: this process; with --ray alone: the local cluster's CPUs; default {workers})",
    )
    group.add_argument(
        "--ray",
        nargs="?",
        const=RAY_LOCAL,
        default=None,
        metavar="ADDRESS",
        help="run the tasks on Ray: 'auto' or an address (host:6379, ray://host:10001) of a running cluster; "
        f"no address: a fresh local cluster. Needs {RAY_INSTALL_HINT}",
    )


def executor_from_args(args: argparse.Namespace) -> Executor:
    """The executor ``--workers`` / ``--ray`` ask for; without Ray installed, ``--ray`` exits with the install hint."""
    if args.workers < 1:
        raise SystemExit(f"--workers must be >= 1, got {args.workers}")
    try:
        return make_executor(args.workers, args.ray)
    except RayNotInstalledError as err:
        raise SystemExit(f"--ray: {err}") from err


def payload_bytes(objects: Sequence[Any]) -> int:
    """The largest pickled size (bytes) among ``objects`` (tasks or results), as a pool sends them."""
    import pickle

    return max((len(pickle.dumps(o, protocol=pickle.HIGHEST_PROTOCOL)) for o in objects), default=0)


__all__ = [
    "DEFAULT_MAX_RETRIES",
    "RAY_INSTALL_HINT",
    "RAY_LOCAL",
    "Executor",
    "PoolExecutor",
    "RayExecutor",
    "RayNotInstalledError",
    "SerialExecutor",
    "add_executor_arguments",
    "executor_from_args",
    "executor_or",
    "import_ray",
    "make_executor",
    "payload_bytes",
]
