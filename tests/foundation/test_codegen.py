"""Compiled functions recorded in one process and adopted in another (codegen.recorded,
codegen.adopt): the adopted function is the one compiled, value for value, in every back
end."""

from __future__ import annotations

import pickle

import numpy as np
import sympy as sp
from flint import arb

from rnpid_verify.derivations import codegen
from rnpid_verify.verify.interval import Interval

x, y = sp.symbols("x y", real=True)
# rationals (exact in arb), a half power, a trigonometric function, an integer power and a
# common subexpression: each printed by its own rule
EXPRS = [sp.Rational(1, 3) * sp.sin(x + y) ** 2 + sp.sqrt(1 + x**2),
         (x + y) ** 3 / (2 + sp.cos(x + y)), sp.pi * y]


def _recorded(build):
    """Compile through ``build`` while recording, then forget the compiled functions (as a
    parent that never compiled them) and adopt them from their pickled record."""
    with codegen.recorded() as entries:
        built = build()
    assert entries, "nothing was compiled"
    for key, _ in entries:
        codegen._CACHE.pop(key)
    codegen.adopt(pickle.loads(pickle.dumps(entries)))
    assert all(key in codegen._CACHE for key, _ in entries)
    return built, build()


def test_adopted_functions_equal_the_compiled_ones_in_every_back_end():
    e = EXPRS
    pts = (np.array([0.3, -1.2, 2.5]), np.array([0.7, 0.1, -0.4]))
    a, b = _recorded(lambda: codegen.to_numpy((x, y), e))
    assert np.array_equal(a(*pts), b(*pts))
    a, b = _recorded(lambda: codegen.to_arb((x, y), e))
    balls = (arb("0.3", "1e-3"), arb("-1.2"))
    assert all(u.mid() == v.mid() and u.rad() == v.rad()
               for u, v in zip(a(*balls), b(*balls)))
    a, b = _recorded(lambda: codegen.to_intervals((x, y), e, proved=True))
    boxes = (Interval(np.array([0.1, 1.0]), np.array([0.2, 1.5])), Interval(np.array([-1.0, 0.0])))
    for u, v in zip(a(*boxes), b(*boxes)):
        assert np.array_equal(u.lo, v.lo) and np.array_equal(u.hi, v.hi)
    a, b = _recorded(lambda: codegen.casadi_function("f", [(x, y)], sp.Matrix(e)))
    assert np.array_equal(np.asarray(a([0.3, 0.7])), np.asarray(b([0.3, 0.7])))


def test_nothing_is_recorded_outside_a_recording_and_a_known_function_is_not_recompiled():
    z = sp.Symbol("z_recording_test", real=True)
    codegen.to_numpy((z,), [z**2 + 1])
    with codegen.recorded() as entries:
        codegen.to_numpy((z,), [z**2 + 1])  # compiled already: from the cache
    assert entries == []
