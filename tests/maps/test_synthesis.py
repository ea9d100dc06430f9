"""Gain synthesis by SDP on the certified two-link example: the candidate satisfies the
LMIs it was built from, (34) holds for it by the certificate's own condition_34, the
largest-p bisection brackets a feasibility switch below Remark 5's limit, and (slow) the
rigorous re-verification certifies the candidate."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rnpid_verify.certificate import ConstantBound, Status, Verdict
from rnpid_verify.design.synthesis import (
    SynthesisStatus,
    largest_feasible_p,
    synthesize_gains,
)
from rnpid_verify.verify.conditions import condition_34
from rnpid_verify.verify.constants import compose_eta


@pytest.fixture(scope="module")
def scalar_candidate(certified_context):
    return synthesize_gains(certified_context, structure="scalar", reverify=False)


def _constants_for(ctx, K_v_scale: float, p: float | None = None):
    """The context's constants with λ̄ scaled to K_v = K_v_scale·I (λ̄ is linear in a scalar
    K_v; the config's K_v is 30·I) and, optionally, a given p."""
    c = dict(ctx.constants)
    lam = c["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"]
    f = K_v_scale / 30.0
    c["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"] = dataclasses.replace(
        lam, upper=lam.upper * f * (1 + 1e-15), lower=lam.lower * f * (1 - 1e-15))
    if p is not None:
        c["p"] = ConstantBound(p, p, None, "given", True)
    return c


def test_scalar_candidate_meets_its_lmis(certified_context, scalar_candidate):
    r = scalar_candidate
    assert r.status is SynthesisStatus.FEASIBLE and r.solver in ("CLARABEL", "SCS")
    Kp, Kv = r.K_p, r.K_v
    assert np.allclose(Kp, Kp[0, 0] * np.eye(2)) and np.allclose(Kv, Kv[0, 0] * np.eye(2))
    mu = certified_context.constants["mu_bar"].upper
    assert Kp[0, 0] > mu  # (34) needs K_p − μ̄I > 0
    assert r.lmi_margins["(33) at samples, λ_min"] > 0
    assert r.lmi_margins["(34) λ_min(R)/2"] > 0
    assert r.cost_value == pytest.approx(max(Kp[0, 0], Kv[0, 0]), rel=1e-5)
    assert len(r.samples) > 100 and certified_context.region.feasible_mask(r.samples).all()


def test_candidate_passes_the_certificates_condition_34(certified_context, scalar_candidate):
    """(34) depends on the gains only through λ_M{K_p}, λ̄ and the matrices themselves; with
    the workspace constants of the certificate it holds for the SDP's gains."""
    r = scalar_candidate
    kv = float(r.K_v[0, 0])
    cfg = r.config
    c = _constants_for(certified_context, kv)
    c["eta"] = compose_eta(cfg, c)
    res = condition_34(cfg, c)
    assert all(x.status is Status.HOLDS for x in res), [x.detail for x in res]
    # the minimal cost sits on (34): its margin is the LMI margin m34/2, not more
    assert res[1].margin == pytest.approx(r.lmi_margins["(34) λ_min(R)/2"], rel=1e-2)


def test_a_cheaper_cost_is_not_feasible(certified_context, scalar_candidate):
    """Minimality: capping both gains 1 % below the optimum makes the SDP infeasible."""
    cap = 0.99 * scalar_candidate.cost_value
    r = synthesize_gains(certified_context, structure="scalar", gain_cap=cap, reverify=False)
    assert r.status is SynthesisStatus.INFEASIBLE


def test_largest_p_brackets_the_feasibility_switch(certified_context):
    ctx = certified_context
    L = largest_feasible_p(ctx, structure="scalar", gain_cap=(200.0, 400.0), rel_tol=1e-3,
                           grid=6)
    assert L.status is SynthesisStatus.FEASIBLE
    assert 0 < L.p_max < L.p_infeasible <= L.p_max * (1 + 2e-3)
    assert L.p_max > ctx.p_config.upper  # the example's p is well inside
    # Remark 5: for scalar gains no p ≥ 1/sup‖Ĵ⁻¹‖ is feasible, whatever the gains
    assert L.p_max < 1.0 / ctx.constants["sup_norm_Jhat_inv"].lower
    # the bisection saw a monotone switch
    feas = sorted((p, st == "FEASIBLE") for p, st in L.history)
    switch = [p for (p, f), (q, g) in zip(feas, feas[1:]) if f != g]
    assert len(switch) == 1
    # the gains at p_max pass the certificate's (34) at that p
    cand = L.candidate
    assert cand.status is SynthesisStatus.FEASIBLE
    c = _constants_for(ctx, float(cand.K_v[0, 0]), p=L.p_max)
    c["eta"] = compose_eta(cand.config, c)
    assert all(x.status is Status.HOLDS for x in condition_34(cand.config, c))
    # larger gain caps allow a larger p (Remark 5: gains grow as p approaches its limit)
    L2 = largest_feasible_p(ctx, structure="scalar", gain_cap=(800.0, 1600.0), rel_tol=1e-2,
                            grid=6)
    assert L2.p_max > L.p_max


def test_unsupported_reading_is_a_status(certified_context):
    cfg = certified_context.config
    tanh = cfg.model_copy(update={"controller": cfg.controller.model_copy(update={
        "s": cfg.controller.s.model_copy(update={"shape": "tanh"})})})
    ctx = dataclasses.replace(certified_context, config=tanh, cache={})
    r = synthesize_gains(ctx, reverify=False)
    assert r.status is SynthesisStatus.UNSUPPORTED and "saturation" in r.message


@pytest.mark.slow
@pytest.mark.parametrize("structure", ["diagonal", "full"])
def test_sdp_candidate_is_certified_by_the_rigorous_engine(certified_context, structure):
    r = synthesize_gains(certified_context, structure=structure, reverify=True)
    assert r.status is SynthesisStatus.FEASIBLE
    assert r.verification is not None
    assert r.verdict is Verdict.CERTIFIED, r.message
    assert all(c.status is Status.HOLDS for c in r.verification.conditions)
    s = r.summary()
    assert s["verdict"] == "CERTIFIED" and len(s["conditions"]) == len(
        r.verification.conditions)
    assert math.isfinite(s["cost_value"])


@pytest.mark.parametrize("with_t", [False, True])
def test_the_vectorised_cone_is_the_lmi_at_every_sample(with_t):
    """The 2 × 2 sample constraints as one second-order cone give the optimum of one LMI per
    sample, written out independently, on a random problem (active constraints included)."""
    import cvxpy as cp

    from rnpid_verify.design.synthesis import _lmis_at_samples

    rng = np.random.default_rng(7)
    N, m = 40, 3
    A = rng.normal(size=(N, 2, 2, m))
    F = (A + np.swapaxes(A, 1, 2)) / 2
    F0 = np.eye(2) * 2.0 + 0.3 * rng.normal(size=(N, 2, 2))
    F0 = (F0 + np.swapaxes(F0, 1, 2)) / 2
    c = rng.normal(size=m)
    optima = []
    for form in ("cone", "lmi"):
        x, t = cp.Variable(m), cp.Variable()
        shift = t if with_t else None
        cons = [cp.abs(x) <= 3, t >= -1, t <= 1]
        if form == "cone":
            cons += _lmis_at_samples(F0, F, x, 0.25, shift)
        else:
            for k in range(N):
                Q = F0[k] + sum(x[j] * F[k, :, :, j] for j in range(m))
                Q = Q + (t if with_t else 0) * np.eye(2)
                cons.append((Q + Q.T) / 2 >> 0.25 * np.eye(2))
        prob = cp.Problem(cp.Minimize(c @ x + (t if with_t else 0)), cons)
        prob.solve(solver="CLARABEL")
        assert prob.status == cp.OPTIMAL
        optima.append(prob.value)
        Qs = F0 + np.einsum("kijm,m->kij", F, x.value) + (t.value if with_t else 0) * np.eye(2)
        assert np.linalg.eigvalsh(Qs)[:, 0].min() >= 0.25 - 1e-6
    assert optima[0] == pytest.approx(optima[1], rel=1e-6, abs=1e-7)
