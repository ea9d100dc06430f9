"""Where work is kept across runs: ``$RNPID_CACHE_DIR``, else
``$XDG_CACHE_HOME/rnpid-verify/compiled`` (``~/.cache/...``). Everything in it is named by
the SHA-256 of what produced it and may be deleted at any time: the simulations' C
libraries (:mod:`rnpid_verify.sim.compiled`), the Python source of compiled formulas
(``formulas/``, :mod:`rnpid_verify.derivations.codegen`), the directions proved
invariant (``invariance/``, :mod:`rnpid_verify.verify.invariance`), the audit's
identities of the proof's algebra for generic n × n matrices (``identities/``,
:mod:`rnpid_verify.audit.symbolic`), the simplified M(q), g(q), C(q, q̇) of planar
arms (``dynamics/``, :mod:`rnpid_verify.derivations.mechanics`), and the bound quantities
of Theorem 1 with the exact derivatives of what the certificate bounds (``symbolic/``,
:mod:`rnpid_verify.derivations.quantities` and :mod:`~rnpid_verify.derivations.calculus`).

A text entry holds the SHA-256 of its text on its first line, so a damaged file (or one
changed without its checksum) is not used: it is computed again and rewritten. The folder
is trusted as the compiled libraries in it are: the checksum catches accidents, not intent.
``RNPID_FORMULA_CACHE=0`` turns the text entries off: every process then compiles and
proves for itself.

The folder is bounded: the first time a process adds an entry it removes the entries used
longest ago (each use touches its file) until the folder holds at most
``$RNPID_CACHE_MAX_MB`` megabytes (default :data:`DEFAULT_CAP_MB`). One run adds a few
megabytes at most, so the folder exceeds the cap by no more than that; an entry removed
while in use is harmless (a loaded library stays mapped; a formula is compiled again).
"""

from __future__ import annotations

import base64
import functools
import hashlib
import os
import pickle
import re
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

__all__ = ["cache_directory", "CachedText", "cached_value", "code_version", "touch", "trim",
           "entries", "added", "cap_bytes", "DEFAULT_CAP_MB", "KINDS"]

T = TypeVar("T")

# The cache folder's default size bound [MB] (``$RNPID_CACHE_MAX_MB`` overrides it).
DEFAULT_CAP_MB = 512


def cache_directory() -> Path:
    """The cache folder (made by its users on first use)."""
    root = os.environ.get("RNPID_CACHE_DIR")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "rnpid-verify" / "compiled"


@functools.lru_cache(maxsize=8)
def code_version(module_file: str) -> bytes:
    """What a text computed by ``module_file`` depends on besides its inputs: that module's
    code and SymPy's version (both part of every key)."""
    import sympy

    return hashlib.sha256(Path(module_file).read_bytes() + sympy.__version__.encode()).digest()


def cap_bytes() -> int:
    """The folder's size bound: ``$RNPID_CACHE_MAX_MB`` megabytes, else the default."""
    try:
        mb = float(os.environ.get("RNPID_CACHE_MAX_MB", DEFAULT_CAP_MB))
    except ValueError:
        mb = DEFAULT_CAP_MB
    return int(max(mb, 0.0) * 1e6)


def touch(path: Path) -> None:
    """Mark an entry as just used (its modification time: the trimming's order)."""
    try:
        os.utime(path)
    except OSError:
        pass


# What this package keeps in the folder, and nothing else is ever removed: a name followed
# by the 40 hex digits of its key, a library at the top or a text in a kind's sub-folder
# (``$RNPID_CACHE_DIR`` may point at a folder that holds other files too).
_ENTRY = re.compile(r"^[\w.]+-[0-9a-f]{40}\.(so|txt)$")
KINDS = ("formulas", "invariance", "identities", "dynamics", "symbolic")


def entries(folder: Path) -> list[Path]:
    """The cache entries in ``folder``: its libraries and the texts of :data:`KINDS`."""
    out = []
    for sub in (folder, *(folder / k for k in KINDS)):
        try:
            out += [p for p in sub.iterdir() if _ENTRY.match(p.name) and p.is_file()]
        except OSError:
            continue
    return out


def trim(folder: Path, cap: int) -> list[Path]:
    """Remove the cache entries of ``folder`` (:func:`entries`) used longest ago until the
    rest take at most ``cap`` bytes; returns what was removed. Entries that vanish or
    cannot be removed meanwhile (another process, a read-only disk) are skipped."""
    found = []
    for path in entries(folder):
        try:
            st = path.stat()
        except OSError:
            continue
        found.append((st.st_mtime, st.st_size, path))
    total = sum(size for _, size, _ in found)
    removed = []
    for _, size, path in sorted(found, key=lambda e: (e[0], str(e[2]))):
        if total <= cap:
            break
        try:
            path.unlink()
        except OSError:
            continue
        total -= size
        removed.append(path)
    return removed


@functools.lru_cache(maxsize=1)
def _trimmed_once(folder: str) -> None:
    trim(Path(folder), cap_bytes())


def added() -> None:
    """Called after adding an entry: the first call of a process bounds the folder."""
    _trimmed_once(str(cache_directory()))


class CachedText:
    """One text in ``cache_directory()/kind``, named by the SHA-256 of ``parts``."""

    def __init__(self, path: Path):
        self.path = path

    @classmethod
    def of(cls, kind: str, name: str, *parts: bytes) -> CachedText | None:
        """The entry for ``parts`` (None when text entries are off)."""
        if os.environ.get("RNPID_FORMULA_CACHE", "1") == "0":
            return None
        digest = hashlib.sha256(b"\0".join(parts)).hexdigest()[:40]
        return cls(cache_directory() / kind / f"{name}-{digest}.txt")

    def load(self) -> str | None:
        """The text, or None when there is none (or it is damaged: then it is removed)."""
        try:
            stored = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            return None
        check, _, text = stored.partition("\n")
        if check == _check_line(text):
            touch(self.path)
            return text
        self.path.unlink(missing_ok=True)
        return None

    def save(self, text: str) -> None:
        """Keep ``text`` (atomically: readers see no file or the whole one); a read-only or
        full disk keeps nothing."""
        staged = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            staged.write_text(_check_line(text) + "\n" + text, encoding="utf-8")
            os.replace(staged, self.path)
        except OSError:
            staged.unlink(missing_ok=True)
            return
        added()


def cached_value(kind: str, name: str, module_file: str, key: object,
                 compute: Callable[[], T]) -> T:
    """``compute()``, kept in ``kind/`` for later runs under the SHA-256 of ``key`` (pickled),
    ``module_file``'s code and SymPy's version; the value is stored pickled (the folder is
    trusted, as above). A key that does not pickle, or an entry that does not unpickle, is
    computed here."""
    try:
        blob = pickle.dumps(key, protocol=5)
    except Exception:  # noqa: BLE001 - nothing to name it by: computed each time
        return compute()
    entry = CachedText.of(kind, name, code_version(module_file), blob)
    text = entry.load() if entry else None
    if text is not None:
        try:
            return pickle.loads(base64.b64decode(text))
        except Exception:  # noqa: BLE001 - damaged beyond its checksum: computed again
            pass
    value = compute()
    if entry:
        entry.save(base64.b64encode(pickle.dumps(value, protocol=5)).decode("ascii"))
    return value


def _check_line(text: str) -> str:
    return "# sha256 " + hashlib.sha256(text.encode("utf-8")).hexdigest()
