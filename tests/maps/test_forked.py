"""Work in forked children (scaleout.forked_map, scaleout.in_background): each check runs in
a fresh interpreter, since whether a process may fork depends on the threads it runs, and a
test process may hold threads of earlier tests (a Dask cluster's)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

PRELUDE = '''
import os, threading, time
from concurrent.futures.process import BrokenProcessPool

import psutil
import pytest

from rnpid_verify.scaleout import forked_map, in_background

def failing(x):
    if x == 3:
        raise ValueError("task 3 fails")
    return x

def pid_after(seconds):
    time.sleep(seconds)
    return os.getpid()

class AnotherThread:
    def __enter__(self):
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.stop.wait, daemon=True)
        self.thread.start()
    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join()
'''


def run(body: str, env: dict | None = None) -> None:
    script = PRELUDE + textwrap.dedent(body) + "\nprint('done')\n"
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=120,
                          env=None if env is None else {**os.environ, **env})
    assert proc.returncode == 0 and proc.stdout.strip().endswith("done"), proc.stderr


def test_forked_map_runs_unpicklable_work_in_children_and_keeps_the_order():
    """A closure over a lambda (which no pool could pickle) runs in forked children; the
    results come back in task order and progress counts every task."""
    run('''
        square = lambda x: x * x
        seen = []
        out = forked_map(lambda k: (square(k), os.getpid()), 9, 2,
                         progress=lambda d, t: seen.append((d, t)))
        assert [v for v, _ in out] == [k * k for k in range(9)]
        assert os.getpid() not in {pid for _, pid in out}
        assert seen == [(k + 1, 9) for k in range(9)]
    ''')


def test_forked_map_stays_in_this_process_while_another_thread_runs():
    run('''
        with AnotherThread():
            assert set(forked_map(lambda k: os.getpid(), 4, 2)) == {os.getpid()}
        assert forked_map(lambda k: os.getpid(), 3, 1) == [os.getpid()] * 3
    ''')


def test_forked_map_raises_a_failing_task_and_a_dead_child():
    run('''
        with pytest.raises(ValueError, match="task 3 fails"):
            forked_map(failing, 6, 2)
        with pytest.raises(BrokenProcessPool):  # not a hang waiting for the lost task
            forked_map(lambda k: os._exit(1) if k == 2 else k, 6, 2)
    ''')


def test_in_background_computes_in_a_child_while_this_process_goes_on():
    run('''
        t0 = time.monotonic()
        with in_background(lambda: pid_after(1.0)) as job:
            assert job.forked and time.monotonic() - t0 < 0.9  # the block was not held up
            assert job.result() not in (os.getpid(), None)
        assert job.seconds >= 1.0
        with in_background(lambda: failing(3)) as job, pytest.raises(ValueError, match="3"):
            job.result()
        with in_background(None) as job:
            assert job is None
    ''')


def test_in_background_computes_here_when_its_child_dies_or_may_not_fork():
    run('''
        parent = os.getpid()
        with in_background(lambda: os.getpid() if os.getpid() == parent else os._exit(1)
                           ) as job:
            assert job.forked and job.result() == parent
        with AnotherThread(), in_background(os.getpid) as job:
            assert not job.forked and job.result() == parent
    ''')


def test_leaving_the_block_stops_the_background_child():
    run('''
        with pytest.raises(KeyboardInterrupt), in_background(lambda: pid_after(60)) as job:
            child = psutil.Process(job._process.pid)
            raise KeyboardInterrupt
        assert not child.is_running() or child.status() == psutil.STATUS_ZOMBIE
    ''')


def test_what_a_forked_child_compiles_comes_back_to_this_process():
    """The formulas compiled in a child are adopted here: compiling them again afterwards
    (here, or in a later child) is a cache hit, not a new lambdify."""
    run('''
        import sympy as sp
        from rnpid_verify.derivations import codegen

        x = sp.Symbol("x", real=True)
        exprs = [sp.sin(x) * k + x**k for k in range(4)]
        values = forked_map(lambda k: float(codegen.to_numpy((x,), exprs[k])(0.5)), 4, 2)
        calls = []
        real = sp.lambdify
        sp.lambdify = lambda *a, **kw: calls.append(1) or real(*a, **kw)
        assert [float(codegen.to_numpy((x,), e)(0.5)) for e in exprs] == values
        assert calls == []
        # and the children forked later inherit them
        assert forked_map(lambda k: (codegen.to_numpy((x,), exprs[k]), len(calls))[1],
                          4, 2) == [0] * 4
    ''', env={"RNPID_FORMULA_CACHE": "0"})   # no earlier run's formulas on disk to find


def test_the_default_maps_in_forked_children_are_the_maps_computed_here():
    """The run computes its maps with a ForkedExecutor (children inherit the map context):
    every status, margin, p_max and binding condition as computed in this process."""
    run('''
        import dataclasses
        import numpy as np
        from rnpid_verify import scaleout
        from rnpid_verify.config import load_config
        from rnpid_verify.design import MapContext, default_maps
        from rnpid_verify.scaleout import ForkedExecutor, SerialExecutor

        ctx = MapContext.build(load_config("examples/certified_two_link.toml"))
        assert scaleout._may_fork()
        maps = [default_maps(dataclasses.replace(ctx, cache={}), executor=ex, resolution=9)
                for ex in (SerialExecutor(), ForkedExecutor(2))]
        assert len(maps[0]) == len(maps[1]) >= 2
        for a, b in zip(*maps):
            assert a.statuses.keys() == b.statuses.keys() and a.statuses
            for lab in a.statuses:
                np.testing.assert_array_equal(a.statuses[lab], b.statuses[lab])
                np.testing.assert_array_equal(a.margins[lab], b.margins[lab])
            np.testing.assert_array_equal(a.p_max, b.p_max)
            np.testing.assert_array_equal(a.binding, b.binding)
    ''')
