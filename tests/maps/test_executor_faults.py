"""Faults of the executors, with real processes and real signals: a SIGKILLed run leaves no
worker (nor multiprocessing's resource tracker) behind, Ctrl-C stops a local sweep at once,
a malformed or silent scheduler address fails within its timeout, and a Dask cluster that
loses its only worker mid-sweep hands the rest of the sweep to this machine.

The time limits below guard against hangs; they are generous and measure no performance."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import psutil
import pytest

from rnpid_verify.scaleout import (
    Executor,
    LocalExecutor,
    SchedulerUnreachable,
    check_scheduler,
    parse_scheduler_address,
)

ROOT = Path(__file__).resolve().parents[2]

# A sweep of tasks that record their worker's PID and then sleep far longer than any test.
SWEEP_SCRIPT = textwrap.dedent('''
    import json, os, sys, time
    from pathlib import Path

    import psutil

    from rnpid_verify.scaleout import LocalExecutor

    def record_and_sleep(directory, k):
        Path(directory, str(os.getpid())).touch()
        time.sleep(120)
        return k

    if __name__ == "__main__":
        directory = sys.argv[1]
        executor = LocalExecutor(max_workers=2)
        try:
            executor.map(record_and_sleep, [(directory, k) for k in range(8)])
        except KeyboardInterrupt:
            alive = [p.pid for p in psutil.Process().children(recursive=True)
                     if p.status() != psutil.STATUS_ZOMBIE
                     and "resource_tracker" not in " ".join(p.cmdline())]
            print("interrupted", json.dumps(alive), flush=True)
        executor.close()
        print("closed", flush=True)
''')


# forked_map (how ConstantsEngine.all runs the workspace constants and the report draws its
# figures): tasks that finish now and then (so a child may write to its dead parent's pipe)
# for a long time. Like the CLI, the parent turns SIGINT and SIGTERM into KeyboardInterrupt;
# the children inherit that handler through fork.
FORKED_POOL_SCRIPT = textwrap.dedent('''
    import signal, sys, time

    from rnpid_verify.scaleout import forked_map

    def tick(k):
        time.sleep(0.05 * (k % 7))
        return k

    def running(done, total):
        if done == 20:
            print("running", flush=True)

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    if __name__ == "__main__":
        signal.signal(signal.SIGINT, interrupt)
        signal.signal(signal.SIGTERM, interrupt)
        try:
            forked_map(tick, 5000, 2, progress=running)
        except KeyboardInterrupt:
            sys.exit(130)
''')

# The constants of the certified example in a forked pool of two (ConstantsEngine.all).
CONSTANTS_SCRIPT = textwrap.dedent('''
    import tomllib
    from pathlib import Path

    from rnpid_verify.config import parse_config
    from rnpid_verify.derivations.model import build_model
    from rnpid_verify.derivations.quantities import bound_quantities
    from rnpid_verify.verify.certify import assumption_1
    from rnpid_verify.verify.constants import ConstantsEngine
    from rnpid_verify.verify.workspace import workspace_region

    config = parse_config(tomllib.loads(Path("examples/certified_two_link.toml").read_text()))
    model = build_model(config)
    quantities = bound_quantities(model)
    region = workspace_region(config, model, quantities)
    _, eq = assumption_1(config, model, quantities, region)
    print("constants", flush=True)
    ConstantsEngine(config, model, quantities, region, eq.center).all(workers=2)
''')


def record_and_fail_or_sleep(directory: str, k: int) -> int:
    """Task ``k`` of a sweep: records its worker's PID; task 0 fails, the others sleep."""
    Path(directory, str(os.getpid())).touch()
    if k == 0:
        time.sleep(0.5)  # let the other worker start its long task
        raise ValueError("task 0 fails")
    time.sleep(120)
    return k


def slow_square(x: int, seconds: float) -> int:
    time.sleep(seconds)
    return x * x


def _alive(processes: list[psutil.Process]) -> list[int]:
    """The PIDs among ``processes`` still running (a zombie has exited)."""
    out = []
    for p in processes:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p.pid)
        except psutil.NoSuchProcess:
            pass
    return out


def _processes(pids: list[int]) -> list[psutil.Process]:
    """The processes of ``pids`` that still exist (as running or zombie processes)."""
    out = []
    for pid in pids:
        try:
            out.append(psutil.Process(pid))
        except psutil.NoSuchProcess:
            pass
    return out


def _wait_until(predicate, seconds: float, poll: float = 0.1) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll)
    return predicate()


def _recorded_pids(directory: Path) -> list[int]:
    return sorted(int(f.name) for f in directory.iterdir() if f.name.isdigit())


def _start_sweep(tmp_path: Path, **popen) -> tuple[subprocess.Popen, Path]:
    """The sweep script in a subprocess, once both of its workers run a task."""
    script, pids = tmp_path / "sweep.py", tmp_path / "pids"
    script.write_text(SWEEP_SCRIPT)
    pids.mkdir()
    proc = subprocess.Popen([sys.executable, str(script), str(pids)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **popen)
    if not _wait_until(lambda: len(_recorded_pids(pids)) == 2 or proc.poll() is not None, 60):
        proc.kill()
    if len(_recorded_pids(pids)) != 2:
        proc.kill()
        out, err = proc.communicate(timeout=30)
        pytest.fail(f"the sweep did not start two workers: {out}\n{err}")
    return proc, pids


def test_a_killed_run_leaves_no_worker_and_no_resource_tracker(tmp_path):
    proc, pids = _start_sweep(tmp_path)
    children = psutil.Process(proc.pid).children(recursive=True)
    workers = _processes(_recorded_pids(pids))
    trackers = [p for p in children if "resource_tracker" in " ".join(p.cmdline())]
    assert {p.pid for p in workers} <= {p.pid for p in children}
    assert trackers, "the spawned pool should have started a resource tracker"
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=10)
    # the workers poll for their parent every 0.5 s; the tracker exits once they are gone
    assert _wait_until(lambda: not _alive(children), 10), \
        f"orphans after SIGKILL of the run: {_alive(children)}"


def test_ctrl_c_stops_a_local_sweep_at_once_and_leaves_no_worker(tmp_path):
    # a new session, so the SIGINT of the group reaches the run and its workers, as a
    # terminal's Ctrl-C does, and nothing else
    proc, pids = _start_sweep(tmp_path, start_new_session=True)
    workers = _processes(_recorded_pids(pids))
    os.killpg(proc.pid, signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("the sweep did not stop within 15 s of Ctrl-C")
    assert proc.returncode == 0, err
    first, second = out.splitlines()
    assert first.startswith("interrupted") and json.loads(first.split(" ", 1)[1]) == []
    assert second == "closed"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert not _alive(workers)


def _kill_and_check_forked_children(proc: subprocess.Popen, wait_for: str) -> None:
    """Once ``proc`` prints ``wait_for`` and has two forked children, SIGKILL it: the children
    must be gone within a few seconds, and print no traceback."""
    assert proc.stdout.readline().strip() == wait_for
    assert _wait_until(lambda: len(psutil.Process(proc.pid).children()) >= 2, 120)
    children = psutil.Process(proc.pid).children(recursive=True)
    time.sleep(0.5)  # let the children get busy
    proc.send_signal(signal.SIGKILL)
    _, err = proc.communicate(timeout=10)  # EOF: every child holding the pipes has exited
    assert _wait_until(lambda: not _alive(children), 10), _alive(children)
    assert "Traceback" not in err, err


def _start_forked_pool(tmp_path: Path) -> subprocess.Popen:
    script = tmp_path / "forked.py"
    script.write_text(FORKED_POOL_SCRIPT)
    return subprocess.Popen([sys.executable, str(script)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_forked_pool_dies_with_its_parent(tmp_path):
    _kill_and_check_forked_children(_start_forked_pool(tmp_path), "running")


def test_ctrl_c_stops_a_forked_pool_without_tracebacks(tmp_path):
    """The parent's Ctrl-C terminates the children with SIGTERM: with the handler they
    inherited, each would die printing a KeyboardInterrupt traceback."""
    proc = _start_forked_pool(tmp_path)
    assert proc.stdout.readline().strip() == "running"
    children = psutil.Process(proc.pid).children()
    assert len(children) == 2
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=15)
    assert proc.returncode == 130
    assert "Traceback" not in err, err
    assert not _alive(children)


@pytest.mark.slow
def test_the_constants_pool_dies_with_its_parent():
    proc = subprocess.Popen([sys.executable, "-c", CONSTANTS_SCRIPT], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _kill_and_check_forked_children(proc, "constants")


def test_a_failing_task_stops_the_running_ones(tmp_path):
    with LocalExecutor(max_workers=2) as executor:
        t = time.monotonic()
        with pytest.raises(ValueError, match="task 0 fails"):
            executor.map(record_and_fail_or_sleep, [(str(tmp_path), k) for k in range(4)])
        assert time.monotonic() - t < 30
        assert len(_recorded_pids(tmp_path)) == 2
        assert not _alive(_processes(_recorded_pids(tmp_path)))
        assert executor.map(slow_square, [(3, 0.0)]) == [9]  # a fresh pool


@pytest.mark.parametrize("address, canonical", [
    ("tcp://127.0.0.1:8786", "tcp://127.0.0.1:8786"),
    ("  10.0.0.5:8786 ", "tcp://10.0.0.5:8786"),
    ("tls://scheduler.example.org:8786", "tls://scheduler.example.org:8786"),
    ("tcp://[::1]:8786", "tcp://[::1]:8786"),
    ("ucx://10.0.0.5:13337", "ucx://10.0.0.5:13337"),
    ("inproc://10.0.0.5/1234/1", "inproc://10.0.0.5/1234/1"),
])
def test_scheduler_addresses_in_canonical_form(address, canonical):
    assert parse_scheduler_address(address) == canonical


@pytest.mark.parametrize("address, message", [
    ("not a url", "expected tcp://HOST:PORT"),
    ("", "non-empty string"),
    ("http://10.0.0.5:8786", "scheme 'http://' is not one of"),
    ("tcp://10.0.0.5", "expected tcp://HOST:PORT"),
    ("tcp://10.0.0.5:0", "expected tcp://HOST:PORT"),
    ("tcp://10.0.0.5:99999", "expected tcp://HOST:PORT"),
    ("inproc://", "inproc:// needs"),
])
def test_a_malformed_address_fails_at_once(address, message):
    t = time.monotonic()
    with pytest.raises(SchedulerUnreachable, match=message) as info:
        Executor.from_address(address, timeout=10)
    assert time.monotonic() - t < 2
    assert "\n" not in str(info.value)


@pytest.fixture
def silent_listener():
    """A loopback TCP listener that accepts connections and never says a word."""
    server = socket.create_server(("127.0.0.1", 0))
    held, stop = [], threading.Event()

    def accept():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except TimeoutError:
                continue
            except OSError:
                return

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    stop.set()
    thread.join(5)
    for conn in held:
        conn.close()
    server.close()


def test_a_silent_scheduler_fails_within_its_timeout(silent_listener):
    pytest.importorskip("distributed")
    t = time.monotonic()
    with pytest.raises(SchedulerUnreachable, match="no Dask scheduler answered") as info:
        check_scheduler(silent_listener, timeout=2)
    assert time.monotonic() - t < 2 + 5
    assert "\n" not in str(info.value)
    assert not [th for th in threading.enumerate() if th.name == "rnpid-scheduler-check"]


def test_bad_schedulers_leave_nothing_that_holds_up_exit(tmp_path, silent_listener):
    """In a fresh interpreter: a malformed address and a silent peer each raise, and the
    interpreter then exits at once, printing nothing (no Client left to its finaliser)."""
    pytest.importorskip("distributed")
    script = textwrap.dedent(f'''
        from rnpid_verify.scaleout import Executor, SchedulerUnreachable
        for address in ("not a url", {silent_listener!r}):
            try:
                Executor.from_address(address, timeout=2)
            except SchedulerUnreachable as exc:
                print(exc)
    ''')
    t = time.monotonic()
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=60, cwd=tmp_path)
    assert run.returncode == 0 and run.stderr == "", run.stderr
    assert len(run.stdout.splitlines()) == 2
    assert time.monotonic() - t < 2 + 15  # the interpreter's start-up included


# --- a real Dask cluster whose only worker dies -------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster_with_one_worker(tmp_path):
    """(address, worker process): a scheduler and one worker without a nanny on loopback, as
    in test_scaleout.py, but per test, since the test kills the worker."""
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    procs, files = [], []
    try:
        files.append(open(tmp_path / "scheduler.log", "w"))
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
             "--port", str(port), "--no-dashboard"], cwd=ROOT, env=env,
            stdout=files[-1], stderr=subprocess.STDOUT))
        files.append(open(tmp_path / "worker.log", "w"))
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--host",
             "127.0.0.1", "--no-nanny", "--nthreads", "1", "--no-dashboard",
             "--memory-limit", "0", "--local-directory", str(tmp_path), "--death-timeout",
             "60"], cwd=ROOT, env=env, stdout=files[-1], stderr=subprocess.STDOUT))
        from dask.distributed import Client

        deadline, ready = time.monotonic() + 60, False
        while time.monotonic() < deadline and not ready:
            if any(p.poll() is not None for p in procs):
                break
            try:
                check_scheduler(address, timeout=5)
                with Client(address, timeout=5, set_as_default=False) as client:
                    client.wait_for_workers(1, timeout=max(1.0, deadline - time.monotonic()))
                ready = True
            except Exception:  # noqa: BLE001 - not up yet
                time.sleep(0.3)
        if not ready:
            pytest.skip(f"could not start a Dask scheduler and worker on {address}")
        yield address, procs[1]
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        for f in files:
            f.close()


def test_a_sweep_whose_only_worker_dies_finishes_on_this_machine(dask_cluster_with_one_worker):
    address, worker = dask_cluster_with_one_worker
    tasks = [(k, 0.2) for k in range(8)]
    warnings, seen = [], []

    def progress(done: int, total: int) -> None:
        seen.append(done)
        if done == 2:
            worker.send_signal(signal.SIGKILL)

    with Executor.from_address(address, timeout=10, no_worker_timeout=2,
                               on_warning=warnings.append) as executor:
        t = time.monotonic()
        results = executor.map(slow_square, tasks, progress=progress)
        elapsed = time.monotonic() - t
    assert worker.wait(timeout=10) == -signal.SIGKILL
    assert results == [k * k for k in range(8)]
    assert sorted(seen) == list(range(1, 9))
    assert len(warnings) == 1 and "has had no worker for 2 s" in warnings[0]
    assert "remaining" in warnings[0] and "of 8 task(s) on this machine" in warnings[0]
    assert elapsed < 2 + 30
