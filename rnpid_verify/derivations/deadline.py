"""A time limit on SymPy's simplification of user formulas.

``simplify``/``trigsimp`` have no bound on their work, and a formula inside the parser's
limits can still keep them busy for hours. SymPy is pure Python, so a ``SIGALRM`` handler
that raises interrupts it between two bytecodes; :func:`simplification_deadline` arms such a
timer around a block and turns its expiry into a :class:`~rnpid_verify.errors.ConfigError`
naming the key of the formula.

Signals reach only the main thread, so in any other thread the block runs without a limit;
the same holds when another timer (``ITIMER_REAL``) is already running, which then keeps
its own handler and deadline. On leaving the block the previous handler and timer are
restored. ``SIGINT`` is not touched: Ctrl-C still raises :class:`KeyboardInterrupt`.
"""

from __future__ import annotations

import signal
import threading
import time

from ..errors import ConfigError

__all__ = ["SIMPLIFY_SECONDS", "simplification_deadline"]

# Seconds SymPy may spend simplifying one expression built from user formulas (an entry of
# the Christoffel C of M, of a model check's residual). The examples need a tenth of a
# second per entry; the longest entries of a six-joint arm's C a few seconds.
SIMPLIFY_SECONDS = 20.0


# When the alarm lands in code that would swallow the exception, it is raised again this
# much later.
RETRY_SECONDS = 0.01


def _swallows_exceptions(frame) -> bool:
    """Whether ``frame`` (or a caller) is a finalizer or a weakref callback: code that the
    garbage collector runs, where Python reports an exception as "ignored" instead of
    letting it propagate."""
    while frame is not None:
        code = frame.f_code
        if code.co_name == "__del__" or code.co_filename.endswith(("weakref.py",
                                                                     "_weakrefset.py")):
            return True
        frame = frame.f_back
    return False


class _DeadlineExceeded(BaseException):
    """Raised from the alarm handler, with the deadline that expired. A BaseException, so
    that SymPy's own ``except Exception`` clauses do not swallow it and carry on."""


class _Deadline:
    """The context manager of :func:`simplification_deadline`: a one-shot ``ITIMER_REAL``
    whose handler raises :class:`_DeadlineExceeded` once, inside the block only."""

    def __init__(self, path: str, seconds: float):
        self.path, self.seconds = path, seconds
        self._active = False       # the handler may raise
        self._armed = False        # handler and timer are ours and must be put back
        self._old_handler = None
        self._start = 0.0

    def __enter__(self) -> _Deadline:
        if not _can_arm():
            return self
        self._old_handler = signal.signal(signal.SIGALRM, self._on_alarm)
        self._armed = self._active = True
        self._start = time.monotonic()
        signal.setitimer(signal.ITIMER_REAL, self.seconds)
        return self

    def _on_alarm(self, signum, frame) -> None:
        # An alarm that comes as the block ends finds the work done: no raise while
        # cleaning up, which therefore always completes.
        if not (self._active and frame is not None and frame.f_code not in _CLEANUP_CODES):
            return
        if _swallows_exceptions(frame):
            # a finalizer or weakref callback (run by the garbage collector) would print
            # the exception and carry on: try again a moment later, in the work itself
            signal.setitimer(signal.ITIMER_REAL, RETRY_SECONDS)
            return
        self._active = False
        raise _DeadlineExceeded(self)

    def _restore(self) -> None:
        self._active = False
        if not self._armed:
            return
        self._armed = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        # A handler installed from C reads as None; the default is what it was then.
        signal.signal(signal.SIGALRM, self._old_handler
                      if self._old_handler is not None else signal.SIG_DFL)

    def __exit__(self, exc_type, exc, tb) -> bool:
        self._restore()
        if exc_type is _DeadlineExceeded and exc.args and exc.args[0] is self:
            raise ConfigError(
                f"simplifying these formulas took longer than {self.seconds:g} s (stopped "
                f"after {time.monotonic() - self._start:.1f} s); write them in a simpler "
                "form, e.g. without nested powers of sums or terms that cancel only after "
                "long rewriting", self.path) from None
        return False


_CLEANUP_CODES = (_Deadline.__exit__.__code__, _Deadline._restore.__code__)


def _can_arm() -> bool:
    return (hasattr(signal, "setitimer")
            and threading.current_thread() is threading.main_thread()
            and signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0))


def simplification_deadline(path: str, seconds: float | None = None) -> _Deadline:
    """A context manager that runs its block with a time limit and, past it, raises
    ``ConfigError`` naming ``path``.

    Parameters
    ----------
    path : str
        The config key of the formulas the block works on (``arm.M``).
    seconds : float, optional
        The limit; :data:`SIMPLIFY_SECONDS` (read at call time) when omitted.

    Raises
    ------
    ConfigError
        When the block runs longer than the limit.
    """
    return _Deadline(path, SIMPLIFY_SECONDS if seconds is None else seconds)
