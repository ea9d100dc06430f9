"""Where work is kept across runs: ``$RNPID_CACHE_DIR``, else
``$XDG_CACHE_HOME/rnpid-verify/compiled`` (``~/.cache/...``). Everything in it is named by
the SHA-256 of what produced it and may be deleted at any time: the simulations' C
libraries (:mod:`rnpid_verify.sim.compiled`), the Python source of compiled formulas
(``formulas/``, :mod:`rnpid_verify.derivations.codegen`) and the directions proved
invariant (``invariance/``, :mod:`rnpid_verify.verify.invariance`).

A text entry holds the SHA-256 of its text on its first line, so a damaged file (or one
changed without its checksum) is not used: it is computed again and rewritten. The folder
is trusted as the compiled libraries in it are: the checksum catches accidents, not intent.
``RNPID_FORMULA_CACHE=0`` turns the text entries off: every process then compiles and
proves for itself.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

__all__ = ["cache_directory", "CachedText", "code_version"]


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


def _check_line(text: str) -> str:
    return "# sha256 " + hashlib.sha256(text.encode("utf-8")).hexdigest()
