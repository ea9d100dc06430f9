"""Derivations against textbook closed forms, property (7), and energy conservation."""

from __future__ import annotations

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from rnpid_verify.certificate import CheckStatus
from rnpid_verify.derivations.checks import model_checks, skew_symmetry_residual
from rnpid_verify.derivations.mechanics import (
    christoffel_C,
    forward_kinematics,
    jacobian,
    planar_dynamics,
)
from rnpid_verify.derivations.model import joint_symbols

m1, m2, l1, lc1, lc2, I1, I2, g0 = sp.symbols("m1 m2 l1 lc1 lc2 I1 I2 g0", positive=True)


def test_pendulum():
    # A rigid pendulum: M = m c² + I, g(q) = m g0 c cos q with angles from +x (gravity -y).
    (q,), (qd,) = joint_symbols(1)
    M, g = planar_dynamics([l1], [m1], [lc1], [I1], [0, -g0], (q,), "relative", "standard")
    assert sp.simplify(M[0, 0] - (m1 * lc1**2 + I1)) == 0
    assert sp.simplify(g[0] - m1 * g0 * lc1 * sp.cos(q)) == 0
    assert christoffel_C(M, (q,), (qd,)) == sp.zeros(1, 1)


def _spong_two_link(q, qd):
    """Spong, Hutchinson & Vidyasagar, Robot Modeling and Control (2006), Sec. 7.4.2:
    the two-link planar elbow arm (relative angles, gravity along -y)."""
    c2 = sp.cos(q[1])
    d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    d12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    d22 = m2 * lc2**2 + I2
    phi1 = (m1 * lc1 + m2 * l1) * g0 * sp.cos(q[0]) + m2 * lc2 * g0 * sp.cos(q[0] + q[1])
    phi2 = m2 * lc2 * g0 * sp.cos(q[0] + q[1])
    h = -m2 * l1 * lc2 * sp.sin(q[1])
    C = sp.Matrix([[h * qd[1], h * qd[1] + h * qd[0]], [-h * qd[0], 0]])
    return sp.Matrix([[d11, d12], [d12, d22]]), sp.Matrix([phi1, phi2]), C


def test_two_link_against_spong():
    q, qd = joint_symbols(2)
    M, g = planar_dynamics([l1, sp.Symbol("l2")], [m1, m2], [lc1, lc2], [I1, I2], [0, -g0],
                           q, "relative", "standard")
    M_ref, g_ref, C_ref = _spong_two_link(q, qd)
    assert (M - M_ref).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert (g - g_ref).applyfunc(sp.simplify) == sp.zeros(2, 1)
    C = christoffel_C(M, q, qd)
    assert (C - C_ref).applyfunc(sp.simplify) == sp.zeros(2, 2)


def test_jacobian_of_paper_convention():
    # Section 4's Ĵ = [[l1 cos q1, l2 cos q2], [-l1 sin q1, -l2 sin q2]] is ∂x/∂q for
    # x = l1 sin q1 + l2 sin q2, y = l1 cos q1 + l2 cos q2 with absolute angles.
    q, _ = joint_symbols(2)
    x = forward_kinematics([l1, sp.Symbol("l2")], q, "absolute", "paper")
    J = jacobian(x, q)
    l2 = sp.Symbol("l2")
    assert J == sp.Matrix([[l1 * sp.cos(q[0]), l2 * sp.cos(q[1])],
                           [-l1 * sp.sin(q[0]), -l2 * sp.sin(q[1])]])


def test_skew_symmetry_holds_for_christoffel_and_fails_for_a_wrong_C():
    q, qd = joint_symbols(2)
    M, _, C_ref = _spong_two_link(q, qd)
    assert skew_symmetry_residual(M, C_ref, q, qd) == sp.zeros(2, 2)
    wrong = C_ref.copy()
    wrong[1, 0] = -wrong[1, 0]
    assert skew_symmetry_residual(M, wrong, q, qd) != sp.zeros(2, 2)


def test_paper_model_checks(paper_model, paper_case1):
    ranges = list(zip(paper_case1.workspace.q_lower, paper_case1.workspace.q_upper))
    checks = {c.name: c for c in model_checks(paper_model, ranges)}
    assert checks["M symmetric"].status is CheckStatus.PASS
    assert checks["skew-symmetry of Ṁ − 2C (Christoffel C)"].status is CheckStatus.PASS
    # The printed C of Section 4 has the wrong sign in C_21: (7) fails for it.
    assert checks["skew-symmetry of Ṁ − 2C (printed C)"].status is CheckStatus.FAIL
    assert checks["printed C equals the Christoffel C of M"].status is CheckStatus.FAIL
    # M_12 = 3.2 cos(q2 - q1) with l1 = 0.8 needs m2 c2 = 4 kg m, so g_2 = 39.2 sin q2,
    # not the printed 4 sin q2.
    fit = checks["printed M and g come from one planar arm"]
    assert fit.status is CheckStatus.FAIL and "196*sin(q2)/5" in fit.detail
    assert checks["printed Ĵ equals ∂x̂/∂q"].status is CheckStatus.PASS


def test_energy_is_conserved_without_control_and_friction():
    q, qd = joint_symbols(2)
    params = dict(zip((m1, m2, l1, lc1, lc2, I1, I2, g0),
                      (1.3, 0.9, 0.8, 0.35, 0.4, 0.05, 0.03, 9.81)))
    M, g = planar_dynamics([l1, 0.8], [m1, m2], [lc1, lc2], [I1, I2], [0, -g0], q,
                           "relative", "standard")
    M, g = M.subs(params), g.subs(params)
    C = christoffel_C(M, q, qd)
    P = sum((m * g0 * y).subs(params) for m, y in (
        (m1, lc1 * sp.sin(q[0])),
        (m2, l1 * sp.sin(q[0]) + lc2 * sp.sin(q[0] + q[1]))))
    fM, fC, fg = (sp.lambdify([*q, *qd], e, "numpy") for e in (M, C, g))
    fE = sp.lambdify([*q, *qd], (sp.Matrix(qd).T * M * sp.Matrix(qd))[0] / 2 + P, "numpy")

    def rhs(_, s):
        Mv = np.array(fM(*s), float)
        Cv = np.array(fC(*s), float)
        gv = np.array(fg(*s), float).ravel()
        return np.concatenate([s[2:], np.linalg.solve(Mv, -Cv @ s[2:] - gv)])

    s0 = np.array([0.3, -0.4, 1.0, -2.0])
    sol = solve_ivp(rhs, (0, 5), s0, method="DOP853", rtol=1e-11, atol=1e-12)
    energy = np.array([fE(*s) for s in sol.y.T])
    assert sol.success
    assert np.ptp(energy) < 1e-7 * max(1.0, abs(energy[0]))
    # And a deliberately wrong C (sign of C_21 flipped) does not conserve energy.
    wrong = C.copy()
    wrong[1, 0] = -wrong[1, 0]
    fW = sp.lambdify([*q, *qd], wrong, "numpy")

    def rhs_wrong(_, s):
        Mv = np.array(fM(*s), float)
        return np.concatenate([s[2:], np.linalg.solve(
            Mv, -np.array(fW(*s), float) @ s[2:] - np.array(fg(*s), float).ravel())])

    bad = solve_ivp(rhs_wrong, (0, 5), s0, method="DOP853", rtol=1e-11, atol=1e-12)
    assert np.ptp([fE(*s) for s in bad.y.T]) > 1e-3


def test_inverse_kinematics_of_paper_x0(paper_model):
    # x(0) = [0.2364 1.5643] m of Section 4 is x(q) at q = (0.3, 0) or (0, 0.3).
    sols = paper_model.inverse_kinematics([0.8 * np.sin(0.3), 0.8 * (np.cos(0.3) + 1)])
    got = sorted(tuple(np.round(s, 9)) for s in sols)
    assert got == [(0.0, 0.3), (0.3, 0.0)]
    assert [paper_model.elbow_branch(s) for s in sols] == ["positive", "negative"]


def test_inverse_kinematics_is_solved_once_and_hands_out_copies(paper_model):
    # the memo must not let a caller's edit reach the next caller
    x = [0.8 * np.sin(0.3), 0.8 * (np.cos(0.3) + 1)]
    first = paper_model.inverse_kinematics(x)
    first[0][:] = 99.0
    again = paper_model.inverse_kinematics(x)
    assert sorted(tuple(np.round(s, 9)) for s in again) == [(0.0, 0.3), (0.3, 0.0)]
    assert [tuple(s) for s in paper_model._newton_solutions(np.asarray(x), None, 1e-12)] \
        == [tuple(s) for s in again]


def test_bound_quantities_are_derived_once_per_model(paper_model):
    from rnpid_verify.derivations.quantities import bound_quantities

    assert bound_quantities(paper_model) is bound_quantities(paper_model)
