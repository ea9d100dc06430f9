"""A run's life on the machine: one run per output folder, Ctrl-C and kills that stop it
cleanly, earlier outputs that survive, no stray files, no orphaned processes.

Every test drives the real CLI in a subprocess and sends real signals. The timeouts are hang
guards, not performance claims.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
import pytest

from tests.conftest import EXAMPLES

FAST = ["--no-stability", "--no-sim", "--no-maps", "--no-audit", "--no-design", "--no-report"]
GUARD = 120.0  # seconds before a test gives up on a stage it waits for


class Run:
    """The CLI in a subprocess, with its stderr lines readable as they come."""

    def __init__(self, config: Path, out: Path, *flags: str, env=None):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "rnpid_verify.cli", str(config), "--out", str(out), *flags],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        self.lines: queue.Queue[str] = queue.Queue()
        self.err: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.err.append(line)
            self.lines.put(line)

    def wait_for(self, text: str, timeout: float = GUARD) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                if text in self.lines.get(timeout=0.2):
                    return
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
        raise AssertionError(f"never saw {text!r}; stderr: {''.join(self.err)[-3000:]}")

    def descendants(self) -> list[psutil.Process]:
        try:
            return psutil.Process(self.proc.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            return []

    def finish(self, timeout: float = GUARD) -> int:
        self.proc.wait(timeout=timeout)
        self.out = self.proc.stdout.read()
        self._reader.join(timeout=5)
        self.proc.stdout.close()
        self.proc.stderr.close()
        return self.proc.returncode

    @property
    def stderr(self) -> str:
        return "".join(self.err)


def _earlier_run(out: Path) -> dict[str, bytes]:
    """A folder that holds a good earlier run (as far as the next run can tell)."""
    out.mkdir(parents=True)
    files = {"certificate.json": b'{"verdict": "CERTIFIED", "earlier": true}\n',
             "manifest.json": b'{"files": []}\n', "report.html": b"<p>earlier</p>\n"}
    for name, data in files.items():
        (out / name).write_bytes(data)
    return files


def _snapshot(out: Path) -> dict[str, bytes]:
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*")
            if p.is_file()}


def _stray(out: Path, pid: int) -> list[str]:
    """Files a run with ``pid`` may leave behind: beside the folder and in the temp folder."""
    beside = [p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.")]
    scratch = [p for p in os.listdir(tempfile.gettempdir()) if p.startswith(f"rnpid-run-{pid}-")]
    return beside + scratch


def _alive(procs: list[psutil.Process]) -> list[int]:
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p.pid)
        except psutil.NoSuchProcess:
            pass
    return out


def _until(predicate, timeout: float = 15.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.1)
    return predicate()


def test_a_second_run_into_a_busy_folder_is_refused_and_ctrl_c_stops_the_first(tmp_path):
    out = tmp_path / "out"
    earlier = _earlier_run(out)
    first = Run(EXAMPLES / "paper_case1.toml", out, *FAST)
    first.wait_for("[  verify]")
    second = Run(EXAMPLES / "paper_case1.toml", out, *FAST)
    assert second.finish() == 2
    assert f"in use by another run (PID {first.proc.pid})" in second.stderr
    assert "Traceback" not in second.stderr
    children = first.descendants()
    first.proc.send_signal(signal.SIGINT)
    assert first.finish() == 130
    assert "interrupted (SIGINT); earlier outputs left as they were" in first.stderr
    assert "Traceback" not in first.stderr
    assert _snapshot(out) == earlier
    assert _until(lambda: not _stray(out, first.proc.pid)), _stray(out, first.proc.pid)
    assert _until(lambda: not _alive(children)), _alive(children)


def test_a_killed_run_leaves_the_earlier_outputs_and_no_stray_files(tmp_path):
    out = tmp_path / "out"
    earlier = _earlier_run(out)
    run = Run(EXAMPLES / "certified_two_link.toml", out, *FAST)
    run.wait_for("[  verify]")
    children = run.descendants()
    assert children  # the janitor, at least
    run.proc.kill()
    run.finish()
    assert _snapshot(out) == earlier
    assert _until(lambda: not _stray(out, run.proc.pid)), _stray(out, run.proc.pid)
    assert _until(lambda: not _alive(children)), _alive(children)


def test_a_finished_run_replaces_the_folder_whole_and_lists_its_files(tmp_path):
    out = tmp_path / "out"
    _earlier_run(out)
    run = Run(EXAMPLES / "certified_two_link.toml", out, *FAST)
    assert run.finish() == 0, run.stderr
    files = _snapshot(out)
    assert "report.html" not in files  # the earlier run's report does not linger
    manifest = json.loads(files.pop("manifest.json"))
    assert sorted(f["path"] for f in manifest["files"]) == sorted(files)
    assert manifest["verdict"] == "CERTIFIED"
    assert not _stray(out, run.proc.pid)


@pytest.mark.parametrize("where", ["file", "under_file", "foreign"])
def test_an_output_folder_that_cannot_be_used_is_bad_input(tmp_path, where):
    target = tmp_path / "target"
    if where == "file":
        target.write_text("not a folder")
        out = target
    elif where == "under_file":
        target.write_text("not a folder")
        out = target / "sub"
    else:
        target.mkdir()
        (target / "thesis.tex").write_text("precious")
        out = target
    run = Run(EXAMPLES / "certified_two_link.toml", out, *FAST)
    assert run.finish() == 2
    assert "--out" in run.stderr and "Traceback" not in run.stderr
    if where == "foreign":
        assert (target / "thesis.tex").read_text() == "precious"


@pytest.mark.slow
@pytest.mark.parametrize("stage, flags", [
    ("[stability]", ["--no-sim", "--no-maps", "--no-audit", "--no-design", "--no-report"]),
    ("[simulate]", ["--no-stability", "--no-maps", "--no-audit", "--no-design", "--no-report"]),
    ("[    maps]", ["--no-stability", "--no-sim", "--no-audit", "--no-design", "--no-report"]),
    ("[  report]", ["--no-stability", "--no-sim", "--no-maps", "--no-audit", "--no-design"]),
    ("[   audit]", ["--no-stability", "--no-sim", "--no-maps", "--no-design", "--no-report"]),
])
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGKILL])
def test_every_long_stage_stops_on_a_signal(tmp_path, stage, flags, how):
    out = tmp_path / "out"
    earlier = _earlier_run(out)
    run = Run(EXAMPLES / "certified_two_link.toml", out, *flags)
    run.wait_for(stage)
    time.sleep(1.0)  # into the stage's work (workers started, compilers running)
    children = run.descendants()
    run.proc.send_signal(how)
    rc = run.finish(timeout=30)
    if how == signal.SIGINT:
        assert rc == 130 and "Traceback" not in run.stderr, run.stderr[-3000:]
    assert _snapshot(out) == earlier
    assert _until(lambda: not _stray(out, run.proc.pid)), _stray(out, run.proc.pid)
    assert _until(lambda: not _alive(children)), _alive(children)
