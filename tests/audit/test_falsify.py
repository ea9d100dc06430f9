"""The falsification machinery on a loop whose Lyapunov function is known (issue 7).

A PD-controlled arm with exact gravity compensation, τ = g(q) − K_p q̃ − K_v q̇, has
V = ½q̇ᵀMq̇ + ½q̃ᵀK_pq̃ with V̇ = −q̇ᵀK_vq̇ ≤ 0 (Kelly, Santibáñez & Loría, *Control of Robot
Manipulators in Joint Space*, Sec. 7.1; it uses the skew-symmetry (7)). The same search the
audit uses must find nothing against the true claims (positive control) and must find a
re-checked counterexample to a deliberately wrong bound, V̇ ≤ −q̇ᵀ(2K_v)q̇ (negative control).
The re-check is independent of the search: the SymPy model at 50 digits, with q̈ from
M q̈ = −Cq̇ − K_pq̃ − K_vq̇.
"""

from __future__ import annotations

import math

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

from rnpid_verify.audit.search import Recheck, falsify
from rnpid_verify.config import parse_config
from rnpid_verify.derivations.model import build_model
from tests.conftest import load_example_dict

KP = np.diag([10.0, 5.0])
KV = np.diag([2.0, 1.0])
Q_STAR = np.array([0.9, 0.3])
LO = np.array([0.6, 0.0, -2.0, -2.0])
HI = np.array([1.2, 0.6, 2.0, 2.0])


@pytest.fixture(scope="module")
def pd_loop():
    model = build_model(parse_config(load_example_dict("certified_two_link.toml")))
    fn = model.functions
    z = ca.SX.sym("z", 4)
    q, qd = z[:2], z[2:]
    qt = q - ca.DM(Q_STAR)
    M = fn.M(q)
    qdd = ca.solve(M, -ca.mtimes(fn.C(q, qd), qd) - ca.mtimes(ca.DM(KP), qt)
                   - ca.mtimes(ca.DM(KV), qd))
    V = 0.5 * ca.dot(qd, ca.mtimes(M, qd)) + 0.5 * ca.dot(qt, ca.mtimes(ca.DM(KP), qt))
    Vdot = ca.dot(ca.gradient(V, z), ca.vertcat(qd, qdd))
    kv = ca.dot(qd, ca.mtimes(ca.DM(KV), qd))
    norm2 = ca.dot(qd, qd) + ca.dot(qt, qt)
    funcs = {
        "claim_true": ca.Function("f", [z], [Vdot + kv]),             # V̇ ≤ −q̇ᵀK_vq̇
        "claim_wrong": ca.Function("f", [z], [Vdot + 2 * kv]),        # V̇ ≤ −2q̇ᵀK_vq̇
        "claim_positive": ca.Function("f", [z], [-V / norm2]),        # V > 0
    }
    # Independent re-check: SymPy at 50 digits.
    qs, qds = list(model.q), list(model.qd)
    Ms, Cs = model.M, model.C
    qv, qdv = sp.Matrix(qs), sp.Matrix(qds)
    qts = qv - sp.Matrix([sp.Rational(v) for v in Q_STAR])
    Kp, Kv = (sp.Matrix([[sp.Rational(x) for x in row] for row in K]) for K in (KP, KV))
    Vs = (qdv.T * Ms * qdv / 2 + qts.T * Kp * qts / 2)[0, 0]
    f = sp.lambdify(qs + qds, [Ms, Cs, sp.Matrix([Vs]).jacobian(qs + qds), Vs], "mpmath")

    def exact(zv, which):
        with mpmath.workdps(50):
            zz = [mpmath.mpf(float(x)) for x in zv]
            M_, C_, dV, V_ = f(*zz)
            M_, C_, dV = mpmath.matrix(M_), mpmath.matrix(C_), mpmath.matrix(dV)
            qdm = mpmath.matrix(zz[2:])
            qtm = mpmath.matrix([zz[0] - Q_STAR[0], zz[1] - Q_STAR[1]])
            Kpm, Kvm = mpmath.matrix(KP.tolist()), mpmath.matrix(KV.tolist())
            qdd_ = mpmath.lu_solve(M_, -C_ * qdm - Kpm * qtm - Kvm * qdm)
            terms = [dV[0, i] * qdm[i] for i in range(2)] + [dV[0, 2 + i] * qdd_[i]
                                                            for i in range(2)]
            Vd = sum(terms)
            kvq = sum(qdm[i] * (Kvm * qdm)[i] for i in range(2))
            n2 = sum(x**2 for x in qdm) + sum(x**2 for x in qtm)
            scale = float(max(abs(t) for t in terms + [kvq]))
            if which == "claim_true":
                v = float(Vd + kvq)
            elif which == "claim_wrong":
                v = float(Vd + 2 * kvq)
            else:
                v, scale = float(-V_ / n2), float(abs(V_) / n2)
            return Recheck(v, v, scale, "mpmath, 50 digits")

    return funcs, exact


def _search(pd_loop, which, **kw):
    funcs, exact = pd_loop
    near_zero = lambda Z: np.linalg.norm(np.c_[Z[:, :2] - Q_STAR, Z[:, 2:]], axis=1) < 1e-3
    return falsify(funcs[which], LO, HI, samples=1500, starts=6, seed=0,
                   recheck=lambda z: exact(z, which), exclude=near_zero, **kw)


def test_true_derivative_bound_has_no_counterexample(pd_loop):
    """V̇ + q̇ᵀK_vq̇ ≡ 0: the search sees only rounding, and the re-check refutes it."""
    res = _search(pd_loop, "claim_true")
    assert not res.found
    assert abs(res.best_value) < 1e-10
    # the float optimum is rounding above 0; its re-check is 0 to 50 digits and, below the
    # relative floor, not a counterexample
    rechecked = [c for c in res.candidates if c.recheck is not None]
    assert rechecked
    assert all(abs(c.recheck.value) < 1e-40 and not c.confirmed(0.0) for c in rechecked)


def test_true_positivity_has_no_counterexample(pd_loop):
    """V > 0 away from (q*, 0): −V/‖(q̃, q̇)‖² ≤ −min(λ_m(M), λ_m(K_p))/2 < 0."""
    res = _search(pd_loop, "claim_positive")
    assert not res.found
    assert res.best_value < 0


def test_wrong_derivative_bound_is_caught(pd_loop):
    """V̇ ≤ −2q̇ᵀK_vq̇ is false: V̇ + 2q̇ᵀK_vq̇ = q̇ᵀK_vq̇, largest at the corner |q̇_i| = 2,
    2·4 + 1·4 = 12; the counterexample is re-checked at 50 digits."""
    res = _search(pd_loop, "claim_wrong")
    assert res.found
    best = res.confirmed[0]
    assert best.recheck.value == pytest.approx(best.value, rel=1e-9)
    assert res.best_value == pytest.approx(12.0, rel=1e-6)
    qd = np.asarray(best.z[2:])
    assert best.recheck.value == pytest.approx(float(qd @ KV @ qd), rel=1e-9)


def test_falsify_respects_constraints():
    """max of z1 + z2 on the unit box cut by z1 ≤ z2 − 0.5: attained at (0.5, 1)."""
    z = ca.SX.sym("z", 2)
    f = ca.Function("f", [z], [z[0] + z[1]])
    h = ca.Function("h", [z], [z[1] - z[0] - 0.5])
    res = falsify(f, [0, 0], [1, 1], samples=200, starts=3, constraints=h, threshold=10.0)
    assert res.best_value == pytest.approx(1.5, abs=1e-7)
    assert not res.found


def test_falsify_rejects_bad_input():
    z = ca.SX.sym("z", 2)
    f = ca.Function("f", [z], [z[0]])
    with pytest.raises(ValueError, match="lower <= upper"):
        falsify(f, [0, 1], [1, 0])
    with pytest.raises(ValueError, match="length 3"):
        falsify(f, [0, 0, 0], [1, 1, 1])


def test_an_audit_step_whose_search_evaluates_nothing_is_inconclusive(certified_audit,
                                                                       monkeypatch):
    """A search that evaluated no state (an overflow everywhere) once read as "no
    counterexample found", i.e. OK."""
    from rnpid_verify.audit import checks
    from rnpid_verify.audit.search import FalsificationResult

    blank = FalsificationResult(None, math.nan, 0, 0, notes=("planted",))
    monkeypatch.setattr(checks, "_search_states", lambda *a, **k: blank)
    a = certified_audit
    ctx = checks.AuditContext.create(a.config, a.model, a.verification, samples=64, seed=0,
                                     starts=2, thorough=False, qd_max=1.0, varpi_max=None)
    findings, cex = checks.check_falsification(ctx)
    by_id = {f.id: f for f in findings}
    for fid in ("vdot_43_G", "vdot_43_path", "v_positive_35"):
        assert by_id[fid].status.value == "INCONCLUSIVE", fid
    assert not cex
