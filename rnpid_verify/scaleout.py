"""One executor interface for sweeps: feasibility maps now, Monte-Carlo campaigns later.

A sweep is a list of *tasks*: a picklable top-level function and, per task, a tuple of
picklable arguments. ``executor.map(fn, tasks, progress)`` returns the results in task order,
whichever executor runs them:

* :class:`SerialExecutor` -- in this process, one task after the other (no set-up; what the
  map functions use when no executor is given);
* :class:`LocalExecutor` -- a ``concurrent.futures`` process pool over all cores (no set-up;
  ``Executor.local()``);
* :class:`DaskExecutor` -- an existing Dask distributed cluster
  (``Executor.from_address("tcp://host:8786")``).

Results do not depend on the executor: a task must be a pure function of its arguments. Tasks
that draw random numbers take their seed as an argument; :func:`task_seed` derives one seed
per task from a base seed and the task's index, so task ``k`` draws the same numbers wherever
it runs. Configurations (frozen pydantic models) pickle; compiled SymPy/CasADi objects may
not, so a task rebuilds them and keeps them in :func:`process_cache`, keyed by
:func:`config_key` (the configuration's JSON), so each worker process builds them once.
"""

from __future__ import annotations

import abc
import json
import multiprocessing
import os
import threading
from collections.abc import Callable, Hashable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, TypeVar

import numpy as np

__all__ = ["Executor", "SerialExecutor", "LocalExecutor", "DaskExecutor", "Progress",
           "task_seed", "process_cache", "seed_process_cache", "config_key",
           "clear_process_cache"]

T = TypeVar("T")

Progress = Callable[[int, int], None]
"""``progress(done, total)``, called once per completed task (in completion order)."""

# Process pools start workers with "spawn": the parent may hold threads (BLAS, Dask, IPOPT)
# and forking a threaded process can deadlock; spawned workers import the package afresh.
_START_METHOD = "spawn"

_CACHE: dict[Hashable, Any] = {}
_BUILD_LOCKS: dict[Hashable, threading.Lock] = {}
_CACHE_LOCK = threading.Lock()


def task_seed(base_seed: int, index: int) -> int:
    """The seed of task ``index`` of a sweep with ``base_seed``: a 32-bit integer from
    NumPy's ``SeedSequence((base_seed, index))``, independent of the executor, of the order
    of execution and of the other tasks."""
    if base_seed < 0 or index < 0:
        raise ValueError(f"task_seed: base_seed and index must be >= 0, got {base_seed}, "
                         f"{index}")
    return int(np.random.SeedSequence((int(base_seed), int(index))).generate_state(1)[0])


def config_key(config) -> str:
    """The cache key of a configuration: its JSON (``inf`` written as ``Infinity``, which
    pydantic's own JSON would turn into ``null``)."""
    return json.dumps(config.model_dump(mode="python"), sort_keys=True, default=str)


def process_cache(key: Hashable, build: Callable[[], T]) -> T:
    """The object cached in this process under ``key``, built by ``build()`` on first use.

    Each worker process has its own cache; a task calls this to rebuild its compiled objects
    (models, enclosures) at most once per process. Threads of one process (a Dask worker
    with several threads) wait for the first build of a key instead of repeating it."""
    with _CACHE_LOCK:
        if key in _CACHE:
            return _CACHE[key]
        lock = _BUILD_LOCKS.setdefault(key, threading.Lock())
    with lock:
        with _CACHE_LOCK:
            if key in _CACHE:
                return _CACHE[key]
        value = build()
        with _CACHE_LOCK:
            return _CACHE.setdefault(key, value)


def clear_process_cache() -> None:
    """Empty this process's cache (tests and long-lived interactive sessions)."""
    with _CACHE_LOCK:
        _CACHE.clear()
        _BUILD_LOCKS.clear()


def seed_process_cache(key: Hashable, value: Any) -> None:
    """Seed this process's cache (used to hand objects built in the parent to tasks run by a
    :class:`SerialExecutor`)."""
    with _CACHE_LOCK:
        _CACHE.setdefault(key, value)


def _check_tasks(fn, tasks) -> list[tuple]:
    if not callable(fn):
        raise TypeError(f"executor.map: fn must be callable, got {type(fn).__name__}")
    out = []
    for k, args in enumerate(tasks):
        if not isinstance(args, tuple):
            raise TypeError(f"executor.map: task {k} must be a tuple of arguments, got "
                            f"{type(args).__name__}")
        out.append(args)
    return out


class Executor(abc.ABC):
    """Runs the tasks of a sweep; results come back in task order.

    Use as a context manager (``with Executor.local() as ex: ...``) or call :meth:`close`.
    """

    @abc.abstractmethod
    def map(self, fn: Callable[..., T], tasks: Sequence[tuple], *,
            progress: Progress | None = None) -> list[T]:
        """``[fn(*args) for args in tasks]``, possibly in parallel; ``progress(done, total)``
        after each completed task. An exception raised by a task is re-raised here."""

    @property
    def workers(self) -> int:
        """How many tasks can run at once (used to size batches)."""
        return 1

    def close(self) -> None:  # noqa: B027 - optional hook, nothing to release by default
        """Release the executor's resources (never a :class:`DaskExecutor`'s cluster)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @staticmethod
    def serial() -> SerialExecutor:
        return SerialExecutor()

    @staticmethod
    def local(max_workers: int | None = None) -> LocalExecutor:
        """A process pool over all cores (or ``max_workers``)."""
        return LocalExecutor(max_workers)

    @staticmethod
    def from_address(address: str, *, timeout: float = 30.0) -> DaskExecutor:
        """An executor on the existing Dask distributed cluster at ``address``
        (e.g. ``"tcp://10.0.0.5:8786"``)."""
        return DaskExecutor(address, timeout=timeout)


class SerialExecutor(Executor):
    """Every task in this process, in order."""

    def map(self, fn, tasks, *, progress=None):
        tasks = _check_tasks(fn, tasks)
        out = []
        for k, args in enumerate(tasks):
            out.append(fn(*args))
            if progress:
                progress(k + 1, len(tasks))
        return out

    def __repr__(self) -> str:
        return "SerialExecutor()"


def _available_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class LocalExecutor(Executor):
    """A ``concurrent.futures.ProcessPoolExecutor`` over all cores (spawned workers).

    The pool starts on first use and is kept until :meth:`close`, so the workers' process
    caches survive from one sweep to the next.
    """

    def __init__(self, max_workers: int | None = None):
        if max_workers is not None and int(max_workers) < 1:
            raise ValueError(f"LocalExecutor: max_workers must be >= 1, got {max_workers}")
        self._max_workers = int(max_workers) if max_workers else _available_cores()
        self._pool: ProcessPoolExecutor | None = None

    @property
    def workers(self) -> int:
        return self._max_workers

    def _ensure_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self._max_workers,
                mp_context=multiprocessing.get_context(_START_METHOD))
        return self._pool

    def map(self, fn, tasks, *, progress=None):
        tasks = _check_tasks(fn, tasks)
        if not tasks:
            return []
        pool = self._ensure_pool()
        futures = {pool.submit(fn, *args): k for k, args in enumerate(tasks)}
        out: list[Any] = [None] * len(tasks)
        pending, done_count = set(futures), 0
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    out[futures[fut]] = fut.result()
                    done_count += 1
                    if progress:
                        progress(done_count, len(tasks))
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __repr__(self) -> str:
        return f"LocalExecutor(max_workers={self._max_workers})"


class DaskExecutor(Executor):
    """Tasks on an existing Dask distributed cluster, through ``dask.distributed.Client``.

    Every task is submitted with ``pure=False`` (so equal arguments are still run as separate
    tasks) and gathered in task order. :meth:`close` closes the client, not the cluster.
    """

    def __init__(self, address: str, *, timeout: float = 30.0):
        from dask.distributed import Client

        if not isinstance(address, str) or not address:
            raise ValueError(f"DaskExecutor: address must be a non-empty string, got "
                             f"{address!r}")
        self.address = address
        self._client = Client(address, timeout=timeout, set_as_default=False)

    @property
    def client(self):
        return self._client

    @property
    def workers(self) -> int:
        try:
            info = self._client.scheduler_info()
            threads = sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values())
            return max(1, threads)
        except Exception:  # noqa: BLE001 - a busy scheduler: assume one slot
            return 1

    def map(self, fn, tasks, *, progress=None):
        from dask.distributed import as_completed

        tasks = _check_tasks(fn, tasks)
        if not tasks:
            return []
        futures = [self._client.submit(fn, *args, pure=False) for args in tasks]
        index = {f.key: k for k, f in enumerate(futures)}
        out: list[Any] = [None] * len(tasks)
        done_count = 0
        try:
            for fut in as_completed(futures, loop=self._client.loop):
                out[index[fut.key]] = fut.result()
                done_count += 1
                if progress:
                    progress(done_count, len(tasks))
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
        return out

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def __repr__(self) -> str:
        return f"DaskExecutor({self.address!r})"

