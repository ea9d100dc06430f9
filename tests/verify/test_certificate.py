"""pytest checks of the stability certificates (issue: verification engine).

Closed forms come from the paper's Section 4 matrices; soundness is checked against dense
samples of each quantity over Ω; the example designs must get the verdicts they claim.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rnpid_verify.certificate import ConstantBound, Status, Verdict
from rnpid_verify.config import parse_config
from rnpid_verify.derivations.checks import model_checks
from rnpid_verify.derivations.codegen import to_numpy
from rnpid_verify.derivations.model import build_model
from rnpid_verify.verify.certify import verdict_of, verify
from rnpid_verify.verify.conditions import condition_34
from tests.conftest import load_example_dict


def _verify(data: dict):
    config = parse_config(data)
    model = build_model(config)
    checks = model_checks(model, list(zip(config.workspace.q_lower, config.workspace.q_upper)))
    return config, model, verify(config, model, checks)


@pytest.fixture(scope="module")
def paper1():
    return _verify(load_example_dict("paper_case1.toml"))


@pytest.fixture(scope="module")
def certified():
    return _verify(load_example_dict("certified_two_link.toml"))


def _dense_grid(config, region, k=120):
    lo, hi = region.box.lower, region.box.upper
    axes = [np.linspace(a, b, k) for a, b in zip(lo, hi)]
    Z = np.stack(np.meshgrid(*axes, indexing="ij")).reshape(len(lo), -1).T
    return Z[region.feasible_mask(Z)]


def _norms(fn, Z):
    vals = fn(*Z.T)
    vals = vals.reshape(vals.shape[0], -1, Z.shape[0]) if vals.ndim == 3 else \
        vals.reshape(vals.shape[0], 1, Z.shape[0])
    return np.array([np.linalg.norm(vals[:, :, k], 2) for k in range(Z.shape[0])])


# --- closed forms of Section 4 -----------------------------------------------------------
def test_closed_forms_of_the_paper_arm(paper1):
    """For the printed M and the Christoffel C of Section 4 on Ω (q1 − q2 ∈ [0.1, 1.9]):
    C(q, v)v = 3.2 sin(q1 − q2)[v2², −v1²] gives k_c = 3.2 max|sin(q1 − q2)| = 3.2;
    eig M = 4.8 ± sqrt(1.6² + 3.2² cos²(q1 − q2)), extreme at q1 − q2 = 0.1;
    J − Ĵ = 0.1[[−cos q1, cos q2], [sin q1, −sin q2]] gives p = 0.1 sqrt(1 + max|cos(q1 − q2)|)."""
    _, _, v = paper1
    c = v.constants
    r = math.sqrt(1.6**2 + 3.2**2 * math.cos(0.1) ** 2)
    expected = {
        "k_c": 3.2,
        "lambda_max_M": 4.8 + r,
        "p": 0.1 * math.sqrt(1 + math.cos(0.1)),
    }
    for name, value in expected.items():
        assert c[name].lower <= value * (1 + 1e-12) and value <= c[name].upper, name
        assert c[name].gap <= 1e-3 + 1e-12, name
    lam_min = 4.8 - r
    assert c["lambda_min_M"].lower <= lam_min <= c["lambda_min_M"].upper


def test_paper_case1_equilibrium(paper1):
    # x_d = [1.2 0.9] on the branch q2 < q1: σ = atan2(1.2, 0.9), δ = acos(1.5 / 1.6).
    _, _, v = paper1
    sigma, delta = math.atan2(1.2, 0.9), math.acos(1.5 / 1.6)
    np.testing.assert_allclose(v.equilibrium.center, [sigma + delta, sigma - delta], atol=1e-12)
    assert all(b.contains(x) for b, x in zip(v.equilibrium.balls, v.equilibrium.center))


def test_paper_case1_verdict_and_the_reasons(paper1):
    config, _, v = paper1
    assert v.verdict is Verdict.VIOLATED
    # (28): |K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e)| per axis against m_I ε_I = 3·5 = 15 (K_I = I). By hand:
    # Ĵ(q_e) of Section 4 and g(q_e) = [78.4 sin q_e1, 4 sin q_e2].
    qe = v.equilibrium.center
    Jh = np.array([[0.9 * math.cos(qe[0]), 0.7 * math.cos(qe[1])],
                   [-0.9 * math.sin(qe[0]), -0.7 * math.sin(qe[1])]])
    level = np.abs(np.linalg.solve(Jh.T, [78.4 * math.sin(qe[0]), 4 * math.sin(qe[1])]))
    c28 = v.condition("28")
    assert c28.status is Status.FAILS
    np.testing.assert_allclose(c28.required, level, rtol=1e-9)
    assert c28.actual == [15.0, 15.0]
    assert c28.ratio == pytest.approx(15.0 / level.max(), rel=1e-9)
    # K_v − αηI > 0: αη ≈ 3072 against λ_min(K_v) = 30, ratio below 1 %.
    damp = v.condition("34_damping")
    assert damp.status is Status.FAILS and damp.actual == 30.0
    assert damp.required == pytest.approx(2.0 * v.constants["eta"].upper, rel=1e-12)
    assert damp.ratio == pytest.approx(30.0 / damp.required)
    # (34): no p ≥ 0 works (K_p = 3 < μ̄), so the largest certifiable p is 0.
    c34 = v.condition("34")
    assert c34.status is Status.FAILS and c34.actual == 0.0 and c34.ratio == 0.0
    assert c34.required == v.constants["p"].upper
    assert v.condition("33").required == v.constants["mu_bar"].upper


def test_paper_case1_summary_names_mu_bar_and_K_p(paper1):
    from rnpid_verify import explain

    config, _, v = paper1
    lines = explain.summary(v.conditions, v.constants, 3.0)
    mu = explain.fmt(v.constants["mu_bar"].upper)
    assert mu == "288"
    assert any(f"K_p = 3 must exceed μ̄ ≈ {mu} (96×)" in line for line in lines)
    assert len(lines) == sum(c.status is not Status.HOLDS for c in v.conditions)


def test_paper_case1_lists_q_e_and_the_mirror_configuration(paper1):
    """x(q) = x_d with l1 = l2 = 0.8 m: q = (σ ± δ, σ ∓ δ), σ = atan2(1.2, 0.9),
    δ = acos(1.5/1.6); q_e on the branch q2 < q1 lies in Ω, the mirror does not."""
    _, _, v = paper1
    sols = v.assumption("unique_equilibrium").data["solutions"]
    sigma, delta = math.atan2(1.2, 0.9), math.acos(1.5 / 1.6)
    by_role = {s["role"]: s for s in sols}
    assert set(by_role) == {"q_e", "mirror"}
    np.testing.assert_allclose(by_role["q_e"]["q"], [sigma + delta, sigma - delta], atol=1e-9)
    np.testing.assert_allclose(by_role["mirror"]["q"], [sigma - delta, sigma + delta],
                               atol=1e-9)
    assert by_role["q_e"]["in_workspace"] and not by_role["mirror"]["in_workspace"]
    assert all(s["isolated"] for s in sols)


def test_an_invalid_model_gives_inconclusive_not_violated():
    """The printed C of Section 4 fails (7); with C_source = "printed" the model the proof
    assumes is invalid: neither VIOLATED nor CERTIFIED."""
    data = load_example_dict("paper_case1.toml")
    data["arm"]["C_source"] = "printed"
    data["verify"]["relative_tolerance"] = 1e-2
    _, _, v = _verify(data)
    props = v.assumption("model_properties")
    assert props.status is Status.FAILS
    assert v.verdict is Verdict.INCONCLUSIVE
    assert v.verdict_reason.startswith("the model itself is invalid")
    assert any(c.status is Status.FAILS for c in v.conditions)  # it would be VIOLATED


def test_a_printed_jacobian_is_the_one_certified_when_selected(paper_case1_dict):
    d = paper_case1_dict
    d["estimate"]["jacobian_printed"] = [["0.95*cos(q1)", "0.7*cos(q2)"],
                                         ["-0.95*sin(q1)", "-0.7*sin(q2)"]]
    d["estimate"]["jacobian_source"] = "printed"
    config = parse_config(d)
    model = build_model(config)
    q1, q2 = model.q
    assert sp.simplify(model.Jhat[0, 0] - sp.Rational(95, 100) * sp.cos(q1)) == 0
    assert sp.simplify(model.Jhat_derived[0, 0] - sp.Rational(9, 10) * sp.cos(q1)) == 0
    checks = {c.id: c for c in model_checks(model, [(0.2, 1.6), (-0.3, 0.9)])}
    assert checks["Jhat_printed_matches"].status.value == "FAIL"
    with pytest.raises(Exception, match="jacobian_source"):
        d["estimate"].pop("jacobian_printed")
        parse_config(d)


# --- soundness: rigorous bounds dominate dense samples, lower values are attained ---------
SAMPLED = {
    "p": lambda q: q.jacobian_error,
    "sup_norm_Jhat_inv": lambda q: q.Jhat_inv,
    "sup_norm_Jhat_invT_M": lambda q: q.Jhat_invT_M,
}


@pytest.mark.parametrize("name", sorted(SAMPLED))
def test_upper_dominates_dense_sample_and_lower_is_attained(certified, name):
    config, model, v = certified
    expr = SAMPLED[name](v.quantities)
    fn = to_numpy(model.q, expr)
    Z = _dense_grid(config, v.region)
    sample_max = _norms(fn, Z).max()
    c = v.constants[name]
    assert c.rigorous and c.upper >= sample_max
    at_witness = _norms(fn, np.array([c.witness_q]))[0]
    assert at_witness == pytest.approx(c.lower, rel=1e-9)
    assert v.region.contains_point(c.witness_q)


def test_mu_bar_dominates_samples_near_and_far_from_q_e(certified):
    config, model, v = certified
    qe = v.equilibrium.center
    subs = dict(zip(v.quantities.qe, map(sp.Rational, qe)))
    ups = to_numpy(model.q, v.quantities.upsilon.subs(subs))
    xerr = to_numpy(model.q, v.quantities.x_error.subs(subs))
    from rnpid_verify.derivations.shaping import ShapingFunction

    s = ShapingFunction.from_config(config.shaping("s"))
    Z = np.vstack([_dense_grid(config, v.region, 80),
                   qe + 1e-4 * np.random.default_rng(1).standard_normal((400, 2))])
    Z = Z[v.region.feasible_mask(Z)]
    U, X = ups(*Z.T).reshape(2, -1), xerr(*Z.T).reshape(2, -1)
    ratio = np.linalg.norm(U, axis=0) / np.linalg.norm(s.values(X), axis=0)
    assert np.nanmax(ratio) <= v.constants["mu_bar"].upper


@pytest.mark.slow
def test_three_link_constants_close_the_gap_at_the_default_budget():
    """On the three-joint example (a three-dimensional Ω, a Jacobian near its straight-elbow
    singularity at q2 = 0.1) every supremum reaches the 1e-3 gap within the default box
    budget, and each upper bound dominates a dense sample of its quantity, the ratios k_g,
    k_j and μ̄ also close to q_e (about 75 s)."""
    config, model, v = _verify(load_example_dict("three_link.toml"))
    assert config.verify.box_budget == 20000  # the default
    for name, c in v.constants.items():
        if name == "p" and config.estimate.p != "derive":
            continue
        assert c.rigorous and c.gap is not None and c.gap <= 1e-3, (name, c.gap, c.detail)
        assert "budget" not in c.detail, name
    qe = v.equilibrium.center
    subs = dict(zip(v.quantities.qe, map(sp.Rational, qe)))
    rng = np.random.default_rng(3)
    Z = np.vstack([_dense_grid(config, v.region, 30), v.region.box.sample(20000, rng),
                   qe + 1e-3 * rng.standard_normal((2000, 3))])
    Z = Z[v.region.feasible_mask(Z)]
    for name, expr in SAMPLED.items():
        assert _norms(to_numpy(model.q, expr(v.quantities)), Z).max() <= v.constants[name].upper
    from rnpid_verify.derivations.shaping import ShapingFunction

    s = ShapingFunction.from_config(config.shaping("s"))
    for name, N, shaped in (("k_g", v.quantities.gravity_term, False),
                            ("k_j", v.quantities.jacobian_term, False),
                            ("mu_bar", v.quantities.upsilon, True)):
        fU = to_numpy(model.q, N.subs(subs))
        fX = to_numpy(model.q, v.quantities.x_error.subs(subs))

        def ratio(Q, fU=fU, fX=fX, shaped=shaped):
            U, X = fU(*Q.T).reshape(3, -1), fX(*Q.T).reshape(3, -1)
            return np.linalg.norm(U, axis=0) / np.linalg.norm(s.values(X) if shaped else X,
                                                              axis=0)

        c = v.constants[name]
        assert np.nanmax(ratio(Z)) <= c.upper, name
        assert ratio(np.array([c.witness_q]))[0] == pytest.approx(c.lower, rel=1e-9), name


# --- monotonicity ------------------------------------------------------------------------
@settings(max_examples=30)
@given(name=st.sampled_from(["p", "mu_bar", "sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "eta"]),
       factor=st.floats(1.0, 50.0))
def test_raising_a_constant_never_certifies(certified, name, factor):
    config, _, v = certified
    before = condition_34(config, v.constants)
    raised = dict(v.constants)
    c = raised[name]
    raised[name] = dataclasses.replace(c, upper=c.upper * factor)
    after = condition_34(config, raised)
    for b, a in zip(before, after):
        if b.status is not Status.HOLDS:
            assert a.status is not Status.HOLDS
        if a.margin is not None and b.margin is not None:
            assert a.margin <= b.margin + 1e-12


def test_raising_p_in_the_config_never_certifies():
    data = load_example_dict("certified_two_link.toml")
    data["estimate"]["p"] = 5.0
    _, _, v = _verify(data)
    assert v.verdict is not Verdict.CERTIFIED
    assert v.condition("34").status is Status.FAILS


def test_verdict_rules():
    from rnpid_verify.certificate import AssumptionResult, ConditionResult

    holds = ConditionResult("(34)", Status.HOLDS, 1.0, None, "")
    fails = ConditionResult("(33)", Status.FAILS, -1.0, None, "")
    unk = ConditionResult("(28)", Status.INCONCLUSIVE, None, None, "")
    a = [AssumptionResult("A1", Status.HOLDS, "")]
    assert verdict_of(a, [holds]) is Verdict.CERTIFIED
    assert verdict_of(a, [holds, unk]) is Verdict.INCONCLUSIVE
    assert verdict_of(a, [holds, unk, fails]) is Verdict.VIOLATED
    assert verdict_of([], []) is Verdict.INCONCLUSIVE


# --- the example designs -----------------------------------------------------------------
def test_certified_example_is_certified_with_positive_margins(certified):
    _, _, v = certified
    assert v.verdict is Verdict.CERTIFIED
    assert all(a.status is Status.HOLDS for a in v.assumptions)
    for c in v.conditions:
        assert c.status is Status.HOLDS
        assert c.margin is None or c.margin > 0, c.id
        assert c.ratio is None or c.ratio > 1, c.id      # ratio > 1 exactly where it holds
    assert v.condition("34").actual > v.condition("34").required   # p_max above p
    assert all(b.rigorous for k, b in v.constants.items())


def test_violated_example_is_not_certified():
    _, _, v = _verify(load_example_dict("violated_two_link.toml"))
    assert v.verdict is Verdict.VIOLATED
    assert v.condition("34").status is Status.FAILS


def test_workspace_through_a_singularity_has_no_finite_supremum():
    data = load_example_dict("certified_two_link.toml")
    data["workspace"] = {"q_lower": [0.0, 0.0], "q_upper": [1.2, 0.6]}  # contains q1 = q2
    _, _, v = _verify(data)
    assert v.assumption("Jhat_nonsingular").status in (Status.FAILS, Status.INCONCLUSIVE)
    assert v.verdict is not Verdict.CERTIFIED
    assert all(c.upper is None for c in v.constants.values())


def test_constant_bounds_are_consistent(certified):
    for name, c in certified[2].constants.items():
        assert isinstance(c, ConstantBound)
        if c.upper is not None and c.lower is not None:
            assert c.lower <= c.upper, name


# --- soundness on random sub-boxes of the workspace (hypothesis) ---------------------------
@settings(max_examples=12, deadline=None)
@given(lo=st.tuples(st.floats(0.2, 1.4), st.floats(-0.3, 0.7)),
       size=st.tuples(st.floats(0.02, 0.6), st.floats(0.02, 0.6)),
       name=st.sampled_from(["p", "sup_norm_Jhat_T", "lambda_max_M", "k_g_bar"]))
def test_constants_on_random_sub_boxes_dominate_samples(paper1, lo, size, name):
    from rnpid_verify.verify.boxes import Box, Region
    from rnpid_verify.verify.constants import ConstantsEngine

    config, model, v = paper1
    lower = np.array(lo)
    upper = np.minimum(lower + np.array(size), [1.6, 0.9])
    region = Region(Box(lower, upper), model.q, v.region.constraints)
    Z = np.random.default_rng(0).uniform(lower, upper, (4000, 2))
    Z = Z[region.feasible_mask(Z)]
    assume(len(Z) > 0)
    engine = ConstantsEngine(config, model, v.quantities, region, v.equilibrium.center)
    c = engine.get(name)
    exprs = {"p": v.quantities.jacobian_error, "sup_norm_Jhat_T": model.Jhat.T,
             "lambda_max_M": model.M,
             "k_g_bar": v.quantities.gravity_term.subs(
                 dict(zip(v.quantities.qe, map(sp.Rational, v.equilibrium.center))))}
    fn = to_numpy(model.q, exprs[name])
    if name == "lambda_max_M":
        vals = fn(*Z.T)
        samples = np.linalg.eigvalsh(np.moveaxis(vals, -1, 0)).max(axis=1)
    else:
        samples = _norms(fn, Z)
    assert c.upper is not None and c.upper >= samples.max()
    assert c.lower <= c.upper
