"""The proof audit on the certified example and on the paper's Case 1 (issue 7).

Reference values are derived here from the printed matrices, independently of the audit's
code: Section 4's Ĵ, the Christoffel C of its M (C(q, v)v = 3.2 sin(q1 − q2)[v2², −v1²], as
in tests/verify), the paper's kinematics x = Σ l sin q_i, y = Σ l cos q_i, and for the
certified light arm g(q) = 9.8[(m1 c1 + m2 l1) sin q1, m2 c2 sin q2].
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rnpid_verify.audit import AuditStatus
from rnpid_verify.certificate import Status, Verdict

GAP, OK, CEX = AuditStatus.GAP, AuditStatus.OK, AuditStatus.COUNTEREXAMPLE


def _clip(x, e):
    return np.clip(x, -e, e)


# ---------------------------------------------------------------- the paper's Section 4 arm
def _paper_Jhat(q):
    return np.array([[0.9 * math.cos(q[0]), 0.7 * math.cos(q[1])],
                     [-0.9 * math.sin(q[0]), -0.7 * math.sin(q[1])]])


def _paper_x(q):
    return 0.8 * np.array([math.sin(q[0]) + math.sin(q[1]), math.cos(q[0]) + math.cos(q[1])])


def _paper_g(q):
    return np.array([78.4 * math.sin(q[0]), 4 * math.sin(q[1])])


# ------------------------------------------------------------------- the certified light arm
def _light_J(q, l1=0.5, l2=0.4):
    return np.array([[l1 * math.cos(q[0]), l2 * math.cos(q[1])],
                     [-l1 * math.sin(q[0]), -l2 * math.sin(q[1])]])


def _light_g(q):
    return 9.8 * np.array([(1.0 * 0.25 + 0.6 * 0.5) * math.sin(q[0]),
                           0.6 * 0.2 * math.sin(q[1])])


# ------------------------------------------------------------------------------- both
# The gaps every design has (the closing findings of the audit), and the re-checked
# counterexamples of each example: none for the certified design, five for Case 1.
COMMON_GAPS = ("gradient_kv", "v0_well_defined", "alpha_37", "hessian_37", "derivative_38",
               "derivative_39")
COUNTEREXAMPLES = {"certified_audit": 0, "paper_audit": 5}


@pytest.mark.parametrize("which", ["certified_audit", "paper_audit"])
def test_result_is_plain_json_and_has_one_finding_per_step(which, request):
    res = request.getfixturevalue(which).result
    back = json.loads(json.dumps(res.to_json(), allow_nan=False))
    assert [f["id"] for f in back["findings"]] == [f.id for f in res.findings]
    ids = [f.id for f in res.findings]
    assert len(ids) == len(set(ids)) and all(ids)
    for fid in COMMON_GAPS:
        assert res.finding(fid).status is GAP, fid
    assert res.finding("bound_41_printed").status is CEX   # (41) lacks its factor ‖q̇‖²
    assert res.finding("bound_41").status is OK
    assert len(res.counterexamples) == COUNTEREXAMPLES[which]
    assert res.conclusion_refuted is (COUNTEREXAMPLES[which] > 0)
    assert {f.method for f in res.findings} <= {"symbolic", "rigorous", "sampled"}
    assert res.proof_holds is False           # V0 is not a function: a GAP in both


@pytest.mark.parametrize("which", ["certified_audit", "paper_audit"])
def test_v0_is_not_a_function_but_gravity_term_is_a_gradient(which, request):
    """The K_v line integral of (36) is path dependent (re-checked asymmetry); with length
    errors only and absolute angles Ĵ = J·diag(l̂_i/l_i), so Ĵ⁻ᵀg is a gradient."""
    a = request.getfixturevalue(which)
    res = a.result
    kv = res.finding("gradient_kv")
    assert kv.status is GAP
    assert kv.numbers["recheck_abs"] == pytest.approx(kv.numbers["sampled_abs"], rel=1e-9)
    assert kv.numbers["special_case_J_equals_Jhat_rel"] > 0.1     # not a gradient with Ĵ = J
    v0 = res.finding("v0_well_defined")
    assert v0.status is GAP and abs(v0.numbers["circulation"]) > 0
    ups = res.finding("gradient_ups")
    assert ups.status is OK and ups.numbers["sampled_rel"] < 1e-12
    true, est = a.config.kinematics.lengths, a.config.estimate.lengths
    assert ups.numbers["J_inv_Jhat_diagonal"] == pytest.approx([e / t for e, t in
                                                                zip(est, true)])
    assert res.finding("gradient_kp").status is OK       # K_p diagonal
    assert res.finding("gradient_psi").status is OK


@pytest.mark.parametrize("which", ["certified_audit", "paper_audit"])
def test_derivative_findings(which, request):
    res = request.getfixturevalue(which).result
    f38 = res.finding("derivative_38")
    assert f38.status is GAP and f38.method == "symbolic"
    assert f38.numbers["symbolic_V38_identity"] and f38.numbers["identity_residual_rel"] < 1e-9
    assert f38.numbers["max_abs_missing_cross"] > 0 and f38.numbers["max_abs_U_discrepancy"] > 0
    f39 = res.finding("derivative_39")
    assert f39.numbers["symbolic_psi_cancels"] and f39.numbers["max_abs_dVdot_dw"] < 1e-9
    assert res.finding("closed_loop_24").status is OK
    assert res.finding("bound_40").numbers["max_ratio"] <= 1
    f41 = res.finding("bound_41_printed")
    assert f41.status is CEX
    r = f41.numbers["r_star"]
    assert 0 < r <= 1 and f41.numbers["threshold_qd_norm"] == pytest.approx(1 / math.sqrt(r))
    assert f41.numbers["witness_ratio"] == pytest.approx(4.0, rel=1e-9)
    assert np.linalg.norm(f41.witness["qd"]) == pytest.approx(2 / math.sqrt(r), rel=1e-12)
    assert res.finding("bound_41").status is OK
    assert [v.step for v in res.bound_violations] == ["(41)"]


# ----------------------------------------------------------------------- certified example
def test_certified_example_has_no_counterexample(certified_audit):
    """The design is CERTIFIED and the falsification search finds no state with V̇ > 0 or
    V ≤ 0 (sampled: evidence, not proof), so the verdict policy leaves it alone."""
    a = certified_audit
    assert a.verification.verdict is Verdict.CERTIFIED
    res = a.result
    assert res.counterexamples == () and not res.conclusion_refuted
    for fid in ("vdot_43_G", "vdot_43_path"):
        f = res.finding(fid)
        assert f.status is OK
        assert f.numbers["max_lambda_Q"] < 0 and f.numbers["max_sup_Vdot_over_dq2"] < 0
    assert res.finding("v_positive_35").numbers["min_V0_over_dq2"] > 0
    for fid in ("bound_42_G", "bound_42_path"):
        assert res.finding(fid).numbers["max_normalised_excess"] < 0


def test_certified_w0_and_the_u_discrepancy(certified_audit):
    """w_0 of (27) in the linear zone of s_I (ρ_I = 1): w_0 = −K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e); the
    printed U̇ exceeds Ψᵀ K_I ẇ by q̇ᵀ(J − Ĵ)ᵀK_IΨ, non-zero since Ĵ ≠ J."""
    res = certified_audit.result
    q_e = np.asarray(res.settings["q_e"])
    c_e = np.linalg.solve(_light_J(q_e, 0.51, 0.39).T, _light_g(q_e))
    w0 = -c_e / 10.0
    f30 = res.finding("u_positive_30")
    assert f30.status is OK and f30.numbers["w0"] == pytest.approx(w0, rel=1e-9)
    f38 = res.finding("derivative_38")
    st = f38.witness
    q, qd, w = (np.asarray(st[k]) for k in ("q", "qd", "w"))
    dJ = _light_J(q) - _light_J(q, 0.51, 0.39)
    psi = _clip(w, 2.0) + c_e / 10.0
    expected = float(qd @ dJ.T @ (10.0 * psi))
    assert expected != 0
    assert f38.numbers["max_abs_U_discrepancy"] == pytest.approx(abs(expected), rel=1e-9)


def test_certified_alpha_and_T_s_findings(certified_audit):
    """(33) as printed is what the certificate proved (its rigorous margin is below every
    sampled value); with the α that (36) implies it is still positive. Ω never leaves the
    linear zone of s (|x̃_i| < ε = 0.3 on a dense grid), so T_s = diag(ρ) on Ω."""
    a = certified_audit
    f = a.result.finding("alpha_37")
    assert f.status is GAP
    margin33 = next(c for c in a.verification.conditions if c.equation == "(33)").margin
    assert f.numbers["printed_33_min_lambda"] >= margin33 * (1 - 1e-9)
    assert 0 < f.numbers["corrected_33_min_lambda"] < f.numbers["printed_33_min_lambda"]
    assert f.numbers["corrected_33_lambda_min_rigorous_lower_at_witness"] == pytest.approx(
        f.numbers["corrected_33_min_lambda"], rel=1e-9)
    t = a.result.finding("ts_zero_33")
    assert t.status is OK and t.numbers["fraction_of_Omega_saturated"] == 0
    assert t.numbers["worst_partial_pattern_min_lambda_sym_37"] < 0   # indefinite if it did
    g = np.linspace(0, 1, 121)
    Q = np.stack(np.meshgrid(0.6 + 0.6 * g, 0.6 * g, indexing="ij")).reshape(2, -1).T
    Q = Q[Q[:, 0] - Q[:, 1] >= 0.3]
    x = lambda q: np.array([0.5 * np.sin(q[:, 0]) + 0.4 * np.sin(q[:, 1]),
                            0.5 * np.cos(q[:, 0]) + 0.4 * np.cos(q[:, 1])])
    xt = x(Q) - x(np.asarray(a.result.settings["q_e"])[None])
    assert np.max(np.abs(xt)) < 0.3


def test_certified_simulations_decrease_v(certified_audit):
    sims = [f for f in certified_audit.result.findings if f.id.startswith("simulation_")]
    assert len(sims) == 2
    for f in sims:
        assert f.status is OK
        assert f.numbers["fraction_in_Omega"] == 1.0
        assert f.numbers["max_V_increase"] < 0 and f.numbers["max_dVdt_along_run"] < 0
        assert f.numbers["V_last_in_Omega"] < f.numbers["V_initial"]


# ------------------------------------------------------------------------------ paper Case 1
def test_paper_case_counterexamples_are_rechecked(paper_audit):
    """Case 1 is VIOLATED; the audit finds states with V̇ > 0 and V ≤ 0, each re-checked."""
    a = paper_audit
    assert a.verification.verdict is Verdict.VIOLATED
    kinds = {c.kind for c in a.result.counterexamples}
    assert kinds == {"V_dot_positive", "V_not_positive"}
    for c in a.result.counterexamples:
        assert c.value > 0 and c.recheck == "mpmath, 50 digits"
        assert a.verification.region.contains_point(c.state["q"])
    assert a.result.conclusion_refuted
    assert a.result.finding("law").status is OK      # (46) configured, (20) audited


def test_paper_case_unbounded_vdot_matches_the_certificate(paper_audit):
    """K_v − αηI is not positive definite (the certificate's (34) part FAILS): the q̇ Hessian
    of V̇ has a positive eigenvalue, so V̇ is unbounded above in q̇."""
    a = paper_audit
    cond = next(c for c in a.verification.conditions if c.equation == "(34): K_v − αηI > 0")
    assert cond.status is Status.FAILS
    f = a.result.finding("vdot_43_G")
    assert f.status is CEX and f.numbers["max_lambda_Q"] > 0


def test_paper_case_41_witness_by_closed_form(paper_audit):
    """|q̇ᵀCᵀĴ⁻¹s| with C(q, q̇)q̇ = 3.2 sin(q1 − q2)[q̇2², −q̇1²] and the printed Ĵ, against
    k_c ρ̄ ε̄ √2 ‖Ĵ⁻¹(q)‖ with ρ̄ = 20, ε̄ = 0.5 and k_c from the certificate."""
    a = paper_audit
    f = a.result.finding("bound_41_printed")
    q, qd = np.asarray(f.witness["q"]), np.asarray(f.witness["qd"])
    q_e = np.asarray(a.result.settings["q_e"])
    s = 20 * _clip(_paper_x(q) - _paper_x(q_e), 0.5)
    Cqd = 3.2 * math.sin(q[0] - q[1]) * np.array([qd[1] ** 2, -qd[0] ** 2])
    Jinv = np.linalg.inv(_paper_Jhat(q))
    lhs = abs(Cqd @ Jinv @ s)
    rhs = a.verification.constants["k_c"].upper * 20 * 0.5 * math.sqrt(2) * np.linalg.norm(
        Jinv, 2)
    assert f.numbers["witness_lhs"] == pytest.approx(lhs, rel=1e-9)
    assert f.numbers["witness_rhs"] == pytest.approx(rhs, rel=1e-9)
    assert lhs / rhs == pytest.approx(4.0, rel=1e-9)


def test_paper_case_u_discrepancy_and_missing_w0(paper_audit):
    """J − Ĵ = 0.1[[−cos q1, cos q2], [sin q1, −sin q2]]; Ψ = 3 sat(w; 5) + Ĵ⁻ᵀ(q_e)g(q_e)
    (K_I = I). The target s_I(w_0) = −Ĵ⁻ᵀ(q_e)g(q_e) exceeds ρ_I ε_I = 15 on both axes, so
    (27) has no solution ((28) fails) and U is unbounded below."""
    res = paper_audit.result
    q_e = np.asarray(res.settings["q_e"])
    c_e = np.linalg.solve(_paper_Jhat(q_e).T, _paper_g(q_e))
    f30 = res.finding("u_positive_30")
    assert f30.status is CEX
    assert f30.numbers["target_s_I_w0"] == pytest.approx(-c_e, rel=1e-9)
    assert np.all(np.abs(c_e) > 15) and f30.numbers["axes_without_w0"] == [1, 2]
    assert f30.numbers["U_at_witness"] < 0
    f38 = res.finding("derivative_38")
    q, qd, w = (np.asarray(f38.witness[k]) for k in ("q", "qd", "w"))
    dJ = 0.1 * np.array([[-math.cos(q[0]), math.cos(q[1])], [math.sin(q[0]), -math.sin(q[1])]])
    psi = 3 * _clip(w, 5.0) + c_e
    assert f38.numbers["max_abs_U_discrepancy"] == pytest.approx(abs(qd @ dJ.T @ psi), rel=1e-9)


def test_paper_case_saturates_inside_omega(paper_audit):
    """ε = 0.5 m: Ω (q1 − q2 ≥ 0.1) reaches |x̃_i| > ε, where T_s,ii = 0 and (37) > 0 fails."""
    res = paper_audit.result
    f = res.finding("ts_zero_33")
    assert f.status is GAP and 0 < f.numbers["fraction_of_Omega_saturated"] < 1
    q_e = np.asarray(res.settings["q_e"])
    corner = np.array([0.2, -0.3])      # a vertex of Ω
    assert np.max(np.abs(_paper_x(corner) - _paper_x(q_e))) > 0.5


def test_given_simulations_of_other_schemes_are_checked_only_at_their_states(certified_audit):
    """A run of another law (or with friction, disturbance, noise) says nothing about V's
    decrease under (20)/(21); the audit only evaluates the theorem's V̇ at its states."""
    from rnpid_verify.sim import SimOptions, simulate

    a = certified_audit
    run = simulate(a.model, a.config, "rnpid_simplified", "perturbed",
                   options=SimOptions(t_final=2.0))
    res = audit_with(a, simulations=[run], samples=200)
    (f,) = [g for g in res.findings if g.id.startswith("simulation_")]
    assert f.id == "simulation_rnpid_simplified_saturation_on_perturbed"
    assert "max_V_increase" not in f.numbers and "max_dVdt_along_run" not in f.numbers
    assert f.numbers["max_Vdot_path_theorem_loop"] < 0
    assert f.status is OK


def audit_with(a, **kw):
    from rnpid_verify.audit import audit

    return audit(a.config, a.model, a.verification, **kw)
