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


# --- the cache on disk ---------------------------------------------------------------------
_PRELUDE = '''
import json, sys
import sympy as sp
from flint import arb
from rnpid_verify.derivations import codegen
from rnpid_verify.verify import invariance

calls = []
real = sp.lambdify
sp.lambdify = lambda *a, **kw: calls.append("lambdify") or real(*a, **kw)
proofs = []
real_proof = invariance.spectrally_invariant_direction
invariance.spectrally_invariant_direction = lambda *a: proofs.append(1) or real_proof(*a)
x, y = sp.symbols("x y", real=True)
f = codegen.to_arb((x, y), [sp.Rational(1, 3) * sp.sin(x + y) ** 2 + sp.sqrt(1 + x**2)])
value = f(arb("0.3", "1e-3"), arb("-1.2"))[0]
R = sp.Matrix([[sp.cos(x), -sp.sin(x)], [sp.sin(x), sp.cos(x)]])
S = (R * sp.diag(2 + sp.cos(x - y), 1) * R.T).applyfunc(sp.expand)
red = invariance.reduction_of(S, (x, y))
print(json.dumps({"calls": len(calls), "proofs": len(proofs), "value": value.str(30),
                  "direction": red.direction, "spectral": red.spectral}))
'''


def _fresh_process(cache, **env) -> dict:
    import json
    import os
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _PRELUDE], capture_output=True, text=True,
                         timeout=120, check=True,
                         env={**os.environ, "RNPID_CACHE_DIR": str(cache), **env})
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_later_process_finds_the_formulas_and_proofs_of_an_earlier_one(tmp_path):
    """The first process compiles and proves, the second finds both on disk (no lambdify,
    no invariance algebra) and computes the same ball and the same direction."""
    first = _fresh_process(tmp_path)
    assert first["calls"] > 0 and first["proofs"] == 1
    assert any((tmp_path / "formulas").iterdir()) and any((tmp_path / "invariance").iterdir())
    second = _fresh_process(tmp_path)
    assert second["calls"] == 0 and second["proofs"] == 0
    assert second == {**first, "calls": 0, "proofs": 0}
    assert first["direction"] == [1, 1] and first["spectral"]


def test_a_damaged_or_edited_entry_is_not_used(tmp_path):
    first = _fresh_process(tmp_path)
    for entry in (tmp_path / "formulas").iterdir():
        entry.write_text(entry.read_text().replace("_R(1, 3)", "_R(1, 2)"))  # edited code
    for entry in (tmp_path / "invariance").iterdir():
        entry.write_text(entry.read_text()[:-3])                           # truncated
    again = _fresh_process(tmp_path)
    assert again["calls"] > 0 and again["proofs"] == 1   # computed afresh ...
    assert again == first                                # ... to the same answers


def test_the_cache_on_disk_can_be_turned_off(tmp_path):
    first = _fresh_process(tmp_path, RNPID_FORMULA_CACHE="0")
    assert first["calls"] > 0 and first["proofs"] == 1
    assert list(tmp_path.iterdir()) == []
