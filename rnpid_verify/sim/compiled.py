"""CasADi functions compiled to machine code, once per function and machine.

CasADi generates the C code of a function (``CodeGenerator``); the system C compiler turns it
into a shared library in a subprocess, and ``casadi.external`` loads it. Two reasons not to
use CasADi's own JIT: its shell compiler runs through ``system()``, which ignores SIGINT while
the compiler runs, so a Ctrl-C during a compile was lost; and it compiles again in every
process. Here the compiler is a ``subprocess`` that Ctrl-C stops, and the library is cached
on disk under the SHA-256 of the generated code and the compiler command, so a closed loop
built again (a retry, another process, the next run) loads it in milliseconds. A cached
library is only ever the output of exactly that code and command, written atomically.

The cache lives in :func:`~rnpid_verify.user_cache.cache_directory`; where it cannot be
written, libraries go to a temporary folder.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from ..user_cache import added, cache_directory, touch

__all__ = ["compile_function", "compiler_available", "cache_directory", "FLAGS"]

FLAGS = ("-O2", "-shared", "-fPIC")
COMPILE_TIMEOUT = 600.0  # seconds: a pathological expression must not hang a run


@functools.lru_cache(maxsize=1)
def _compiler() -> str | None:
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


@functools.lru_cache(maxsize=1)
def compiler_available() -> bool:
    """True when a C compiler turns a small function into a library that loads and works."""
    if _compiler() is None:
        return False
    x = ca.SX.sym("x")
    try:
        f = compile_function(ca.Function("rnpid_compile_probe", [x], [2 * x]))
        return float(f(1.0)) == 2.0
    except (OSError, RuntimeError, subprocess.SubprocessError):
        return False


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, delete=True)
        probe.close()
        return True
    except OSError:
        return False


def compile_function(fn: ca.Function) -> ca.Function:
    """``fn`` as a compiled ``casadi.external`` (same inputs and outputs).

    Raises ``RuntimeError`` when no compiler is found or compilation fails;
    ``KeyboardInterrupt`` stops the compiler at once.
    """
    cc = _compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (cc, gcc or clang)")
    name = fn.name()
    with tempfile.TemporaryDirectory(prefix="rnpid-cg-") as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(fn)
        source = Path(cg.generate(tmp + os.sep))
        code = source.read_bytes()
        key = hashlib.sha256(code + "\0".join((cc, *FLAGS)).encode()).hexdigest()[:40]
        cache = cache_directory()
        if not _writable(cache):
            cache = Path(tempfile.gettempdir())
        library = cache / f"{name}-{key}.so"
        if library.is_file():
            try:
                found = ca.external(name, str(library))
                touch(library)
                return found
            except RuntimeError:  # a damaged file (e.g. a full disk): build it again
                library.unlink(missing_ok=True)
        built = Path(tmp) / f"{name}.so"
        done = subprocess.run([cc, *FLAGS, "-o", str(built), str(source), "-lm"],
                              capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
        if done.returncode != 0:
            raise RuntimeError(f"compiling {name} failed: {done.stderr.strip()[-500:]}")
        staged = library.with_name(f".{library.name}.{os.getpid()}.tmp")
        shutil.copyfile(built, staged)
        os.replace(staged, library)  # readers see no library or the whole one
    if library.parent == cache_directory():
        added()
    return ca.external(name, str(library))
