"""The outward-rounded float intervals the maps decide with (rnpid_verify.verify.interval):
every operation encloses the exact real result (checked with exact fractions)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from flint import arb
from hypothesis import given
from hypothesis import strategies as st

from rnpid_verify import theorem1 as t1
from rnpid_verify.verify.interval import CONFIG_PAD, Interval

finite = st.floats(min_value=-1e150, max_value=1e150, allow_nan=False, allow_infinity=False)


def _contains(iv: Interval, exact: Fraction) -> bool:
    """NaN end points mean "unknown" (every test on them is False): vacuously fine."""
    lo, hi = float(iv.lo), float(iv.hi)
    if math.isnan(lo) or math.isnan(hi):
        return True
    return (lo == -math.inf or Fraction(lo) <= exact) and (hi == math.inf or exact <= Fraction(hi))


@given(a=finite, b=finite)
def test_interval_operations_enclose_the_exact_result(a, b):
    with np.errstate(all="ignore"):  # overflow to inf and 0·inf = NaN are allowed outcomes
        A, B = Interval(a), Interval(b)
        fa, fb = Fraction(a), Fraction(b)
        assert _contains(A + B, fa + fb)
        assert _contains(A - B, fa - fb)
        assert _contains(A * B, fa * fb)
        assert _contains(A.sq(), fa * fa)
        if b != 0:
            assert _contains(A / B, fa / fb)
        if a >= 0:
            r = A.sqrt()
            assert Fraction(float(r.lo)) ** 2 <= fa <= Fraction(float(r.hi)) ** 2


@given(lo=finite, w=st.floats(0, 1e10), x=finite, y=st.floats(0, 1))
def test_interval_products_enclose_every_member(lo, w, x, y):
    with np.errstate(all="ignore"):
        iv = Interval(lo, lo + w)
        member = Fraction(lo) + Fraction(y) * (Fraction(float(iv.hi)) - Fraction(lo))
        assert _contains(iv * Interval(x), member * Fraction(x))
        assert _contains(abs(iv), abs(member))


@given(lo=finite, w=st.floats(0, 1e10), x=finite, y=st.floats(0, 1))
def test_a_number_times_an_interval_array_encloses_every_product(lo, w, x, y):
    """A point of shape () takes the two-product path; either side, any sign."""
    with np.errstate(all="ignore"):
        iv = Interval(np.array([lo, -lo]), np.array([lo + w, -lo + w]))
        for k in range(2):
            member = (Fraction(float(iv.lo[k])) + Fraction(y)
                      * (Fraction(float(iv.hi[k])) - Fraction(float(iv.lo[k]))))
            for prod in (Interval(x) * iv, iv * Interval(x)):
                p = Interval(prod.lo[k], prod.hi[k])
                if np.isfinite(p.lo) and np.isfinite(p.hi):
                    assert _contains(p, member * Fraction(x))


def test_an_infinite_end_times_zero_is_unknown():
    """-inf · 0 is NaN (an interval with a NaN end is unknown); a finite one is [0, 0]
    rounded outwards."""
    p = Interval(np.array([-np.inf, 1.0]), np.array([1.0, 2.0])) * Interval(0.0)
    assert np.isnan(p.lo[0])
    assert -5e-324 <= p.lo[1] <= 0.0 <= p.hi[1] <= 5e-324


def test_a_naive_float_bound_is_wrong_where_the_interval_is_right():
    # 0.1 + 0.2 rounds to 0.30000000000000004 > 3/10, 1 − 0.9 to 0.09999999999999998 < 1/10:
    # float arithmetic lands on one side of the exact value; the interval holds it.
    exact = Fraction(1, 10) + Fraction(2, 10)
    s = Interval.config(0.1) + Interval.config(0.2)
    assert Fraction(0.1 + 0.2) != exact
    assert Fraction(float(s.lo)) <= exact <= Fraction(float(s.hi))


def test_config_numbers_hold_their_decimal_value():
    for x in (0.1, 0.7, 2.3, 1e-7, 123.456):
        iv = Interval.config(x)
        dec = Fraction(repr(x))
        assert Fraction(float(iv.lo)) <= dec <= Fraction(float(iv.hi))
        assert float(iv.hi - iv.lo) <= 4 * CONFIG_PAD * x


def test_ball_interval_contains_the_ball():
    b = arb(1) / 3
    iv = Interval.ball(b)
    assert float(iv.lo) <= float(b.mid()) <= float(iv.hi)
    assert arb(float(iv.lo)) <= b.lower() and arb(float(iv.hi)) >= b.upper()


@given(kv=st.floats(1, 1e3), kp=st.floats(1, 1e3), alpha=st.floats(1e-3, 10),
       eta=st.floats(0, 10), mu=st.floats(0, 100), c=st.floats(0, 100))
def test_theorem1_margin_in_intervals_encloses_the_ball_value(kv, kp, alpha, eta, mu, c):
    """The same theorem1 formula over Interval and over arb: the ball lies in the interval."""
    iv = t1.r42_axis_margin(*(Interval(x) for x in (kv, kp, alpha, eta, mu, c)))
    ba = t1.r42_axis_margin(*(arb(x) for x in (kv, kp, alpha, eta, mu, c)))
    assert float(iv.lo) <= float(ba.mid()) <= float(iv.hi)
