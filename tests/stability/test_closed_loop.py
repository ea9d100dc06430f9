"""The resting points, their local stability and the region of attraction, checked against
independent methods: the rest equations and Jacobians evaluated with the simulation's CasADi
closed loop (NumPy eigenvalues, CasADi AD), long simulations that settle where the search
says, and dense sampling of V̇ inside the proved region."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from rnpid_verify.api import load_config
from rnpid_verify.derivations.model import build_model
from rnpid_verify.derivations.quantities import bound_quantities
from rnpid_verify.sim.closed_loop import PlantSwitches, build_closed_loop
from rnpid_verify.sim.controllers import ControllerSpec
from rnpid_verify.stability import RestKind, StabilityStatus, analyse
from rnpid_verify.stability.attraction import lyapunov_factor
from rnpid_verify.stability.field import loop_field
from rnpid_verify.stability.resting import find_resting_points
from rnpid_verify.verify.assumptions import find_equilibrium
from rnpid_verify.verify.workspace import workspace_region
from tests.conftest import ROOT


def _verification(config, model):
    """What the stage reads from the verification: Ω and Assumption 1's q_e."""
    region = workspace_region(config, model, bound_quantities(model))
    eq = find_equilibrium(model, region, config.task.x_d)
    return SimpleNamespace(region=region, equilibrium=eq)


def _stage(name: str, **controller):
    config = load_config(ROOT / "examples" / name)
    if controller:
        config = config.model_copy(update={
            "controller": config.controller.model_copy(update=controller)})
    model = build_model(config)
    return config, model, analyse(config, model, _verification(config, model), basin=False)


@pytest.fixture(scope="module")
def certified():
    return _stage("certified_two_link.toml")


@pytest.fixture(scope="module")
def case1():
    return _stage("paper_case1.toml")


def _loop(config, model, law=None):
    loop = build_closed_loop(model, config, law or config.controller.law, PlantSwitches())
    xi = ca.SX.sym("xi", loop.nx)
    f = loop.ode(xi, ca.DM.zeros(loop.nu))
    return loop, ca.Function("f", [xi], [f]), ca.Function("A", [xi], [ca.jacobian(f, xi)])


def _simulate(loop, xi0, t_final, rtol=1e-10, atol=1e-12):
    xi = ca.SX.sym("xi", loop.nx)
    F = ca.integrator("F", "cvodes", {"x": xi, "ode": loop.ode(xi, ca.DM.zeros(loop.nu))},
                      0.0, t_final, {"reltol": rtol, "abstol": atol, "max_num_steps": 200000})
    return np.asarray(F(x0=xi0)["xf"]).ravel()


def test_certified_intended_equilibrium_is_q_e_and_proved_stable(certified):
    config, model, result = certified
    n = model.n
    assert result.equilibria_complete
    q_e = _verification(config, model).equilibrium.center
    intended = result.intended
    assert intended is not None and intended.kind is RestKind.EQUILIBRIUM
    assert np.allclose(intended.q, q_e, atol=1e-9) and intended.in_workspace is True
    assert intended.local_stability.status is StabilityStatus.PROVED
    # the enclosure of the spectral abscissa holds NumPy's eigenvalues of CasADi's Jacobian
    loop, _, A = _loop(config, model)
    z = np.concatenate([intended.q, np.zeros(n), intended.w])
    lam = np.linalg.eigvals(np.asarray(A(z))).real.max()
    lo, hi = intended.local_stability.spectral_abscissa
    assert lo - 1e-9 <= lam <= hi + 1e-9 and hi < 0
    assert intended.local_stability.slowest_time_constant_s == pytest.approx(-1 / lam, rel=1e-6)
    roa = intended.region_of_attraction
    assert roa.status is StabilityStatus.PROVED and roa.level > 0


def test_every_rest_satisfies_the_rest_equations_and_the_mirror_is_found(certified):
    """At each resting point the simulation's own field vanishes in q and q̇ (with s_I held
    at its bound on the drifting axes, w there taken deep in the flat zone), and x(q) = x_d
    has both inverse-kinematics solutions among the equilibria."""
    config, model, result = certified
    n = model.n
    loop, f, _ = _loop(config, model)
    eps_I = np.asarray(config.vector(config.controller.s_I.eps), float)
    for e in result.equilibria:
        w = np.array([v if v is not None else 0.0 for v in e.w])
        for i in e.drifting_axes:
            w[i] = math.copysign(eps_I[i] + 5.0, e.x_error[i])
        fz = np.asarray(f(np.concatenate([e.q, np.zeros(n), w]))).ravel()
        assert np.abs(fz[:2 * n]).max() < 1e-8, e
        for i in range(n):
            if i in e.drifting_axes:
                assert np.sign(fz[2 * n + i]) == np.sign(e.x_error[i]) != 0   # w runs off
            else:
                assert abs(fz[2 * n + i]) < 1e-8
    equilibria = [e.q for e in result.equilibria if e.kind is RestKind.EQUILIBRIUM]
    wrap = lambda q: (np.asarray(q) + np.pi) % (2 * np.pi) - np.pi  # noqa: E731
    for q in model.inverse_kinematics(config.task.x_d):
        assert min(np.abs(wrap(q) - wrap(p)).max() for p in equilibria) < 1e-8


def test_case1_sch_a_rests_with_drift_where_a_long_simulation_settles(case1):
    """Section 4's Case 1 under (46): x_d cannot be held (the integral term's bound
    m_I ε_I = 15 is too small for the gravity there), and the loop comes to rest about
    0.26 m short with w₁ running off. Simulated from the paper's q(0) for 300 s, the arm
    settles at the resting point the search proved, and it is the only locally stable one."""
    config, model, result = case1
    n = model.n
    assert result.equilibria_complete
    assert not any(e.kind is RestKind.EQUILIBRIUM for e in result.equilibria)
    stable = [e for e in result.equilibria
              if e.local_stability.status is StabilityStatus.PROVED]
    assert len(stable) == 1
    rest = stable[0]
    assert rest.kind is RestKind.RESTING_WITH_DRIFT and rest.drifting_axes == (0,)
    assert rest.x_error_m == pytest.approx(0.26, abs=0.01)
    assert rest.local_stability.state == "q, qd, w_2"
    loop, _, _ = _loop(config, model)
    xi0 = np.zeros(loop.nx)
    xi0[:n] = config.task.q0
    end = _simulate(loop, xi0, 300.0, rtol=1e-8, atol=1e-10)
    assert np.abs(end[:n] - np.asarray(rest.q)).max() < 1e-3
    assert abs(end[2 * n]) > 100          # w₁ has run off, far beyond ε_I = 5


def test_a_design_with_an_unstable_linearisation_is_never_proved():
    """A planted counterexample: on the Pelican arm, α = 1000 (instead of 1) gives the
    linearisation at q_e an eigenvalue with positive real part (NumPy, from CasADi's
    Jacobian); the stage must refute it, never prove it."""
    from rnpid_verify.stability.local import local_stability, state_point

    config = load_config(ROOT / "examples" / "pelican.toml")
    bad = config.model_copy(update={"controller": config.controller.model_copy(
        update={"alpha": 1000.0})})
    model = build_model(bad)
    _, _, A = _loop(bad, model)
    field = loop_field(model, ControllerSpec.from_config(bad, bad.controller.law))
    search = find_resting_points(field, bad.workspace.q_lower, bad.workspace.q_upper, 2000)
    checked = 0
    for rest in search.rests:
        if rest.drifting:
            continue
        point = state_point(field, rest.q_balls, rest.s_I, rest.drifting)
        assert np.linalg.eigvals(np.asarray(A(point.center))).real.max() > 1.0
        local = local_stability(field, point)
        assert local.status is StabilityStatus.REFUTED
        assert local.spectral_abscissa[0] > 0
        checked += 1
    assert checked == 1


def test_the_proved_region_has_no_point_where_v_does_not_decrease(certified):
    """Dense sampling of V̇ = 2(z − z_e)ᵀP f(z) inside the proved sublevel set, and a
    simulation from its boundary that stays inside (V never grows)."""
    config, model, result = certified
    e = result.intended
    roa = e.region_of_attraction
    n = model.n
    loop, f, _ = _loop(config, model)
    z_e = np.concatenate([e.q, np.zeros(n), e.w])
    L = lyapunov_factor(e.local_stability.P)
    T = np.linalg.inv(L.T)
    rng = np.random.default_rng(3)
    d = z_e.size
    u = rng.normal(size=(d, 4000))
    u /= np.linalg.norm(u, axis=0)
    y = u * math.sqrt(roa.level) * rng.uniform(size=4000) ** (1 / d)
    fmap = f.map(y.shape[1])
    Z = z_e[:, None] + T @ y
    # f(z_e) is ~1e-15, not 0: subtract it so that the sample sees the field's variation
    F = np.asarray(fmap(Z)) - np.asarray(f(z_e))
    vdot = 2 * np.sum(y * (L.T @ F), axis=0)
    assert np.all(vdot < 0)
    y0 = u[:, 0] * math.sqrt(roa.level)
    z0 = z_e + T @ y0
    V = []
    for t in (0.0, 0.5, 2.0, 5.0):
        z = _simulate(loop, z0, t, rtol=1e-13, atol=1e-16) if t else z0
        V.append(float(np.sum((L.T @ (z - z_e)) ** 2)))
    assert all(b <= a * (1 + 1e-6) for a, b in zip(V, V[1:]))
    assert V[-1] < V[0]


def test_an_exhausted_budget_never_claims_the_list_is_complete(certified):
    config, model, _ = certified
    field = loop_field(model, ControllerSpec.from_config(config, config.controller.law))
    search = find_resting_points(field, [-math.pi] * 2, [math.pi] * 2, 5)
    assert not search.complete
    assert any("ran out of boxes" in note for note in search.notes)


@pytest.mark.slow
def test_the_certificate_carries_the_stage_and_keeps_theorem_1s_verdict(certified):
    """closed_loop in certificate.json follows the contract, and the verdict is the one
    Theorem 1's conditions give."""
    from rnpid_verify import pipeline

    config, model, result = certified
    j = result.to_json()
    assert j["independent_of_theorem_1"] is True
    point = j["equilibria"][0]
    assert point["intended"] is True and point["kind"] == "equilibrium"
    assert set(point["local_stability"]) >= {"status", "spectral_abscissa",
                                             "slowest_time_constant_s", "P"}
    assert set(point["region_of_attraction"]) >= {"status", "level", "semi_axes",
                                                  "contains_q0", "boxes", "method"}
    base = pipeline.derive_and_verify(config, "0" * 64)
    with_stage = dataclasses.replace(base, stability=result)
    cert = pipeline._assembled(with_stage).certificate
    assert cert.verdict == base.certificate.verdict
    assert cert.closed_loop["equilibria_complete"] is True
    assert cert.closed_loop["summary"].startswith("Closed loop (independent of Theorem 1)")


def test_a_box_on_a_singularity_of_jhat_is_decided_without_inverting_it():
    """On the violated example a mode's equations pass through q₁ = q₂, where Ĵ is singular
    and the needed integral term K_I⁻¹Ĵ⁻ᵀ(ĝ − g) is undefined; the balance is linear in the
    still axis' s_I, and its two rows ask for different values there (0.98 and 1.50, both
    inside the range ±2), so the box is dropped and the search completes."""
    from rnpid_verify.stability.field import ball
    from rnpid_verify.stability.resting import _Mode

    config = load_config(ROOT / "examples" / "violated_two_link.toml")
    model = build_model(config)
    field = loop_field(model, ControllerSpec.from_config(config, config.controller.law))
    box = [ball(0.602281 - 1e-4, 0.602281 + 1e-4)] * 2
    assert field.needed_integral(box)[0] is None
    assert _Mode(field, {1: 1}).excluded(box)
    search = find_resting_points(field, [-math.pi] * 2, [math.pi] * 2, 5000)
    assert search.complete


def test_schb_unbounded_integral_has_only_equilibria_and_numpy_agrees():
    """Sch.-B (ε_I = ∞) on Case 1: no rest with drift can exist (s_I has no bound), x(q) = x_d
    gives exactly the two IK solutions, and each local verdict agrees with NumPy's
    eigenvalues of CasADi's Jacobian."""
    config, model, result = _stage("paper_case1.toml", law="npid_unbounded")
    assert result.covered and result.equilibria_complete
    assert all(e.kind is RestKind.EQUILIBRIUM for e in result.equilibria)
    assert len(result.equilibria) == len(model.inverse_kinematics(config.task.x_d)) == 2
    _, _, A = _loop(config, model)
    n = model.n
    for e in result.equilibria:
        lam = np.linalg.eigvals(np.asarray(A(np.concatenate([e.q, np.zeros(n), e.w])))).real
        expected = StabilityStatus.PROVED if lam.max() < 0 else StabilityStatus.REFUTED
        assert e.local_stability.status is expected


def test_the_integral_term_at_rest_is_27s_and_decides_whether_x_d_can_be_held(case1):
    """At q_e the stage's needed integral term is s_I(w₀) = −K_I⁻¹Ĵ⁻ᵀg of (27), computed
    here with NumPy from the model's own matrices; on Case 1 it exceeds m_Iε_I = 15 on an
    axis, which is why the search finds no equilibrium at x_d."""
    from flint import arb

    config, model, result = case1
    field = loop_field(model, ControllerSpec.from_config(config, config.controller.law))
    q_e = np.asarray(_verification(config, model).equilibrium.center)
    h = field.needed_integral([arb(float(v)) for v in q_e])[0]
    n = model.n
    Jh = model.numpy("Jhat")(*q_e).reshape(n, n)
    g = model.numpy("g")(*q_e).reshape(n)
    expected = -np.linalg.solve(config.gains()["K_I"], np.linalg.solve(Jh.T, g))
    assert np.allclose([float(h[i, 0].mid()) for i in range(n)], expected, rtol=1e-12)
    assert np.abs(expected).max() > field.s_I_bound(0)
    assert not any(e.kind is RestKind.EQUILIBRIUM for e in result.equilibria)
