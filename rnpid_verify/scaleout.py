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

Faults
------
* **The parent dies.** Local worker processes run :func:`init_worker_process`: they ignore
  SIGINT (Ctrl-C is the parent's to handle) and a daemon thread polls ``os.getppid()`` every
  :data:`PARENT_POLL_SECONDS` and exits the worker once its parent is gone, so a SIGKILLed run
  leaves no worker behind (and multiprocessing's resource tracker, whose pipe the workers
  hold open, exits with them); a worker that writes to the dead parent's pipe first dies of
  SIGPIPE, silently. ``prctl(PR_SET_PDEATHSIG)`` is not used: it fires when the
  *thread* that started the worker exits, and a process pool may start workers from any
  thread.
* **Ctrl-C or any other exception** inside :meth:`Executor.map` cancels the queued tasks and,
  for a :class:`LocalExecutor`, kills the workers at once instead of waiting for the running
  tasks (:meth:`Executor.terminate`); the next ``map`` starts a fresh pool. Leaving a ``with``
  block by an exception terminates the same way.
* **A wrong or silent scheduler.** :func:`check_scheduler` validates the address
  (:func:`parse_scheduler_address`) and asks the scheduler for its identity in a daemon
  thread with a hard deadline, so it returns or raises :class:`SchedulerUnreachable` within
  about ``timeout`` seconds whatever the peer does; :class:`DaskExecutor` calls it before it
  builds its ``Client``.
* **A cluster without workers.** When the cluster has had no worker for
  ``no_worker_timeout`` seconds (:data:`NO_WORKER_TIMEOUT` by default) during a
  :meth:`DaskExecutor.map`, the tasks not yet finished are cancelled there and run on this
  machine (a :class:`LocalExecutor`), and ``on_warning`` is told how many. Falling back is
  safe because a task is a pure function of its arguments: the results are the ones the
  cluster would have returned, and a run is not lost to a cluster that lost its workers. A
  task whose failure itself kills workers still fails: Dask reports it as ``KilledWorker``.
"""

from __future__ import annotations

import abc
import asyncio
import contextlib
import json
import logging
import multiprocessing
import os
import pickle
import queue
import re
import signal
import socket
import threading
import time
from collections.abc import Callable, Hashable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

import numpy as np

from .errors import SchedulerUnreachable

__all__ = ["Executor", "SerialExecutor", "LocalExecutor", "ForkedExecutor", "DaskExecutor",
           "Progress",
           "SchedulerUnreachable", "check_scheduler", "parse_scheduler_address",
           "init_worker_process", "NO_WORKER_TIMEOUT", "PARENT_POLL_SECONDS", "task_seed",
           "process_cache", "seed_process_cache", "config_key", "clear_process_cache",
           "forked_map", "in_background"]

T = TypeVar("T")

Progress = Callable[[int, int], None]
"""``progress(done, total)``, called once per completed task (in completion order)."""

# Process pools start workers with "spawn": the parent may hold threads (BLAS, Dask, IPOPT)
# and forking a threaded process can deadlock; spawned workers import the package afresh.
_START_METHOD = "spawn"

PARENT_POLL_SECONDS = 0.5
"""How often a local worker checks that its parent is alive: an orphan outlives a killed run
by at most this long."""

NO_WORKER_TIMEOUT = 30.0
"""Seconds a Dask cluster may have no worker during a sweep before the remaining tasks run
on this machine: long enough for a nanny or an autoscaler to bring a worker back."""

# How long a worker has to exit after SIGTERM before it gets SIGKILL.
_TERMINATE_GRACE_SECONDS = 1.0
# What the scheduler check may take beyond its own timeout before it is abandoned (the
# asyncio timeout should fire first; this bounds a handshake that ignores cancellation).
_CHECK_GRACE_SECONDS = 2.0
# How often DaskExecutor.map wakes to see whether the cluster still has workers.
_DASK_POLL_SECONDS = 0.5
# The longest wait for the scheduler's answer while a sweep polls it, or while closing.
_DASK_CALL_TIMEOUT = 5.0

_SCHEDULER_SCHEMES = ("tcp", "tls", "ucx", "inproc")
_HOST_PORT = re.compile(r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})")

logger = logging.getLogger(__name__)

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


def init_worker_process(parent_pid: int) -> None:
    """Prepare a worker process of a local pool: ignore SIGINT, and exit once ``parent_pid``
    is no longer its parent.

    Ctrl-C in a terminal reaches every process of the foreground group; the parent handles
    it (it cancels the sweep and terminates the workers), so a worker ignores it instead of
    printing a ``KeyboardInterrupt`` traceback. SIGTERM, with which the parent stops its
    workers, gets its default action back: a forked worker would otherwise inherit whatever
    handler the parent installed (the CLI turns SIGTERM into ``KeyboardInterrupt``) and die
    with a traceback. A daemon thread polls ``os.getppid()`` every
    :data:`PARENT_POLL_SECONDS` and calls ``os._exit`` once the worker has been re-parented,
    i.e. its parent died without stopping it (SIGKILL). SIGPIPE gets its default action
    back (Python ignores it): a worker that finishes a task in the meantime and writes its
    result to the dead parent's pipe ends there, silently, instead of printing a
    ``BrokenPipeError`` traceback (workers only compute: no other write of theirs meets
    a closed pipe).

    Parameters
    ----------
    parent_pid : int
        ``os.getpid()`` of the process that starts the pool, passed rather than read here so
        that a parent which died before the worker got this far is noticed too.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    threading.Thread(target=_exit_when_orphaned, args=(int(parent_pid),), daemon=True,
                     name="rnpid-parent-watchdog").start()


def _exit_when_orphaned(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(1)  # no clean-up: nobody is left to take the results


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

    Use as a context manager (``with Executor.local() as ex: ...``): leaving the block
    normally calls :meth:`close`, leaving it by an exception (Ctrl-C included) calls
    :meth:`terminate`.
    """

    @abc.abstractmethod
    def map(self, fn: Callable[..., T], tasks: Sequence[tuple], *,
            progress: Progress | None = None) -> list[T]:
        """``[fn(*args) for args in tasks]``, possibly in parallel; ``progress(done, total)``
        after each completed task. An exception raised by a task is re-raised here; any
        exception (a task's, ``KeyboardInterrupt``) cancels the tasks not yet run."""

    @property
    def workers(self) -> int:
        """How many tasks can run at once (used to size batches)."""
        return 1

    def close(self) -> None:  # noqa: B027 - optional hook, nothing to release by default
        """Release the executor's resources (never a :class:`DaskExecutor`'s cluster)."""

    def terminate(self) -> None:
        """Stop now, for the interrupt path: cancel the tasks not yet run, do not wait for
        the running ones, release the resources. When it returns, no worker process this
        executor started is alive. The default is :meth:`close`."""
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.terminate()

    @staticmethod
    def serial() -> SerialExecutor:
        return SerialExecutor()

    @staticmethod
    def local(max_workers: int | None = None) -> LocalExecutor:
        """A process pool over all cores (or ``max_workers``)."""
        return LocalExecutor(max_workers)

    @staticmethod
    def from_address(address: str, *, timeout: float = 30.0,
                     no_worker_timeout: float = NO_WORKER_TIMEOUT,
                     on_warning: Callable[[str], None] | None = None) -> DaskExecutor:
        """An executor on the existing Dask distributed cluster at ``address``
        (e.g. ``"tcp://10.0.0.5:8786"``); see :class:`DaskExecutor`. Raises
        :class:`SchedulerUnreachable` within about ``timeout`` seconds when the address is
        malformed or no scheduler answers there."""
        return DaskExecutor(address, timeout=timeout, no_worker_timeout=no_worker_timeout,
                            on_warning=on_warning)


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


class ForkedExecutor(Executor):
    """Each :meth:`map` in children forked for it (:func:`forked_map`): its tasks see this
    process as it is at the call (its caches, what earlier maps compiled), nothing is
    pickled but the arguments and results, and no pool outlives the call. For sweeps whose
    tasks read state built here (a map context's process cache)."""

    def __init__(self, max_workers: int | None = None):
        if max_workers is not None and int(max_workers) < 1:
            raise ValueError(f"ForkedExecutor: max_workers must be >= 1, got {max_workers}")
        self._max_workers = int(max_workers) if max_workers else _available_cores()

    @property
    def workers(self) -> int:
        return self._max_workers

    def map(self, fn, tasks, *, progress=None):
        tasks = _check_tasks(fn, tasks)
        return forked_map(lambda k: fn(*tasks[k]), len(tasks), self._max_workers,
                          progress=progress)

    def __repr__(self) -> str:
        return f"ForkedExecutor({self._max_workers})"


def _available_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _stop_processes(processes: Sequence[multiprocessing.process.BaseProcess]) -> None:
    """SIGTERM each process, SIGKILL those still alive after a grace period, and reap them."""
    for p in processes:
        with contextlib.suppress(ValueError, OSError):  # already closed or reaped
            p.terminate()
    deadline = time.monotonic() + _TERMINATE_GRACE_SECONDS
    for p in processes:
        with contextlib.suppress(ValueError, OSError):
            p.join(max(0.0, deadline - time.monotonic()))
    for p in processes:
        with contextlib.suppress(ValueError, OSError):
            if p.is_alive():
                p.kill()
                p.join(_TERMINATE_GRACE_SECONDS)


class LocalExecutor(Executor):
    """A ``concurrent.futures.ProcessPoolExecutor`` over all cores (spawned workers, or
    forked ones with ``start_method="fork"``: see :func:`forked_map`).

    The pool starts on first use and is kept until :meth:`close`, so the workers' process
    caches survive from one sweep to the next. Its workers run :func:`init_worker_process`
    (they ignore SIGINT and exit when this process dies). An exception inside :meth:`map`
    (Ctrl-C, a failing task, a broken pool) terminates the workers at once; the next
    :meth:`map` starts a fresh pool.
    """

    def __init__(self, max_workers: int | None = None, start_method: str = _START_METHOD):
        if max_workers is not None and int(max_workers) < 1:
            raise ValueError(f"LocalExecutor: max_workers must be >= 1, got {max_workers}")
        self._max_workers = int(max_workers) if max_workers else _available_cores()
        self._start_method = start_method
        self._pool: ProcessPoolExecutor | None = None

    @property
    def workers(self) -> int:
        return self._max_workers

    def _ensure_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self._max_workers,
                mp_context=multiprocessing.get_context(self._start_method),
                initializer=init_worker_process, initargs=(os.getpid(),))
        return self._pool

    def map(self, fn, tasks, *, progress=None):
        tasks = _check_tasks(fn, tasks)
        if not tasks:
            return []
        out: list[Any] = [None] * len(tasks)
        try:
            pool = self._ensure_pool()
            # Finished futures arrive through a queue, not concurrent.futures.wait: wait()
            # takes every pending future's lock one by one, and a Ctrl-C between two of them
            # leaves the ones taken locked for good, so the pool's shutdown (which cancels
            # them) hangs the interpreter's exit.
            finished: queue.SimpleQueue = queue.SimpleQueue()
            futures = {}
            for k, args in enumerate(tasks):
                fut = pool.submit(fn, *args)
                futures[fut] = k
                fut.add_done_callback(finished.put)
            for done_count in range(1, len(tasks) + 1):
                fut = finished.get()
                out[futures[fut]] = fut.result()
                if progress:
                    progress(done_count, len(tasks))
        except BaseException:
            # Ctrl-C, a failed task or a dead worker: the other results are not wanted, so
            # stop the workers now rather than wait for their running tasks.
            self.terminate()
            raise
        return out

    def close(self) -> None:
        """Shut the pool down, waiting for the workers to exit (they are idle between
        sweeps); interrupted, it terminates them instead."""
        if self._pool is None:
            return
        try:
            self._pool.shutdown(wait=True, cancel_futures=True)
        except BaseException:
            self.terminate()
            raise
        self._pool = None

    def terminate(self) -> None:
        """Cancel the queued tasks and kill the workers without waiting for running tasks
        (SIGTERM, then SIGKILL a second later); when it returns no worker of the pool is
        alive."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # ProcessPoolExecutor (Python 3.11) has no public way to stop running tasks; its
        # ``_processes`` dict (pid -> Process) is the only handle on the workers. Read it,
        # and the manager thread, before shutdown() drops them.
        workers = list((getattr(pool, "_processes", None) or {}).values())
        manager = getattr(pool, "_executor_manager_thread", None)
        pool.shutdown(wait=False, cancel_futures=True)
        _stop_processes(workers)
        if manager is not None:
            # With its workers gone the manager thread marks the pool broken and ends;
            # joining it here keeps interpreter exit from waiting on it later.
            manager.join(_TERMINATE_GRACE_SECONDS)

    def __repr__(self) -> str:
        return f"LocalExecutor(max_workers={self._max_workers})"


def _may_fork() -> bool:
    """Whether this process may fork workers: ``fork`` exists, this is no daemonic process
    (which may not have children), and no other Python thread runs (a Dask client's, a
    pool's manager): a child inherits every lock as it was at the fork, and one held by the
    other thread would stay held in it for good."""
    return ("fork" in multiprocessing.get_all_start_methods()
            and not multiprocessing.current_process().daemon
            and threading.active_count() == 1)


_FORKED_TASK: Callable[[int], Any] | None = None


def _run_forked_task(k: int) -> tuple[Any, bytes | None]:
    from .derivations import codegen

    with codegen.recorded() as compiled:
        out = _FORKED_TASK(k)
    try:
        return out, pickle.dumps(compiled) if compiled else None
    except Exception:  # noqa: BLE001 - a formula that does not pickle is compiled again here
        return out, None


def _adopt_compiled(blob: bytes | None) -> None:
    from .derivations import codegen

    if blob is not None:
        codegen.adopt(pickle.loads(blob))


def forked_map(fn: Callable[[int], T], count: int, workers: int | None = None, *,
               progress: Progress | None = None) -> list[T]:
    """``[fn(k) for k in range(count)]``, computed in up to ``workers`` forked children of
    this process (default: the cores available); ``progress(done, count)`` after each.

    For work on objects that do not pickle (compiled SymPy functions, Matplotlib figures):
    a child inherits ``fn`` and everything it reads as they are at the fork, and only ``k``
    and the result cross the pipe (a result must pickle), with the source of the formulas
    the child compiled (:func:`~rnpid_verify.derivations.codegen.recorded`), which this
    process adopts: its later work and later children do not compile them again. The children are a
    :class:`LocalExecutor`'s: they ignore SIGINT and exit when this process dies; Ctrl-C,
    a failing task or a dead child terminates them at once and is raised here.

    Runs in this process, in order, when one worker would do (``workers`` or ``count``
    ≤ 1) or when :func:`_may_fork` says no."""
    global _FORKED_TASK
    workers = min(_available_cores() if workers is None else int(workers), count)
    if workers <= 1 or not _may_fork():
        out = []
        for k in range(count):
            out.append(fn(k))
            if progress:
                progress(k + 1, count)
        return out
    _FORKED_TASK = fn
    try:
        with LocalExecutor(workers, start_method="fork") as pool:
            done = pool.map(_run_forked_task, [(k,) for k in range(count)],
                            progress=progress)
        for _, compiled in done:
            _adopt_compiled(compiled)
        return [out for out, _ in done]
    finally:
        _FORKED_TASK = None


# --- Dask -------------------------------------------------------------------------------------
def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def parse_scheduler_address(address: str) -> str:
    """The Dask scheduler address ``address`` in canonical form, or
    :class:`SchedulerUnreachable` naming what is wrong with it.

    Accepted: ``tcp://HOST:PORT``, ``tls://HOST:PORT``, ``ucx://HOST:PORT`` (HOST a name, an
    IPv4 address or a bracketed IPv6 address; PORT 1-65535), ``inproc://...``, and a bare
    ``HOST:PORT``, which Dask reads as TCP (returned as ``tcp://HOST:PORT``).
    """
    if not isinstance(address, str) or not address.strip():
        raise SchedulerUnreachable(f"the Dask scheduler address must be a non-empty string "
                                   f"such as tcp://10.0.0.5:8786, got {address!r}")
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme not in _SCHEDULER_SCHEMES:
        raise SchedulerUnreachable(
            f"{address!r} is not a Dask scheduler address: the scheme {scheme + '://'!r} is "
            f"not one of " + ", ".join(f"{s}://" for s in _SCHEDULER_SCHEMES))
    if scheme == "inproc":
        if not rest or any(c.isspace() for c in rest):
            raise SchedulerUnreachable(f"{address!r} is not a Dask scheduler address: "
                                       f"inproc:// needs the address of a scheduler in this "
                                       f"process")
        return f"{scheme}://{rest}"
    match = _HOST_PORT.fullmatch(rest)
    if match is None or not 1 <= int(match["port"]) <= 65535:
        raise SchedulerUnreachable(f"{address!r} is not a Dask scheduler address: expected "
                                   f"{scheme}://HOST:PORT, e.g. {scheme}://10.0.0.5:8786")
    return f"{scheme}://{match['host']}:{int(match['port'])}"


async def _scheduler_identity(address: str, timeout: float) -> dict:
    from distributed.core import rpc
    from distributed.security import Security

    connection_args = Security().get_connection_args("client")
    async with rpc(address, timeout=timeout, connection_args=connection_args) as scheduler:
        return await scheduler.identity()


def _run_with_deadline(make_coroutine: Callable[[], Any], timeout: float) -> Any:
    """Run ``make_coroutine()`` on its own event loop in a daemon thread, cancelled after
    ``timeout`` seconds; wait for the thread at most ``_CHECK_GRACE_SECONDS`` longer, then
    abandon it (a daemon thread does not hold up interpreter exit). TimeoutError when the
    deadline passes."""
    outcome: dict[str, Any] = {}

    def run() -> None:
        try:
            outcome["value"] = asyncio.run(asyncio.wait_for(make_coroutine(), timeout))
        except BaseException as exc:  # noqa: BLE001 - handed to the waiting thread
            outcome["error"] = exc

    thread = threading.Thread(target=run, daemon=True, name="rnpid-scheduler-check")
    thread.start()
    thread.join(timeout + _CHECK_GRACE_SECONDS)
    if thread.is_alive():
        raise TimeoutError(f"no answer within {timeout:g} s")
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


def _probe_tcp(address: str, timeout: float) -> None:
    """Fail at once when nothing listens at a tcp:// or tls:// address (Dask's own connect
    retries a refused connection until its timeout)."""
    scheme, _, rest = address.partition("://")
    if scheme not in ("tcp", "tls"):
        return
    host, _, port = rest.rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except TimeoutError:
        raise SchedulerUnreachable(f"no Dask scheduler answered at {address} within "
                                   f"{timeout:g} s") from None
    except OSError as exc:
        raise SchedulerUnreachable(f"cannot reach the Dask scheduler at {address}: "
                                   f"{exc.strerror or exc}") from None


def check_scheduler(address: str, timeout: float = 10.0) -> str:
    """Check that a Dask scheduler answers at ``address``; return the address in canonical
    form (:func:`parse_scheduler_address`).

    The address is validated first, then the scheduler is asked for its identity with a hard
    deadline, so this returns or raises within about ``timeout`` seconds (at most
    ``timeout`` + 2 s) whatever the peer does -- refuses, accepts and stays silent, or is
    not a scheduler. Nothing it starts outlives it except, after a deadline, an abandoned
    daemon thread.

    Raises
    ------
    SchedulerUnreachable
        With a one-line message naming the address: malformed, unreachable, silent for
        ``timeout`` seconds, or not a scheduler.
    """
    address = parse_scheduler_address(address)
    if not timeout > 0:
        raise ValueError(f"check_scheduler: timeout must be > 0 s, got {timeout}")
    _probe_tcp(address, timeout)
    try:
        identity = _run_with_deadline(lambda: _scheduler_identity(address, timeout), timeout)
    except TimeoutError:
        raise SchedulerUnreachable(f"no Dask scheduler answered at {address} within "
                                   f"{timeout:g} s") from None
    except Exception as exc:  # noqa: BLE001 - every failure to connect means the same here
        raise SchedulerUnreachable(f"cannot reach the Dask scheduler at {address}: "
                                   f"{_one_line(exc)}") from None
    kind = identity.get("type") if isinstance(identity, dict) else None
    if kind != "Scheduler":
        raise SchedulerUnreachable(f"{address} answered, but as {kind or 'something'} rather "
                                   f"than a Dask scheduler")
    return address


class DaskExecutor(Executor):
    """Tasks on an existing Dask distributed cluster, through ``dask.distributed.Client``.

    Every task is submitted with ``pure=False`` (so equal arguments are still run as separate
    tasks) and gathered in task order. :meth:`close` closes the client, not the cluster.

    Parameters
    ----------
    address : str
        The scheduler, e.g. ``"tcp://10.0.0.5:8786"`` (see :func:`parse_scheduler_address`).
    timeout : float
        Seconds to wait for the scheduler to answer (:func:`check_scheduler`) and for the
        client to connect.
    no_worker_timeout : float
        Seconds the cluster may have no worker during :meth:`map` before the tasks not yet
        finished run on this machine instead (a :class:`LocalExecutor`, started then and
        kept until :meth:`close`). The clock runs across sweeps: once the cluster has been
        empty that long, the next sweep falls back at once unless a worker has come back.
    on_warning : callable, optional
        ``on_warning(message)`` is called with one line when the executor falls back to
        this machine; the default logs it on the ``rnpid_verify.scaleout`` logger.

    Raises
    ------
    SchedulerUnreachable
        When the address is malformed or no scheduler answers there within ``timeout``.
    """

    def __init__(self, address: str, *, timeout: float = 30.0,
                 no_worker_timeout: float = NO_WORKER_TIMEOUT,
                 on_warning: Callable[[str], None] | None = None):
        if not no_worker_timeout > 0:
            raise ValueError(f"DaskExecutor: no_worker_timeout must be > 0 s, got "
                             f"{no_worker_timeout}")
        self.address = check_scheduler(address, timeout)
        self.no_worker_timeout = float(no_worker_timeout)
        self._on_warning = on_warning
        self._fallback: LocalExecutor | None = None
        self._no_workers_since: float | None = None
        self._client = self._connect(timeout)

    def _connect(self, timeout: float):
        from dask.distributed import Client

        try:
            return Client(self.address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:  # the scheduler went away since the check
            raise SchedulerUnreachable(f"cannot connect a Dask client to {self.address}: "
                                       f"{_one_line(exc)}") from None

    @property
    def client(self):
        return self._client

    def _nthreads(self) -> dict:
        """Threads per worker, as the scheduler sees them now ({} if it does not answer)."""
        try:
            return dict(self._client.nthreads(callback_timeout=_DASK_CALL_TIMEOUT))
        except Exception:  # noqa: BLE001 - no answer: no worker to count on either
            return {}

    @property
    def workers(self) -> int:
        return max(1, sum(int(n) for n in self._nthreads().values()))

    def _no_workers_for_too_long(self) -> bool:
        """Whether the cluster has had no worker for ``no_worker_timeout`` seconds, counted
        from the first poll that found none (across sweeps) and reset by any worker."""
        now = time.monotonic()
        if self._nthreads():
            self._no_workers_since = None
            return False
        if self._no_workers_since is None:
            self._no_workers_since = now
        return now - self._no_workers_since >= self.no_worker_timeout

    def map(self, fn, tasks, *, progress=None):
        tasks = _check_tasks(fn, tasks)
        if not tasks:
            return []
        out: list[Any] = [None] * len(tasks)
        finished = [False] * len(tasks)
        futures: list = []
        try:
            futures = [self._client.submit(fn, *args, pure=False) for args in tasks]
            # Each future reports its index when it ends, so the loop below can wait with a
            # timeout and look at the workers in between.
            ended: queue.Queue[int] = queue.Queue()
            for k, fut in enumerate(futures):
                fut.add_done_callback(lambda _, k=k: ended.put(k))
            done_count, next_check = 0, 0.0
            while done_count < len(tasks):
                if time.monotonic() >= next_check:
                    if self._no_workers_for_too_long():
                        self._run_rest_here(fn, tasks, out, finished, futures, progress)
                        return out
                    next_check = time.monotonic() + _DASK_POLL_SECONDS
                try:
                    k = ended.get(timeout=_DASK_POLL_SECONDS)
                except queue.Empty:
                    continue
                out[k], finished[k] = futures[k].result(), True
                done_count += 1
                if progress:
                    progress(done_count, len(tasks))
        except BaseException:
            self._cancel(futures)
            raise
        return out

    def _run_rest_here(self, fn, tasks, out, finished, futures, progress) -> None:
        """Cancel the unfinished tasks on the cluster and run them on this machine."""
        rest = [k for k, f in enumerate(finished) if not f]
        self._cancel([futures[k] for k in rest])
        self._warn(f"the Dask cluster at {self.address} has had no worker for "
                   f"{self.no_worker_timeout:g} s: running the remaining {len(rest)} of "
                   f"{len(tasks)} task(s) on this machine")
        if self._fallback is None:
            self._fallback = LocalExecutor()
        base = len(tasks) - len(rest)
        local_progress = (lambda d, t: progress(base + d, len(tasks))) if progress else None
        for k, result in zip(rest, self._fallback.map(fn, [tasks[k] for k in rest],
                                                      progress=local_progress)):
            out[k] = result

    def _warn(self, message: str) -> None:
        if self._on_warning is not None:
            self._on_warning(message)
        else:
            logger.warning(message)

    def _cancel(self, futures) -> None:
        if futures and self._client is not None:
            with contextlib.suppress(Exception):  # a batched message: best effort
                self._client.cancel(futures)

    def close(self) -> None:
        """Close the client (not the cluster) and the local fallback pool, if one was
        started."""
        try:
            if self._fallback is not None:
                self._fallback.close()
        finally:
            self._fallback = None
            self._close_client()

    def terminate(self) -> None:
        """Kill the local fallback pool, if any, and close the client without waiting for
        the cluster."""
        try:
            if self._fallback is not None:
                self._fallback.terminate()
        finally:
            self._fallback = None
            self._close_client()

    def _close_client(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            with contextlib.suppress(Exception):  # a scheduler that went away: nothing to do
                client.close(timeout=_DASK_CALL_TIMEOUT)

    def __repr__(self) -> str:
        return f"DaskExecutor({self.address!r})"


def _background_child(fn: Callable[[], Any], conn, parent_pid: int) -> None:
    init_worker_process(parent_pid)
    t0 = time.perf_counter()
    try:
        answer = ("value", fn(), time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - raised again in the parent
        answer = ("raised", exc, 0.0)
    try:
        conn.send(answer)
    except Exception as exc:  # noqa: BLE001 - the value or the exception does not pickle
        conn.send(("raised", RuntimeError(f"{type(exc).__name__}: {exc}"), 0.0))
    conn.close()


class Background:
    """``fn()`` computed in a forked child while this process goes on with other work
    (:func:`in_background`); :meth:`result` waits for it."""

    def __init__(self, fn: Callable[[], T]):
        self._fn = fn
        self._process = None
        self.forked = False  # whether a child was started (it may be gone by now)
        self._conn = None
        self.seconds: float | None = None   # what fn() itself took, wherever it ran
        if _may_fork():
            ctx = multiprocessing.get_context("fork")
            self._conn, child_end = ctx.Pipe(duplex=False)
            self._process = ctx.Process(target=_background_child, daemon=True,
                                        args=(fn, child_end, os.getpid()))
            self._process.start()
            self.forked = True
            child_end.close()

    def result(self) -> T:
        """The value of ``fn()`` (an exception it raised is raised here). Computed here
        and now when no child was started, or when the child died without an answer."""
        if self._process is None:
            t0 = time.perf_counter()
            value = self._fn()
            self.seconds = time.perf_counter() - t0
            return value
        try:
            kind, value, self.seconds = self._conn.recv()
        except EOFError:  # the child died (killed, out of memory): do the work here
            kind = None
        finally:
            self.stop()
        if kind is None:
            return self.result()
        if kind == "raised":
            raise value
        return value

    def stop(self) -> None:
        """Stop the child (if still running) and release it; :meth:`result` then computes
        here."""
        process, self._process = self._process, None
        if process is not None:
            _stop_processes([process])
            self._conn.close()


@contextlib.contextmanager
def in_background(fn: Callable[[], T] | None) -> Iterator[Background | None]:
    """``with in_background(fn) as job: ...; job.result()``: ``fn()`` runs in a forked child
    (a daemon that ignores SIGINT and exits when this process dies) while the block runs;
    leaving the block, by an exception (Ctrl-C) or not, stops a child still running. Where
    this process may not fork (:func:`_may_fork`) ``job.result()`` computes ``fn()`` here.
    ``fn`` must be a pure function of what it reads, its value must pickle. ``fn`` None:
    nothing to do, ``job`` is None."""
    job = None if fn is None else Background(fn)
    try:
        yield job
    finally:
        if job is not None:
            job.stop()
