"""The executors: results in task order, progress per task, seeds per task, and the same
results in this process, in a local process pool and on a real Dask cluster (a scheduler
and a worker started here on loopback, on free ports)."""

from __future__ import annotations

import dataclasses
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rnpid_verify.design import MapAxis, MapSpec, feasibility_map
from rnpid_verify.scaleout import (
    Executor,
    LocalExecutor,
    SerialExecutor,
    config_key,
    process_cache,
    task_seed,
)

ROOT = Path(__file__).resolve().parents[2]


def noisy_sum(seed: int, n: int) -> float:
    """A task that draws random numbers: its result depends on its seed only."""
    return float(np.random.default_rng(seed).standard_normal(n).sum())


def cached_pid(key: str) -> tuple[int, int]:
    """(pid, pid of the first build in this process for key): shows the per-process cache."""
    return os.getpid(), process_cache(("test", key), os.getpid)


def failing(x: int) -> int:
    if x == 3:
        raise ValueError("task 3 fails")
    return x


def _tasks(n=12):
    return [(task_seed(7, k), 1000 + k) for k in range(n)]


def test_task_seeds_are_fixed_and_distinct():
    seeds = [task_seed(7, k) for k in range(100)]
    assert seeds == [task_seed(7, k) for k in range(100)]
    assert len(set(seeds)) == 100
    assert task_seed(8, 0) != task_seed(7, 0)
    with pytest.raises(ValueError):
        task_seed(-1, 0)


def test_serial_and_local_give_the_same_results_in_order():
    tasks = _tasks()
    serial = SerialExecutor().map(noisy_sum, tasks)
    seen = []
    with Executor.local(max_workers=2) as ex:
        local = ex.map(noisy_sum, tasks, progress=lambda d, t: seen.append((d, t)))
        pids = ex.map(cached_pid, [("a",)] * 8)
    assert local == serial == [noisy_sum(*t) for t in tasks]
    assert seen == [(k + 1, len(tasks)) for k in range(len(tasks))]
    for pid, first in pids:  # each worker built its cached object once
        assert pid == first and pid != os.getpid()


def test_a_failing_task_raises_and_the_executor_rejects_bad_tasks():
    with LocalExecutor(max_workers=1) as ex:
        with pytest.raises(ValueError, match="task 3 fails"):
            ex.map(failing, [(k,) for k in range(6)])
    with pytest.raises(TypeError):
        SerialExecutor().map(noisy_sum, [1, 2])
    assert SerialExecutor().map(noisy_sum, []) == []


def test_config_key_keeps_infinity(certified_config):
    cfg = certified_config
    inf = cfg.model_copy(update={"controller": cfg.controller.model_copy(update={
        "s_I": cfg.controller.s_I.model_copy(update={"eps": float("inf")})})})
    assert config_key(inf) != config_key(cfg) and "Infinity" in config_key(inf)


# --- a real Dask cluster on loopback --------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def dask_address(tmp_path_factory):
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    logs = tmp_path_factory.mktemp("dask")
    procs, files = [], []
    try:
        files.append(open(logs / "scheduler.log", "w"))
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
             "--port", str(port), "--no-dashboard"], cwd=ROOT, env=env,
            stdout=files[-1], stderr=subprocess.STDOUT))
        files.append(open(logs / "worker.log", "w"))
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--host",
             "127.0.0.1", "--no-nanny", "--nthreads", "2", "--no-dashboard",
             "--memory-limit", "0", "--local-directory", str(logs), "--death-timeout",
             "60"], cwd=ROOT, env=env, stdout=files[-1], stderr=subprocess.STDOUT))
        from dask.distributed import Client

        deadline = time.monotonic() + 60
        client = None
        while time.monotonic() < deadline:
            if any(p.poll() is not None for p in procs):
                break
            try:
                client = Client(address, timeout=5, set_as_default=False)
                client.wait_for_workers(1, timeout=max(1.0, deadline - time.monotonic()))
                break
            except Exception:  # noqa: BLE001 - not up yet
                if client is not None:
                    client.close()
                    client = None
                time.sleep(0.5)
        if client is None:
            pytest.skip(f"could not start a Dask scheduler and worker on {address}")
        client.close()
        yield address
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


def test_dask_gives_the_same_results_as_local(dask_address):
    tasks = _tasks(16)
    seen = []
    with Executor.from_address(dask_address) as ex:
        assert ex.workers >= 1
        remote = ex.map(noisy_sum, tasks, progress=lambda d, t: seen.append(d))
        pids = {pid for pid, _ in ex.map(cached_pid, [("b",)] * 4)}
    with Executor.local(max_workers=2) as ex:
        local = ex.map(noisy_sum, tasks)
    assert remote == local
    assert sorted(seen) == list(range(1, 17))
    assert os.getpid() not in pids


@pytest.mark.slow
def test_a_map_sweep_is_the_same_on_every_executor(certified_context, dask_address):
    """A map over ε of s: μ̄ per value and sup λ_max(Ĝ) of (33) are branch-and-bound tasks
    (each worker rebuilds the model first); computed here, in a local pool and on Dask,
    the maps are identical."""
    spec = MapSpec("eps slice", MapAxis("eps", [0.25]))

    def fresh():  # the constants, without the per-value caches
        return dataclasses.replace(certified_context, cache={})

    serial = feasibility_map(fresh(), spec, exact_budget=0)
    with Executor.local(max_workers=1) as ex:
        local = feasibility_map(fresh(), spec, executor=ex, exact_budget=0)
    with Executor.from_address(dask_address) as ex:
        remote = feasibility_map(fresh(), spec, executor=ex, exact_budget=0)
    for other in (local, remote):
        assert other.statuses.keys() == serial.statuses.keys()
        for lab in serial.statuses:
            np.testing.assert_array_equal(other.statuses[lab], serial.statuses[lab])
            np.testing.assert_array_equal(other.margins[lab], serial.margins[lab])
        np.testing.assert_array_equal(other.p_max, serial.p_max)
        np.testing.assert_array_equal(other.binding, serial.binding)
    assert "μ̄ by branch and bound for 1 value(s) of ε (1 new)" in serial.notes


def test_a_gain_map_is_the_same_on_dask_and_locally(certified_context, dask_address):
    """A (K_p, K_v) map whose one task is the branch and bound of sup λ_max(Ĝ) in (33),
    run by a worker that rebuilds the model from the configuration."""
    spec = MapSpec("gains", MapAxis.log("K_p", 5.0, 200.0, 9), MapAxis.log("K_v", 1.0, 50.0, 7))
    local = feasibility_map(dataclasses.replace(certified_context, cache={}), spec,
                            exact_budget=0)
    with Executor.from_address(dask_address) as ex:
        remote = feasibility_map(dataclasses.replace(certified_context, cache={}), spec,
                                 executor=ex, exact_budget=0)
    for lab in local.statuses:
        np.testing.assert_array_equal(remote.statuses[lab], local.statuses[lab])
        np.testing.assert_array_equal(remote.margins[lab], local.margins[lab])
    np.testing.assert_array_equal(remote.p_max, local.p_max)
