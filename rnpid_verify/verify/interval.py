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

Elementary functions (for formulas compiled by
:func:`rnpid_verify.derivations.codegen.to_intervals`)
------------------------------------------------------------------------------------------
* Integer powers (:meth:`Interval.ipow`) are repeated correctly rounded products of
  non-negative end points, each moved one ulp outwards; the product of lower (upper) bounds
  of non-negative numbers is a lower (upper) bound, so the chain stays rigorous. Even powers
  go through ``|x|`` (``[0, max|x|^k]`` when the interval holds 0), odd powers are monotone.
* ``sin``, ``cos`` and ``tan`` are proved from IEEE arithmetic alone, never from libm. At a
  float point x (|x| <= :data:`TRIG_MAX_ARG`), ``k = rint(2x/π)`` is any integer (it only
  keeps the rest small) and ``r = x - k·π/2`` is enclosed in interval arithmetic with π's
  enclosure; sin r and cos r are the Taylor polynomials of degrees 17 and 16 evaluated by
  Horner's scheme in interval arithmetic (coefficients enclosed as exact rationals), plus
  the Lagrange remainder ``|r|^19/19!`` (``|r|^18/18!``), which holds for every real r since
  every derivative of sin and cos is at most 1 in modulus (below 2e-18 for |r| <= π/4 + ε,
  an ulp of the value or less).
  The quadrant ``k mod 4`` (exact for an integer-valued float) maps them to sin x and
  cos x. ``tan`` is their quotient at the end points.
* ``exp``, ``log``, ``atan``, ``tanh``, ``sinh``, ``cosh`` are *not* correctly rounded in
  NumPy, and are not proved here: each end point value ``y`` of NumPy's is widened by
  :data:`LIBM_REL_PAD` ``* |y| +`` :data:`LIBM_ABS_PAD` -- 16 ulps relative (an ulp of a
  normal ``y`` is at most ``eps * |y|``) plus the smallest normal number, eight times the
  tolerance NumPy's own accuracy tests allow its float64 loops (1 ulp, 2 for ``tanh``:
  ``numpy/_core/tests/data/umath-validation-set-*.csv``); glibc's libm documents errors of
  a few ulp at most ("Known Maximum Errors in Math Functions"). The tests check these
  enclosures against python-flint's ``arb``; :data:`PROVED_FUNCTIONS` names the functions
  whose enclosures are proved, and a rigorous certificate uses only those
  (:func:`rnpid_verify.derivations.codegen.to_intervals` with ``proved=True``).
* The range logic is exact: monotone functions take their end points; ``sin``/``cos``
  include ``1`` (``-1``) whenever the interval might contain a maximum (minimum) of the
  function, decided conservatively (the float position ``(x - x_0) / 2 pi`` of an end point
  is off by far less than :data:`TRIG_PHASE_SLACK` periods for ``|x| <=``
  :data:`TRIG_MAX_ARG`, and the test is widened by that slack, so an extremum is never
  missed; a spurious one only adds ``±1`` where the function is within ~1e-17 of it).
  ``tan`` is ``(-inf, inf)`` on an interval that may contain a pole. Beyond
  :data:`TRIG_MAX_ARG` ``sin`` and ``cos`` are ``[-1, 1]`` and ``tan`` is ``(-inf, inf)``.
* Exact constants (:meth:`Interval.rational`, :meth:`Interval.decimal`, :meth:`Interval.pi`)
  are the two floats next to the exact rational value (one float when it is one), found by
  Python's correctly rounded integer division and an exact comparison; π lies between two
  40-digit decimals.

NaN end points propagate: an interval with a NaN end is unknown, whatever function is
applied to it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
from flint import arb

from .rigorous_linalg import float_lower, float_upper

__all__ = [
    "Interval", "CONFIG_PAD", "LIBM_REL_PAD", "LIBM_ABS_PAD", "TRIG_MAX_ARG",
    "TRIG_PHASE_SLACK", "PROVED_FUNCTIONS", "ipow", "sqrt", "sin", "cos", "tan", "exp", "log",
    "atan", "tanh", "sinh", "cosh",
]

# Relative widening of a configuration number: covers the decimal reading of a float (half
# an ulp away) and the rounding of k·K̂ in a variant configuration (a few ulps).
CONFIG_PAD = 16 * np.finfo(float).eps
# Widening of a NumPy elementary function value y: LIBM_REL_PAD * |y| + LIBM_ABS_PAD. 16 ulps
# relative is eight times the tolerance NumPy's own tests allow its float64 loops (2 ulp for
# tanh, 1 for the others); the absolute term (the smallest normal float) covers subnormals.
LIBM_REL_PAD = 16 * np.finfo(float).eps
LIBM_ABS_PAD = np.finfo(float).tiny
# sin/cos/tan of arguments beyond this are not evaluated ([-1, 1], resp. (-inf, inf)): joint
# angles are a few radians, and argument reduction of huge floats is not trusted.
TRIG_MAX_ARG = 2.0**20
# Slack, in periods, of the test "an extremum (pole) may lie in [lo, hi]": the float phase
# (x - x_0) / P (P = 2 pi, or pi for tan's poles) of |x| <= TRIG_MAX_ARG is off by less than
# 2e-10 periods: ulp(2^20)/2 / P from x - x_0, ulp(2^19)/2 from the division and as much
# again from the rounding of P, about 1.5e-10 in all for P = pi.
TRIG_PHASE_SLACK = 2.0**-30
_TWO_PI = 2 * np.pi
# The elementary functions whose enclosures are proved (module notes), by name.
PROVED_FUNCTIONS = frozenset({"sqrt", "sin", "cos", "tan", "Abs"})
# Number of Taylor terms of the proved sin and cos: degrees 17 and 16 (module notes).
_TRIG_TERMS = 9


def _dn(x):
    return np.nextafter(x, -np.inf)


def _up(x):
    return np.nextafter(x, np.inf)


class Interval:
    """Arrays of intervals [lo, hi] (broadcasting as NumPy does); see the module notes."""

    __slots__ = ("lo", "hi", "_trig")
    __array_ufunc__ = None  # ndarray ∘ Interval defers to Interval's reflected operators

    def __init__(self, lo, hi=None):
        self.lo = np.asarray(lo, dtype=float)
        self.hi = self.lo if hi is None else np.asarray(hi, dtype=float)
        self._trig = None  # (sin, cos) once computed: formulas ask for both of one angle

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
        if _is_number(o):
            return self._scaled(float(o.lo))  # a number (most constants of a formula)
        if _is_number(self):
            return o._scaled(float(self.lo))
        a, b, c, d = self.lo, self.hi, o.lo, o.hi
        with np.errstate(invalid="ignore"):
            p1, p2, p3, p4 = a * c, a * d, b * c, b * d
            # np.minimum/maximum propagate NaN (inf * 0): an unknown product stays unknown
            lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
            hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
        return Interval(_dn(lo), _up(hi))

    __rmul__ = __mul__

    def _scaled(self, c: float) -> Interval:
        """[lo, hi] times the exact number c: the ends swap when c < 0 (inf * 0 stays NaN,
        unknown)."""
        with np.errstate(invalid="ignore"):
            if c >= 0:
                return Interval(_dn(self.lo * c), _up(self.hi * c))
            return Interval(_dn(self.hi * c), _up(self.lo * c))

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

    def ipow(self, k: int) -> Interval:
        """x**k for an integer k (see the module notes); ``1 / x**-k`` for k < 0."""
        k = int(k)
        if k < 0:
            p = self.ipow(-k)
            r = p.recip()
            if k % 2:
                return r
            # an even power is >= 0: 1/[0, b] is [1/b, inf] rather than (-inf, inf)
            with np.errstate(divide="ignore", invalid="ignore"):
                edge = (p.lo == 0) & (p.hi > 0)
                return Interval(np.where(edge, _dn(1.0 / p.hi), r.lo),
                                np.where(edge, np.inf, r.hi))
        if k == 0:
            shape = np.broadcast_shapes(self.lo.shape, self.hi.shape)
            one = np.where(np.isnan(self.lo) | np.isnan(self.hi), np.nan, np.ones(shape))
            return Interval(one, one)
        if k == 1:
            return self
        if k == 2:
            return self.sq()
        with np.errstate(over="ignore", invalid="ignore", under="ignore"):
            if k % 2 == 0:
                a = abs(self)
                return Interval(np.maximum(_pow_dn(a.lo, k), 0.0), _pow_up(a.hi, k))
            return Interval(_odd_pow_dn(self.lo, k), -_odd_pow_dn(-self.hi, k))

    def hull(self, o: Interval) -> Interval:
        """The smallest interval that holds both (NaN if either end point is NaN)."""
        o = _iv(o)
        nan = np.isnan(self.lo) | np.isnan(self.hi) | np.isnan(o.lo) | np.isnan(o.hi)
        return Interval(np.where(nan, np.nan, np.minimum(self.lo, o.lo)),
                        np.where(nan, np.nan, np.maximum(self.hi, o.hi)))

    # -- elementary functions (module notes: widened by LIBM_REL_PAD, exact range logic) ---
    def sin(self) -> Interval:
        """sin x: the proved end point values, with ±1 where an extremum may lie inside."""
        return self._sin_cos()[0]

    def cos(self) -> Interval:
        """cos x: the proved end point values, with ±1 where an extremum may lie inside."""
        return self._sin_cos()[1]

    def _sin_cos(self) -> tuple[Interval, Interval]:
        if self._trig is None:
            self._trig = _sin_cos(self)
        return self._trig

    def tan(self) -> Interval:
        """tan x: monotone between poles, sin/cos at the end points; ``(-inf, inf)`` where
        a pole may lie inside."""
        lo, hi = self.lo, self.hi
        with np.errstate(all="ignore"):
            big = (np.abs(lo) > TRIG_MAX_ARG) | (np.abs(hi) > TRIG_MAX_ARG)
            pole = _may_contain(lo, hi, np.pi / 2, np.pi) | big
            t_lo = _tan_point(np.where(big, 0.0, lo))
            t_hi = _tan_point(np.where(big, 0.0, hi))
            out_lo = np.where(pole, -np.inf, t_lo.lo)
            out_hi = np.where(pole, np.inf, t_hi.hi)
        return _nan_where_unknown(self, out_lo, out_hi)

    def exp(self) -> Interval:
        """exp x (increasing; the lower end is kept >= 0)."""
        with np.errstate(all="ignore"):
            ylo, yhi = _widen(np.exp(self.lo), np.exp(self.hi))
        return Interval(np.maximum(ylo, 0.0), yhi)

    def log(self) -> Interval:
        """log x of the positive part: ``-inf`` lower end where the interval reaches 0, NaN
        where it holds no positive number."""
        with np.errstate(all="ignore"):
            ylo, yhi = _widen(np.log(np.maximum(self.lo, 0.0)), np.log(self.hi))
            ylo = np.where(self.lo > 0, ylo, -np.inf)
            none = ~(self.hi > 0)
        return Interval(np.where(none, np.nan, ylo), np.where(none, np.nan, yhi))

    def atan(self) -> Interval:
        """atan x (increasing)."""
        with np.errstate(all="ignore"):
            return Interval(*_widen(np.arctan(self.lo), np.arctan(self.hi)))

    def tanh(self) -> Interval:
        """tanh x (increasing, within [-1, 1])."""
        with np.errstate(all="ignore"):
            ylo, yhi = _widen(np.tanh(self.lo), np.tanh(self.hi))
        return Interval(np.maximum(ylo, -1.0), np.minimum(yhi, 1.0))

    def sinh(self) -> Interval:
        """sinh x (increasing)."""
        with np.errstate(all="ignore"):
            return Interval(*_widen(np.sinh(self.lo), np.sinh(self.hi)))

    def cosh(self) -> Interval:
        """cosh x (even, minimum 1 at 0)."""
        a = abs(self)
        with np.errstate(all="ignore"):
            ylo, yhi = _widen(np.cosh(a.lo), np.cosh(a.hi))
        return Interval(np.maximum(ylo, 1.0), yhi)

    def sqrt_strict(self) -> Interval:
        """√x, NaN (unknown) where the interval reaches below 0: a formula that takes the
        square root of a negative number somewhere in the box is not defined there, so no
        bound is claimed (unlike :meth:`sqrt`, which takes the non-negative part)."""
        r = self.sqrt()
        neg = ~(self.lo >= 0)
        return Interval(np.where(neg, np.nan, r.lo), np.where(neg, np.nan, r.hi))

    # -- exact constants ------------------------------------------------------------------
    @staticmethod
    def rational(p: int, q: int = 1) -> Interval:
        """The float hull of the exact rational p/q (a point where p/q is a float)."""
        return _rational(int(p), int(q))

    @staticmethod
    def decimal(s: str) -> Interval:
        """The float hull of the exact value of a decimal string such as ``"0.1"``."""
        return _decimal(str(s))

    @staticmethod
    def pi() -> Interval:
        """The float hull of π (two adjacent floats)."""
        return _PI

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


def _is_number(x: Interval) -> bool:
    """Whether ``x`` is one finite float (a point interval of shape ())."""
    return (x.lo.ndim == 0 and x.hi.ndim == 0 and bool(x.lo == x.hi)
            and math.isfinite(float(x.lo)))


def _iv(x) -> Interval:
    """A point interval of an exactly representable number (or an Interval as it is); a
    Python integer too large for a float becomes the hull of its exact value."""
    if isinstance(x, Interval):
        return x
    if isinstance(x, int) and abs(x) > 2**53:
        return _rational(x, 1)
    return Interval(x)


def _hull_of_fraction(x: Fraction) -> tuple[float, float]:
    """The two floats nearest a rational number on either side (one float if it is one).
    ``float(Fraction)`` divides integers, which Python rounds correctly; the exact
    comparison then says on which side of ``x`` the float lies."""
    try:
        f = float(x)
    except OverflowError:
        big = float(np.finfo(float).max)
        return (big, math.inf) if x > 0 else (-math.inf, -big)
    if math.isinf(f):  # pragma: no cover - float() raises instead on CPython
        return (float(np.finfo(float).max), f) if f > 0 else (f, -float(np.finfo(float).max))
    exact = Fraction(f)
    if exact == x:
        return f, f
    return (f, math.nextafter(f, math.inf)) if exact < x else (math.nextafter(f, -math.inf), f)


def _from_fractions(lo: Fraction, hi: Fraction) -> Interval:
    a, _ = _hull_of_fraction(lo)
    _, b = _hull_of_fraction(hi)
    iv = Interval(a, b)
    iv.lo.setflags(write=False)
    iv.hi.setflags(write=False)
    return iv


@functools.lru_cache(maxsize=4096)
def _rational(p: int, q: int) -> Interval:
    if q == 0:
        raise ZeroDivisionError(f"Interval.rational: {p}/0")
    x = Fraction(p, q)
    return _from_fractions(x, x)


@functools.lru_cache(maxsize=4096)
def _decimal(s: str) -> Interval:
    x = Fraction(s)  # exact: a decimal string is a rational number
    return _from_fractions(x, x)


# pi = 3.14159265358979323846264338327950288419716... lies strictly between these two.
_PI = _from_fractions(Fraction("3.141592653589793238462643383279502884197"),
                      Fraction("3.141592653589793238462643383279502884198"))
# The largest float an exact value can have when NumPy's result of it overflowed to inf:
# a relative error below LIBM_REL_PAD maps every smaller value to a finite float.
_OVERFLOW_EDGE = float(np.finfo(float).max) * (1 - LIBM_REL_PAD)


def _pow_dn(x: np.ndarray, k: int) -> np.ndarray:
    """A lower bound of x**k for x >= 0 (k >= 1): square and multiply, each product rounded
    down (a product of lower bounds of non-negative numbers is a lower bound)."""
    result, base = None, x
    while k:
        if k & 1:
            result = base if result is None else np.maximum(_dn(result * base), 0.0)
        k >>= 1
        if k:
            base = np.maximum(_dn(base * base), 0.0)
    return result


def _pow_up(x: np.ndarray, k: int) -> np.ndarray:
    """An upper bound of x**k for x >= 0 (k >= 1), as :func:`_pow_dn` rounding up."""
    result, base = None, x
    while k:
        if k & 1:
            result = base if result is None else _up(result * base)
        k >>= 1
        if k:
            base = _up(base * base)
    return result


def _odd_pow_dn(x: np.ndarray, k: int) -> np.ndarray:
    """A lower bound of x**k for odd k and any sign of x."""
    neg = x < 0
    ax = np.abs(x)
    return np.where(neg, -_pow_up(ax, k), _pow_dn(ax, k))


def _widen(ylo: np.ndarray, yhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Order two values of a monotone function and widen them by the libm margin."""
    a, b = np.minimum(ylo, yhi), np.maximum(ylo, yhi)
    nan = np.isnan(ylo) | np.isnan(yhi)
    with np.errstate(invalid="ignore", over="ignore"):
        wa = _dn(a - (LIBM_REL_PAD * np.abs(a) + LIBM_ABS_PAD))
        wb = _up(b + (LIBM_REL_PAD * np.abs(b) + LIBM_ABS_PAD))
    # An overflowed value (±inf) means an exact value beyond ±_OVERFLOW_EDGE: within the
    # error model a smaller one would have come out finite. -inf below and +inf above stay.
    wa = np.where(a == np.inf, _OVERFLOW_EDGE, np.where(a == -np.inf, -np.inf, wa))
    wb = np.where(b == -np.inf, -_OVERFLOW_EDGE, np.where(b == np.inf, np.inf, wb))
    return np.where(nan, np.nan, wa), np.where(nan, np.nan, wb)


def _may_contain(lo: np.ndarray, hi: np.ndarray, x0: float, period: float) -> np.ndarray:
    """Whether ``[lo, hi]`` may contain a point ``x0 + k * period`` (k integer); never False
    when it does, for ``|lo|, |hi| <= TRIG_MAX_ARG`` (module notes)."""
    u_lo = (lo - x0) / period
    u_hi = (hi - x0) / period
    return np.floor(u_hi + TRIG_PHASE_SLACK) >= np.ceil(u_lo - TRIG_PHASE_SLACK)


def _nan_where_unknown(x: Interval, lo: np.ndarray, hi: np.ndarray) -> Interval:
    nan = np.isnan(x.lo) | np.isnan(x.hi)
    return Interval(np.where(nan, np.nan, lo), np.where(nan, np.nan, hi))


def _taylor_rest(m: np.ndarray, p: int) -> np.ndarray:
    """``E >= m^p / p!``: the Lagrange remainder of sin or cos after the term of degree
    p - 1, for any ``|r| <= m`` (every derivative is at most 1 in modulus)."""
    return _up(_pow_up(m, p) * _rational(1, math.factorial(p)).hi)


def _trig_terms(first: int) -> tuple[np.ndarray, np.ndarray]:
    """End points, shape (terms, 1), of ``(-1)^i / (2i + first)!``."""
    c = [_rational((-1) ** i, math.factorial(2 * i + first)) for i in range(_TRIG_TERMS)]
    return (np.array([[float(x.lo)] for x in c]), np.array([[float(x.hi)] for x in c]))


# Rows: sin r / r and cos r as polynomials in t = r^2 (coefficients of sin, then of cos).
_SIN_LO, _SIN_HI = _trig_terms(1)
_COS_LO, _COS_HI = _trig_terms(0)
_TERMS_LO = np.stack([_SIN_LO, _COS_LO])          # (2, terms, 1)
_TERMS_HI = np.stack([_SIN_HI, _COS_HI])
_HALF_PI_LO, _HALF_PI_HI = float(_PI.lo) * 0.5, float(_PI.hi) * 0.5  # halving is exact
_TWO_OVER_PI = 2 / np.pi


def _sin_cos_point(x: np.ndarray) -> tuple[Interval, Interval]:
    """Proved enclosures of sin x and cos x at float points ``|x| <=`` :data:`TRIG_MAX_ARG`
    (module notes): IEEE arithmetic only, no libm. Both polynomials run in one Horner loop
    over stacked arrays; each product and sum is rounded outwards."""
    shape = np.shape(x)
    x = np.asarray(x, dtype=float).reshape(-1)
    with np.errstate(all="ignore"):
        k = np.rint(x * _TWO_OVER_PI)
        # k·π/2 for an integer-valued k: the ends of π/2 matched to k's sign
        neg = k < 0
        p_lo = _dn(k * np.where(neg, _HALF_PI_HI, _HALF_PI_LO))
        p_hi = _up(k * np.where(neg, _HALF_PI_LO, _HALF_PI_HI))
        r_lo, r_hi = _dn(x - p_hi), _up(x - p_lo)
        m = np.maximum(np.abs(r_lo), np.abs(r_hi))
        straddles = (r_lo < 0) & (r_hi > 0)
        t_lo = np.where(straddles, 0.0, np.maximum(_dn(np.minimum(r_lo * r_lo, r_hi * r_hi)),
                                                   0.0))
        t_hi = _up(m * m)
        # Horner in t >= 0 for both rows: [a] * [t] has ends min(a_lo t) and max(a_hi t).
        a_lo, a_hi = _TERMS_LO[:, -1], _TERMS_HI[:, -1]
        for i in range(_TRIG_TERMS - 2, -1, -1):
            lo = _dn(np.minimum(a_lo * t_lo, a_lo * t_hi))
            hi = _up(np.maximum(a_hi * t_lo, a_hi * t_hi))
            a_lo, a_hi = _dn(lo + _TERMS_LO[:, i]), _up(hi + _TERMS_HI[:, i])
        # sin r = r · (first row) + rest; cos r = second row + rest
        q_lo, q_hi = a_lo[0], a_hi[0]
        prods = np.stack([r_lo * q_lo, r_lo * q_hi, r_hi * q_lo, r_hi * q_hi])
        e_s = _taylor_rest(m, 2 * _TRIG_TERMS + 1)
        e_c = _taylor_rest(m, 2 * _TRIG_TERMS)
        s = Interval(_dn(_dn(prods.min(axis=0)) - e_s), _up(_up(prods.max(axis=0)) + e_s))
        c = Interval(_dn(a_lo[1] - e_c), _up(a_hi[1] + e_c))
        quadrant = np.mod(k, 4)
    # sin(r + kπ/2) is sin r, cos r, -sin r, -cos r for k = 0, 1, 2, 3 (mod 4); cos is
    # cos r, -sin r, -cos r, sin r.
    odd = (quadrant == 1) | (quadrant == 3)
    sin_neg = quadrant >= 2
    cos_neg = (quadrant == 1) | (quadrant == 2)
    a = Interval(np.where(odd, c.lo, s.lo), np.where(odd, c.hi, s.hi))  # ±sin x
    b = Interval(np.where(odd, s.lo, c.lo), np.where(odd, s.hi, c.hi))  # ±cos x
    sin_x = Interval(np.where(sin_neg, -a.hi, a.lo), np.where(sin_neg, -a.lo, a.hi))
    cos_x = Interval(np.where(cos_neg, -b.hi, b.lo), np.where(cos_neg, -b.lo, b.hi))
    return _clip_unit(sin_x, shape), _clip_unit(cos_x, shape)


def _clip_unit(y: Interval, shape: tuple[int, ...]) -> Interval:
    return Interval(np.maximum(y.lo, -1.0).reshape(shape),
                    np.minimum(y.hi, 1.0).reshape(shape))


def _tan_point(x: np.ndarray) -> Interval:
    """A proved enclosure of tan x at float points (``(-inf, inf)`` where cos x may be 0)."""
    s, c = _sin_cos_point(x)
    return s / c


def _sin_cos(x: Interval) -> tuple[Interval, Interval]:
    """sin and cos of ``x``: the hull of the proved end point values (each function is
    monotone between its extrema), with 1 (-1) where a maximum (minimum) may lie in the
    interval (sin: maxima at π/2 + 2πk, minima at -π/2 + 2πk; cos: at 0 and π), and
    ``[-1, 1]`` beyond :data:`TRIG_MAX_ARG`."""
    lo, hi = x.lo, x.hi
    with np.errstate(all="ignore"):
        big = (np.abs(lo) > TRIG_MAX_ARG) | (np.abs(hi) > TRIG_MAX_ARG)
        lo_c = np.where(big, 0.0, lo)
        if hi is lo:  # point intervals: one evaluation
            hi_c = lo_c
            ends = _sin_cos_point(lo_c)
            at_lo = at_hi = ends
        else:
            hi_c = np.where(big, 0.0, hi)
            s, c = _sin_cos_point(np.stack(np.broadcast_arrays(lo_c, hi_c)))
            at_lo, at_hi = (s[0], c[0]), (s[1], c[1])
        out = []
        for which, (x_max, x_min) in enumerate(((np.pi / 2, -np.pi / 2), (0.0, np.pi))):
            has_max = _may_contain(lo_c, hi_c, x_max, _TWO_PI) | big
            has_min = _may_contain(lo_c, hi_c, x_min, _TWO_PI) | big
            y_lo, y_hi = at_lo[which], at_hi[which]
            out.append(_nan_where_unknown(
                x, np.where(has_min, -1.0, np.minimum(y_lo.lo, y_hi.lo)),
                np.where(has_max, 1.0, np.maximum(y_lo.hi, y_hi.hi))))
    return out[0], out[1]


def ipow(x: Interval, k: int) -> Interval:
    """``x**k`` for an integer ``k`` (:meth:`Interval.ipow`)."""
    return _iv(x).ipow(k)


def sqrt(x: Interval) -> Interval:
    """√x, NaN where the interval reaches below 0 (:meth:`Interval.sqrt_strict`)."""
    return _iv(x).sqrt_strict()


def sin(x: Interval) -> Interval:
    """:meth:`Interval.sin`."""
    return _iv(x).sin()


def cos(x: Interval) -> Interval:
    """:meth:`Interval.cos`."""
    return _iv(x).cos()


def tan(x: Interval) -> Interval:
    """:meth:`Interval.tan`."""
    return _iv(x).tan()


def exp(x: Interval) -> Interval:
    """:meth:`Interval.exp`."""
    return _iv(x).exp()


def log(x: Interval) -> Interval:
    """:meth:`Interval.log`."""
    return _iv(x).log()


def atan(x: Interval) -> Interval:
    """:meth:`Interval.atan`."""
    return _iv(x).atan()


def tanh(x: Interval) -> Interval:
    """:meth:`Interval.tanh`."""
    return _iv(x).tanh()


def sinh(x: Interval) -> Interval:
    """:meth:`Interval.sinh`."""
    return _iv(x).sinh()


def cosh(x: Interval) -> Interval:
    """:meth:`Interval.cosh`."""
    return _iv(x).cosh()
