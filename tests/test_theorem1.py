"""Theorem 1 defined once (rnpid_verify.theorem1): each formula against an independent
computation (NumPy eigenvalues, Lemma A1 by hand), over every arithmetic the project uses
(floats, arb balls, outward-rounded intervals), and the records of the conditions against
the configuration schema."""

from __future__ import annotations

import math

import numpy as np
import pytest
from flint import arb, arb_mat
from hypothesis import given
from hypothesis import strategies as st

from rnpid_verify import theorem1 as t1
from rnpid_verify.config import Config
from rnpid_verify.verify.conditions import applicable
from rnpid_verify.verify.interval import Interval

pos = st.floats(0.05, 50.0)


def _spd(rng, n, scale=1.0):
    A = rng.standard_normal((n, n))
    return scale * (A @ A.T + n * np.eye(n))


def _config_keys() -> set[str]:
    out = set()

    def walk(cls, prefix):
        for name, f in cls.model_fields.items():
            ann = f.annotation
            key = f"{prefix}{name}"
            out.add(key)
            if isinstance(ann, type) and hasattr(ann, "model_fields"):
                walk(ann, key + ".")
    walk(Config, "")
    return out


def test_every_condition_record_names_real_config_keys_and_a_unique_id():
    keys = _config_keys()
    ids = [c.id for c in t1.CONDITIONS]
    assert len(ids) == len(set(ids))
    for c in t1.CONDITIONS:
        assert t1.spec(c.id) is c and c.equation.startswith("(")
        for key, effect in c.parameters:
            assert key == "workspace" or key in keys, (c.id, key)
            assert effect in set(t1.Effect)


def test_the_certificate_applies_only_recorded_conditions(paper_case1, paper_case2):
    for cfg in (paper_case1, paper_case2):
        ids = applicable(cfg)
        assert ids == ["28", "33", "34_damping", "34", "52"]
        assert all(t1.spec(i) for i in ids)


@given(kc=pos, p=pos, ji=pos, jt=pos, jm=pos, rho=pos, eps=pos)
def test_eta_is_affine_in_p_over_floats_balls_and_intervals(kc, p, ji, jt, jm, rho, eps):
    sq = math.sqrt(2)
    direct = kc * rho * eps * sq * ji + rho * (p + jt) * jm       # η as printed
    assert t1.eta(kc, p, ji, jt, jm, rho, eps, sq) == pytest.approx(direct, rel=1e-12)
    e0, e1 = t1.eta_affine_in_p(kc, ji, jt, jm, rho, eps, sq)
    assert e0 + e1 * p == pytest.approx(direct, rel=1e-12)
    ball = t1.eta(*(arb(x) for x in (kc, p, ji, jt, jm, rho, eps)), arb(2).sqrt())
    iv = t1.eta(*(Interval(x) for x in (kc, p, ji, jt, jm, rho, eps)),
                Interval.ball(arb(2).sqrt()))
    assert ball.contains(arb(direct)) or abs(float(ball.mid()) - direct) < 1e-9 * direct
    assert float(iv.lo) <= float(ball.mid()) <= float(iv.hi)


def _R(Kv, Kp, alpha, eta, mu, c):
    n = len(Kv)
    return np.block([list(row) for row in t1.r42_blocks(Kv, Kp, alpha, eta, mu, c,
                                                         np.eye(n))])


@pytest.mark.parametrize("seed", range(5))
def test_lemma_A1_schur_form_of_34_decides_R_of_42(seed):
    """R ≻ 0 ⟺ K_v − αηI ≻ 0 and the Schur form (34) ≻ 0 (Lemma A1), on random data near
    the boundary."""
    rng = np.random.default_rng(seed)
    n = 2
    for _ in range(200):
        Kv, Kp = _spd(rng, n, rng.uniform(0.5, 5)), _spd(rng, n, rng.uniform(0.5, 5))
        alpha, eta, mu = rng.uniform(0.1, 2), rng.uniform(0, 2), rng.uniform(0, 3)
        c = t1.coupling_42(rng.uniform(0, 1), np.linalg.eigvalsh(Kp).max(), alpha,
                           rng.uniform(0, 3), mu)
        R = _R(Kv, Kp, alpha, eta, mu, c)
        D = t1.damping_34(Kv, alpha, eta, np.eye(n))
        r_pd = np.linalg.eigvalsh(R).min() > 0
        if np.linalg.eigvalsh(D).min() > 0:
            S = t1.schur_34(Kp, mu, alpha, c, np.linalg.inv(D), np.eye(n))
            assert r_pd == (np.linalg.eigvalsh(S).min() > 0)
        else:
            assert not r_pd


@given(kv=pos, kp=pos, alpha=st.floats(0.01, 5), eta=st.floats(0, 5), mu=st.floats(0, 20),
       c=st.floats(0, 20))
def test_axis_margin_is_half_the_smallest_eigenvalue_of_the_axis_block(kv, kp, alpha, eta, mu,
                                                                        c):
    R = _R(np.array([[kv]]), np.array([[kp]]), alpha, eta, mu, c)
    assert t1.r42_axis_margin(kv, kp, alpha, eta, mu, c) == pytest.approx(
        np.linalg.eigvalsh(R).min() / 2, rel=1e-9, abs=1e-9 * (1 + abs(R).max()))


def test_largest_p_is_the_threshold_of_R():
    """Diagonal gains: R(p) of (42) with η = η₀ + η₁p and c = p(λ_M{K_p} + αλ̄ + μ̄) is
    positive definite just below the root and not just above it."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        kp, kv = rng.uniform(5, 50, 2), rng.uniform(5, 50, 2)
        alpha, mu, lam = rng.uniform(0.05, 1), rng.uniform(0, 4), rng.uniform(0, 30)
        e0, e1 = rng.uniform(0, 3), rng.uniform(0, 30)
        roots = [t1.largest_p_34(kv[i], kp[i], alpha, e0, e1, kp.max(), lam, mu)
                 for i in range(2)]
        p_max = min(roots)

        def pd(p, kp=kp, kv=kv, alpha=alpha, lam=lam, mu=mu, e0=e0, e1=e1):
            c = t1.coupling_42(p, kp.max(), alpha, lam, mu)
            return np.linalg.eigvalsh(_R(np.diag(kv), np.diag(kp), alpha, e0 + e1 * p, mu,
                                         c)).min() > 0
        assert pd(p_max * (1 - 1e-6)) and not pd(p_max * (1 + 1e-6))


def test_q33_is_the_schur_complement_of_the_hessian_37():
    """(33) from (37) by Lemma A1: sym(D − C M⁻¹ B) with the blocks of h37_blocks."""
    rng = np.random.default_rng(3)
    n = 2
    for kappa in (1.0, 0.05):
        M, Kp, KvJ = _spd(rng, n), np.diag(rng.uniform(1, 9, n)), _spd(rng, n)
        Jinv = rng.standard_normal((n, n))
        B = Jinv.T @ M @ Jinv
        T = np.diag(rng.uniform(0.5, 3, n))
        alpha, mu = 0.7, 1.3
        (A_, B_), (C_, D_) = t1.h37_blocks(M, M @ Jinv, Kp, KvJ, mu, T, alpha, np.eye(n), kappa)
        schur = D_ - C_ @ np.linalg.solve(A_, B_)
        np.testing.assert_allclose(t1.q33(Kp, KvJ, T, B, mu, alpha, kappa),
                                   (schur + schur.T) / 2, rtol=1e-12, atol=1e-12)


def test_q33_parts_recombine_and_batch():
    rng = np.random.default_rng(5)
    n, N = 2, 7
    Kp = np.diag([3.0, 4.0])
    KvJ = np.stack([_spd(rng, n) for _ in range(N)])
    B = np.stack([_spd(rng, n) for _ in range(N)])
    T = np.diag([2.0, 5.0])
    Q = t1.q33(Kp, KvJ, T, B, 1.5, 0.3)
    for k in range(N):
        A = (Kp + KvJ[k] - 1.5 * np.eye(n)) @ T
        np.testing.assert_allclose(Q[k], (A + A.T) / 2 - 0.09 * T @ B[k] @ T, rtol=1e-12)
    P, W, T_, G = t1.q33_parts(Kp, KvJ, T, B)
    np.testing.assert_allclose(t1.q33_combine(P, W, T_, G, 1.5, 0.09), Q, rtol=1e-12)


def test_integral_requirement_and_torque_match_numpy():
    """(27)/(49) with a disturbance bound, and the worst-case torque of (52)-(54)."""
    rng = np.random.default_rng(11)
    n = 2
    J = rng.standard_normal((n, n)) + 2 * np.eye(n)
    g = rng.standard_normal(n) * 10
    KI = np.diag([2.0, 3.0])
    d = np.array([0.5, 1.5])
    to = lambda A: arb_mat([[arb(float(x)) for x in row] for row in np.atleast_2d(A)])  # noqa
    levels = t1.integral_requirement(to(J), to(g[:, None]), to(KI), [arb(x) for x in d])
    G = np.linalg.solve(KI, np.linalg.inv(J.T))
    expected = np.abs(G @ (-g)) + np.abs(G) @ d
    np.testing.assert_allclose([float(x.mid()) for x in levels], expected, rtol=1e-12)
    A = t1.torque_matrix_52(to(J), to(KI))
    pi = [arb(2.0), arb(4.0)]
    used = t1.integral_torque(A, pi)
    np.testing.assert_allclose([float(u.mid()) for u in used],
                               np.abs(J.T @ KI) @ np.array([2.0, 4.0]), rtol=1e-12)
    assert t1.actuator_margin(85.0, 10.0, 1.0) == 74.0
    assert t1.actuator_margin(85.0, 10.0, 1.0, 20.0) == 54.0


def test_vdot_bound_42_is_the_printed_right_side():
    rng = np.random.default_rng(2)
    n = 2
    Kv, Kp = _spd(rng, n), _spd(rng, n)
    alpha, eta, mu, c = 0.4, 0.8, 1.1, 2.5
    (R11, _), (_, R22) = t1.r42_blocks(Kv, Kp, alpha, eta, mu, c, np.eye(n))
    qd, s = rng.standard_normal(n), rng.standard_normal(n)
    printed = (-qd @ (Kv - alpha * eta * np.eye(n)) @ qd
               - alpha * s @ (Kp - mu * np.eye(n)) @ s
               + c * np.linalg.norm(qd) * np.linalg.norm(s))
    assert t1.vdot_bound_42(qd @ R11 @ qd, s @ R22 @ s, c, np.linalg.norm(qd),
                            np.linalg.norm(s)) == pytest.approx(printed, rel=1e-12)
