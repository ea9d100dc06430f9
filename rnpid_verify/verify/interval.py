"""Vectorised float intervals with outward rounding: the fast rigorous arithmetic of maps.

A map decides Theorem 1's conditions at 10⁴–10⁶ grid points from the certificate's rigorous
constants; ball arithmetic (python-flint) per point would take minutes. :class:`Interval`
holds arrays of end points [lo, hi] and evaluates the formulas of :mod:`rnpid_verify.theorem1`
elementwise. Each operation computes its end points in IEEE double precision with
round-to-nearest, whose result is within half an ulp of the exact one, and then moves each
end point one ulp outwards (``nextafter``), so the interval always contains the exact real
result of the operation on any reals inside the operands. NaN end points mean "unknown":
every comparison with NaN is False, so an unknown value never decides a condition.

Numbers read from a configuration are decimal strings that the certificate reads exactly
(``arb(repr(x))``); :meth:`Interval.config` widens a float by a few ulps so that it holds both
its binary and its decimal value.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from flint import arb

from .rigorous_linalg import float_lower, float_upper

__all__ = ["Interval", "CONFIG_PAD"]

# Relative widening of a configuration number: covers the decimal reading of a float (half
# an ulp away) and the rounding of k·K̂ in a variant configuration (a few ulps).
CONFIG_PAD = 16 * np.finfo(float).eps


def _dn(x):
    return np.nextafter(x, -np.inf)


def _up(x):
    return np.nextafter(x, np.inf)


class Interval:
    """Arrays of intervals [lo, hi] (broadcasting as NumPy does); see the module notes."""

    __slots__ = ("lo", "hi")
    __array_ufunc__ = None  # ndarray ∘ Interval defers to Interval's reflected operators

    def __init__(self, lo, hi=None):
        self.lo = np.asarray(lo, dtype=float)
        self.hi = self.lo if hi is None else np.asarray(hi, dtype=float)

    # -- construction ---------------------------------------------------------------------
    @staticmethod
    def ball(b: arb) -> Interval:
        """The float interval that contains an arb ball."""
        return Interval(float_lower(b), float_upper(b))

    @staticmethod
    def config(x) -> Interval:
        """A configuration number: its float and its decimal reading, plus a few ulps."""
        x = np.asarray(x, dtype=float)
        return Interval(x - np.abs(x) * CONFIG_PAD, x + np.abs(x) * CONFIG_PAD)

    def widen(self) -> Interval:
        """The interval widened by :data:`CONFIG_PAD` on each side (relative)."""
        return Interval(self.lo - np.abs(self.lo) * CONFIG_PAD,
                        self.hi + np.abs(self.hi) * CONFIG_PAD)

    # -- arithmetic -----------------------------------------------------------------------
    def __add__(self, o):
        o = _iv(o)
        return Interval(_dn(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, o):
        o = _iv(o)
        return Interval(_dn(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, o):
        return _iv(o) - self

    def __neg__(self):
        return Interval(-self.hi, -self.lo)

    def __mul__(self, o):
        o = _iv(o)
        if np.all(self.lo >= 0) and np.all(o.lo >= 0):  # the common case: no sign cases
            return Interval(_dn(self.lo * o.lo), _up(self.hi * o.hi))
        with np.errstate(invalid="ignore"):
            p = np.stack(np.broadcast_arrays(self.lo * o.lo, self.lo * o.hi,
                                             self.hi * o.lo, self.hi * o.hi))
        return Interval(_dn(p.min(axis=0)), _up(p.max(axis=0)))

    __rmul__ = __mul__

    def recip(self) -> Interval:
        """1/x; (−inf, inf) where the interval contains 0."""
        ok = (self.lo > 0) | (self.hi < 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = np.where(ok, _dn(1.0 / self.hi), -np.inf)
            hi = np.where(ok, _up(1.0 / self.lo), np.inf)
        return Interval(lo, hi)

    def __truediv__(self, o):
        return self * _iv(o).recip()

    def __rtruediv__(self, o):
        return _iv(o) * self.recip()

    def sq(self) -> Interval:
        """x² (tighter than x·x when the interval contains 0)."""
        a, b = self.lo * self.lo, self.hi * self.hi
        lo = np.where(self.lo >= 0, a, np.where(self.hi <= 0, b, 0.0))
        return Interval(np.maximum(_dn(lo), 0.0), _up(np.maximum(a, b)))

    def sqrt(self) -> Interval:
        """√x of the non-negative part (NaN upper end where the interval is negative)."""
        with np.errstate(invalid="ignore"):
            return Interval(np.maximum(_dn(np.sqrt(np.maximum(self.lo, 0.0))), 0.0),
                            _up(np.sqrt(self.hi)))

    def __abs__(self) -> Interval:
        lo = np.where(self.lo >= 0, self.lo, np.where(self.hi <= 0, -self.hi, 0.0))
        return Interval(lo, np.maximum(np.abs(self.lo), np.abs(self.hi)))

    def __getitem__(self, idx) -> Interval:
        shape = np.broadcast_shapes(self.lo.shape, self.hi.shape)
        return Interval(np.broadcast_to(self.lo, shape)[idx],
                        np.broadcast_to(self.hi, shape)[idx])

    @staticmethod
    def minimum(items: Sequence[Interval]) -> Interval:
        return Interval(np.min(np.stack(np.broadcast_arrays(*[i.lo for i in items])), axis=0),
                        np.min(np.stack(np.broadcast_arrays(*[i.hi for i in items])), axis=0))

    @staticmethod
    def maximum(items: Sequence[Interval]) -> Interval:
        return Interval(np.max(np.stack(np.broadcast_arrays(*[i.lo for i in items])), axis=0),
                        np.max(np.stack(np.broadcast_arrays(*[i.hi for i in items])), axis=0))

    def __repr__(self) -> str:
        return f"Interval({self.lo!r}, {self.hi!r})"


def _iv(x) -> Interval:
    """A point interval of an exactly representable number (or an Interval as it is)."""
    return x if isinstance(x, Interval) else Interval(x)
