"""The output folder of one run: locked, staged, and swapped in whole.

A run never writes into the folder a reader sees. It takes a lock beside the folder
(``.NAME.lock``; a second run into the same folder is refused with the holder's PID), writes
every file into a hidden sibling ``.NAME.staging-PID``, records them in ``manifest.json`` and
then exchanges the staging folder with the old one in one ``renameat2(RENAME_EXCHANGE)``
(two renames where that call is missing). A reader sees the old run or the new one, never a
mix; an interrupted or failed run leaves the old folder as it was.

:func:`atomic_write` puts one file in place so that a reader sees the old file or the whole
new one (a temporary file beside it, fsynced, then renamed over its name);
:func:`write_stability` writes the closed-loop stage's files with it.

A killed process cleans nothing, so a *janitor* (a small Python process in its own session,
started with the run) waits on a pipe; when the pipe closes because the run ended however it
ended, it removes what the run left: the staging folder, the run's temporary folder (compiled
simulation code, compiler scratch files) and the lock.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from .errors import RnpidError

__all__ = ["RunFolder", "FolderInUse", "OutputFolderError", "MANIFEST", "atomic_write",
           "write_stability"]

MANIFEST = "manifest.json"
# Files that mark a folder as an earlier run's (older runs wrote no manifest).
_RUN_MARKERS = (MANIFEST, "certificate.json")

_RENAME_EXCHANGE = 2

_JANITOR = r"""
import fcntl, os, shutil, signal, sys
signal.signal(signal.SIGINT, signal.SIG_IGN)
staging, scratch, lock, owner = sys.argv[1:5]
sys.stdin.buffer.read()  # returns when the run's end of the pipe closes
for path in (staging, scratch):
    shutil.rmtree(path, ignore_errors=True)
try:
    fd = os.open(lock, os.O_RDWR)
except OSError:
    sys.exit(0)
try:
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    if os.read(fd, 32).decode(errors="replace").strip() == owner:
        os.unlink(lock)
except OSError:
    pass
"""


class OutputFolderError(RnpidError):
    """The output folder cannot be used (a file in the way, not writable, foreign files)."""


class FolderInUse(OutputFolderError):
    """Another run holds the output folder's lock."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2``); False where it is not available."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd = -100
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a))


class RunFolder:
    """``with RunFolder(out) as folder: ...write into folder.staging...; folder.commit()``.

    Leaving the block without :meth:`commit` (an error, Ctrl-C) discards the staged files.
    """

    def __init__(self, out: str | Path):
        self.out = Path(os.path.realpath(os.path.abspath(out)))
        self.parent = self.out.parent
        self.lock_path = self.parent / f".{self.out.name}.lock"
        self.staging = self.parent / f".{self.out.name}.staging-{os.getpid()}"
        self.scratch: Path | None = None
        self._lock_fd: int | None = None
        self._janitor: subprocess.Popen | None = None
        self._saved_tmp: tuple[str | None, str | None] | None = None
        self.committed = False

    # -- opening ---------------------------------------------------------------------
    def __enter__(self) -> RunFolder:
        self._check_path()
        try:
            self.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputFolderError(f"--out {self.out}: cannot create {self.parent}: "
                                    f"{exc.strerror}") from None
        self._lock()
        try:
            self._sweep_stale()
            self.staging.mkdir()
            self.scratch = Path(tempfile.mkdtemp(prefix=f"rnpid-run-{os.getpid()}-"))
            self._start_janitor()
            self._use_scratch()
        except BaseException:
            self._close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._close()

    def _check_path(self) -> None:
        for p in [self.out, *self.out.parents]:
            if p.exists() and not p.is_dir():
                raise OutputFolderError(f"--out {self.out}: {p} is a file, not a folder")
        if self.out.is_dir() and any(self.out.iterdir()) and not any(
                (self.out / m).is_file() for m in _RUN_MARKERS):
            raise OutputFolderError(
                f"--out {self.out}: the folder holds files that are not an rnpid-verify run "
                f"(no {MANIFEST}); a run replaces its whole output folder, so choose an empty "
                f"or new folder")

    def _lock(self) -> None:
        while True:
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise OutputFolderError(f"--out {self.out}: cannot create the lock "
                                        f"{self.lock_path}: {exc.strerror}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                raise FolderInUse(f"{self.out} is in use by another run (PID {holder}); "
                                  f"wait for it or choose another --out") from None
            try:  # the lock file may have been removed by its last holder meanwhile
                same = os.fstat(fd).st_ino == os.stat(self.lock_path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._lock_fd = fd

    def _sweep_stale(self) -> None:
        """Staging folders of runs that were killed before their janitor could act."""
        for p in self.parent.glob(f".{self.out.name}.staging-*"):
            pid = p.name.rsplit("-", 1)[-1]
            if pid.isdigit() and (int(pid) == os.getpid() or not _pid_alive(int(pid))):
                shutil.rmtree(p, ignore_errors=True)

    def _start_janitor(self) -> None:
        self._janitor = subprocess.Popen(
            [sys.executable, "-I", "-S", "-c", _JANITOR, str(self.staging), str(self.scratch),
             str(self.lock_path), str(os.getpid())],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True, close_fds=True)

    def _use_scratch(self) -> None:
        """Temporary files of this run (and of its workers and compilers) go to scratch."""
        self._saved_tmp = (tempfile.tempdir, os.environ.get("TMPDIR"))
        tempfile.tempdir = str(self.scratch)
        os.environ["TMPDIR"] = str(self.scratch)

    # -- closing ---------------------------------------------------------------------
    def commit(self, about: dict | None = None) -> None:
        """Write the manifest (with ``about``, e.g. the config's hash) and put the staged
        folder in place of the old one."""
        (self.staging / MANIFEST).write_text(
            json.dumps(_manifest(self.staging) | (about or {}), indent=2,
                       ensure_ascii=False) + "\n", encoding="utf-8")
        os.chmod(self.staging, 0o777 & ~_umask())  # mkdir honours the umask; be explicit
        if self.out.exists():
            if not _exchange(self.staging, self.out):
                old = self.parent / f".{self.out.name}.old-{os.getpid()}"
                os.rename(self.out, old)
                os.rename(self.staging, self.out)
                self.staging = old
        else:
            os.rename(self.staging, self.out)
        self.committed = True

    def _close(self) -> None:
        if self._saved_tmp is not None:
            tempfile.tempdir, tmpdir = self._saved_tmp
            if tmpdir is None:
                os.environ.pop("TMPDIR", None)
            else:
                os.environ["TMPDIR"] = tmpdir
            self._saved_tmp = None
        shutil.rmtree(self.staging, ignore_errors=True)  # the new run's, or the old one
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)
        if self._lock_fd is not None:
            try:
                os.unlink(self.lock_path)
            except FileNotFoundError:
                pass
            os.close(self._lock_fd)
            self._lock_fd = None
        if self._janitor is not None:
            self._janitor.stdin.close()  # nothing left for it to do; it exits
            try:
                self._janitor.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._janitor.kill()
            self._janitor = None


def atomic_write(path: Path, data: bytes | str | Callable[[BinaryIO], None]) -> None:
    """Write ``data`` to ``path`` so that a reader sees the old file or the whole new one.

    ``data`` is bytes, a string (written as UTF-8), or a callable that writes into the
    binary file handle it is given (large outputs, streamed a chunk at a time)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data.encode("utf-8") if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs are ordinary files
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_stability(out_dir: Path, result) -> list[Path]:
    """The closed-loop stage's files of ``result`` (a :class:`~rnpid_verify.pipeline.RunResult`)
    in ``out_dir``: ``basin.csv`` (:func:`rnpid_verify.stability.basin.basin_csv`, under the
    name the map records) when the stage made a basin map. Returns the paths written (none
    when the stage did not run)."""
    from .stability.basin import basin_csv

    stability = result.stability
    if stability is None or stability.basin is None:
        return []
    path = Path(out_dir) / stability.basin.file
    atomic_write(path, basin_csv(stability.basin))
    return [path]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _manifest(root: Path) -> dict:
    """Every file of the run with its size and SHA-256, so that a reader can tell that the
    files of a folder belong together."""
    from . import __version__

    files = []
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.name != MANIFEST:
            h = hashlib.sha256()
            with p.open("rb") as fh:
                for chunk in iter(lambda: fh.read(1 << 20), b""):
                    h.update(chunk)
            files.append({"path": p.relative_to(root).as_posix(), "bytes": p.stat().st_size,
                          "sha256": h.hexdigest()})
    return {"tool": f"rnpid-verify {__version__}", "files": files}
