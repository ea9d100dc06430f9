"""Internal consistency of the audit's Lyapunov machinery (no certificate needed).

Two independent implementations are compared: the CasADi graphs (closed loop from the
tool's control law, AD derivatives, split Gauss-Legendre line integrals) and the 50-digit
re-check (SymPy model, q̈ from the proof's (24), adaptive quadrature split at the kinks).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from rnpid_verify.audit.lyapunov import CONSTANT_KEYS, build_lyapunov
from rnpid_verify.audit.recheck import HighPrecision
from rnpid_verify.config import parse_config
from rnpid_verify.derivations.model import build_model
from rnpid_verify.derivations.quantities import bound_quantities
from rnpid_verify.verify.assumptions import find_equilibrium
from rnpid_verify.verify.workspace import workspace_region
from tests.conftest import load_example_dict

# Any positive constants: the identities below do not depend on the bounds' values.
CONSTANTS = {k: 1.0 for k in CONSTANT_KEYS}


def _setup(name: str):
    config = parse_config(load_example_dict(name))
    model = build_model(config)
    qt = bound_quantities(model)
    region = workspace_region(config, model, qt)
    eq = find_equilibrium(model, region, config.task.x_d, 2000)
    st = build_lyapunov(config, model, eq.center, CONSTANTS, qt.upsilon,
                        list(qt.q) + list(qt.qe))
    return st, HighPrecision(st, model, qt), region


_CACHE: dict = {}


def _cached(name: str):
    if name not in _CACHE:
        _CACHE[name] = _setup(name)
    return _CACHE[name]


@pytest.fixture(scope="module", params=["certified_two_link.toml", "paper_case1.toml"])
def lyap(request):
    return _cached(request.param)


def _states(st, region, k=6, seed=1):
    rng = np.random.default_rng(seed)
    box = region.box
    Z = box.lower + box.widths * rng.random((200, st.n))
    Q = Z[region.feasible_mask(Z)][:k]
    D = rng.uniform(-1.5, 1.5, Q.shape)
    W = st.w_ref + rng.uniform(-3, 3, Q.shape)
    return Q, D, W


def test_casadi_and_50_digit_recheck_agree(lyap):
    """V̇ (both readings), V_path, (39) and the (41)/(42) sides from the tool's loop and AD
    agree with the SymPy/(24)/mpmath re-evaluation to 1e-9 relative."""
    st, hp, region = lyap
    Q, D, W = _states(st, region, k=3)
    T = st.terms(Q, D, W)
    for k in range(Q.shape[0]):
        r = hp.state(Q[k], D[k], W[k])
        for key in ("Vdot_G", "Vdot_path", "V_path", "V39", "lhs41", "rhs42"):
            scale = max(1.0, abs(float(r[key])), float(r["scale_G"]))
            assert abs(T[key][k] - float(r[key])) <= 1e-9 * scale, (key, k)


def test_vdot_path_is_the_derivative_of_v_path_along_the_flow(lyap):
    """Central differences of V_path along the closed-loop vector field ξ̇ = f(ξ) give V̇."""
    st, _, region = lyap
    Q, D, W = _states(st, region, k=4, seed=2)
    T = st.terms(Q, D, W)
    V = st.f("terms")
    from rnpid_verify.sim.closed_loop import PlantSwitches, build_closed_loop

    loop = build_closed_loop(st.model, st.config, "rnpid", PlantSwitches(saturation=False))
    n, h = st.n, 1e-6
    for k in range(Q.shape[0]):
        xi = np.r_[Q[k], D[k], W[k]]
        f = np.asarray(loop.ode(xi, np.zeros(loop.nu))).ravel()
        vals = []
        for sgn in (1, -1):
            z = xi + sgn * h * f
            vals.append(float(V(z[:n], z[n:2 * n], z[2 * n:])[12]))   # V_path
        fd = (vals[0] - vals[1]) / (2 * h)
        assert fd == pytest.approx(T["Vdot_path"][k], rel=1e-5, abs=1e-6)


def test_vdot_is_quadratic_in_qd_and_free_of_varpi(lyap):
    """The cubic terms in q̇ cancel by (7), and ϖ drops out (the Ψ terms cancel)."""
    st, _, region = lyap
    Q, D, W = _states(st, region, k=5, seed=3)
    T = st.terms(Q, D, np.tile(st.w_ref, (Q.shape[0], 1)))
    T_w = st.terms(Q, D, W)
    for k in range(Q.shape[0]):
        a, b, Qm = (np.asarray(v) for v in st.f("quad_G")(Q[k]))
        model = a.item() + float(b.ravel() @ D[k]) + float(D[k] @ Qm @ D[k])
        assert model == pytest.approx(T["Vdot_G"][k], rel=1e-9, abs=1e-9)
        assert T_w["Vdot_G"][k] == pytest.approx(T["Vdot_G"][k], rel=1e-10, abs=1e-9)


def test_u_has_gradient_k_i_psi_and_vanishes_at_the_base_point(lyap):
    st, hp, _ = lyap
    w = ca.SX.sym("w", st.n)
    grad = ca.Function("g", [w], [ca.gradient(st.f("U")(w), w)])
    rng = np.random.default_rng(4)
    for ww in [st.w_ref] + list(st.w_ref + rng.uniform(-6, 6, (4, st.n))):
        psi = st.s_I.values(np.asarray(ww)[:, None])[:, 0] + st.psi_offset
        assert np.allclose(np.asarray(grad(ww)).ravel(), st.K_I @ psi, rtol=1e-12, atol=1e-12)
        assert float(st.f("U")(ww)) == pytest.approx(float(hp.U(ww)), rel=1e-10, abs=1e-12)
    assert float(st.f("U")(st.w_ref)) == 0.0


def test_v_vanishes_at_the_equilibrium(lyap):
    st, _, _ = lyap
    T = st.terms(st.q_e[None], np.zeros((1, st.n)), st.w_ref[None])
    assert abs(T["V_path"][0]) < 1e-12
    assert abs(float(st.f("V0min")(st.q_e)[0])) < 1e-12


def test_hessian_of_the_path_integral_v_is_symmetric(lyap):
    """The Hessian of a genuine function is symmetric (a check of the x̃-coordinates map)."""
    st, _, region = lyap
    Q, _, _ = _states(st, region, k=5, seed=5)
    for q in Q:
        H = np.asarray(st.f("hessian_path")(q))
        assert np.linalg.norm(H - H.T) <= 1e-9 * max(1.0, np.linalg.norm(H))


def test_split_quadrature_matches_adaptive_quadrature_across_kinks():
    """Paper Case 1 (ε = 0.5): segments from q_e that leave the linear zone of s."""
    st, hp, _ = _cached("paper_case1.toml")
    xe = st.f("x_error")
    for q in ([0.5, 0.13], [1.5, -0.2], [0.4, 0.25]):
        t = np.linspace(0, 1, 50)
        path = np.array([np.asarray(xe(st.q_e + s * (np.asarray(q) - st.q_e))).ravel()
                         for s in t])
        assert np.any(np.abs(path) > 0.5), "the segment should cross a kink"
        Phi, G = hp.path_integral(q)
        assert float(st.f("Phi")(q)) == pytest.approx(float(Phi), rel=1e-9)


def test_the_gauss_legendre_line_integrals_agree_with_tanh_sinh_to_45_digits(monkeypatch):
    """The re-check's rule (Gauss–Legendre between kinks) against mpmath's tanh-sinh, an
    independent 50-digit quadrature, on a segment that crosses kinks of s and on U."""
    import mpmath

    from rnpid_verify.audit import recheck

    st, hp, _ = _cached("paper_case1.toml")
    q, w = [1.5, -0.2], st.w_ref + np.array([4.0, -3.0])
    rules = {}
    for rule in ("gauss-legendre", "tanh-sinh"):
        monkeypatch.setattr(recheck, "_QUADRATURE", rule)
        Phi, G = hp.path_integral(q)
        rules[rule] = [Phi, *G, hp.U(w)]
    with mpmath.workdps(60):
        for a, b in zip(rules["gauss-legendre"], rules["tanh-sinh"]):
            assert abs(a - b) <= mpmath.mpf("1e-45") * max(abs(b), 1)
