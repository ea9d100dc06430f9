"""Maps agree point by point with the certificate: by construction (both evaluate the
formulas of rnpid_verify.theorem1) and by value. Wherever the map decides a condition, the
certificate decides it the same way; margins of the closed-form conditions are the
certificate's; the map's (33) margin, a rigorous lower bound, never exceeds the value the
certificate attains."""

from __future__ import annotations

import numpy as np
import pytest

from rnpid_verify.certificate import Status, Verdict
from rnpid_verify.design import MapAxis, MapSpec, feasibility_map
from rnpid_verify.design.maps import map_ranges
from rnpid_verify.verify.certify import decide_conditions, verify
from rnpid_verify.verify.conditions import condition_33

CLOSED_FORM = ("28", "52", "34_damping", "34")


def _spec(ctx):
    r = map_ranges(ctx)
    return MapSpec("K_p, K_v", MapAxis.log("K_p", *r["K_p"], 24),
                   MapAxis.log("K_v", *r["K_v"], 24))


@pytest.fixture(scope="module")
def kpkv_map(certified_context):
    """With branch-and-bound refinement of (33) (the default budget)."""
    return feasibility_map(certified_context, _spec(certified_context))


@pytest.fixture(scope="module")
def kpkv_map_cheap(certified_context):
    """Cheap tests only."""
    return feasibility_map(certified_context, _spec(certified_context), exact_budget=0)


def _boundary_points(res, label, k=2):
    st = res.statuses[label]
    out = []
    for iy in range(st.shape[0]):
        ch = np.where(st[iy, 1:] != st[iy, :-1])[0]
        if len(ch):
            out += [(iy, int(ch[0])), (iy, int(ch[0]) + 1)]
        if len(out) >= 2 * k:
            break
    return out


@pytest.fixture(scope="module")
def kpki_map(certified_context):
    """K_p and K_I leave every workspace constant as it is (μ̄, η, λ̄ do not depend on them),
    so the certificate at a map point is decide_conditions with the context's constants."""
    return feasibility_map(certified_context, MapSpec(
        "K_p, K_I", MapAxis.log("K_p", 5.0, 2000.0, 15), MapAxis.log("K_I", 0.5, 200.0, 9)))


def test_map_and_certificate_agree_at_random_design_points(certified_context, kpki_map):
    ctx, res = certified_context, kpki_map
    rng = np.random.default_rng(3)
    ny, nx = res.certified.shape
    points = [(int(i), int(j)) for i, j in zip(rng.integers(0, ny, 5), rng.integers(0, nx, 5))]
    points += _boundary_points(res, "34", k=1) + _boundary_points(res, "28", k=1)
    decided = 0
    for iy, ix in points:
        cfg = ctx.config_at(K_p=float(res.x[ix]), K_I=float(res.y[iy]))
        cert = {c.id: c for c in decide_conditions(cfg, ctx.model, ctx.quantities, ctx.region,
                                                   ctx.equilibrium, ctx.constants)}
        assert set(cert) | {"assumption_1"} == set(res.statuses)
        for cid, c in cert.items():
            s = res.statuses[cid][iy, ix]
            if s != Status.INCONCLUSIVE.value:
                decided += 1
                assert s == c.status.value, (cid, res.x[ix], res.y[iy])
            if cid in CLOSED_FORM and c.margin is not None:
                assert res.margins[cid][iy, ix] == pytest.approx(c.margin, rel=1e-6, abs=1e-9)
        assert res.margins["33"][iy, ix] <= cert["33"].margin_attained * (1 + 1e-9) + 1e-9
    assert decided >= 0.9 * len(points) * len(CLOSED_FORM)


@pytest.mark.slow
def test_map_agrees_with_full_certificates(certified_context, kpkv_map):
    ctx, res = certified_context, kpkv_map
    rng = np.random.default_rng(11)
    ny, nx = res.certified.shape
    points = [(int(i), int(j)) for i, j in zip(rng.integers(0, ny, 4), rng.integers(0, nx, 4))]
    points += _boundary_points(res, "33") + _boundary_points(res, "34")
    decided = 0
    for iy, ix in points:
        cfg = ctx.config_at(K_p=float(res.x[ix]), K_v=float(res.y[iy]))
        v = verify(cfg, ctx.model, list(ctx.checks))
        cert = {c.id: c for c in v.conditions}
        for lab, st in res.statuses.items():
            if lab not in cert:
                continue
            s = st[iy, ix]
            if s != Status.INCONCLUSIVE.value:
                decided += 1
                assert s == cert[lab].status.value, (lab, res.x[ix], res.y[iy])
            if lab in CLOSED_FORM and cert[lab].margin is not None:
                assert res.margins[lab][iy, ix] == pytest.approx(cert[lab].margin, rel=1e-6,
                                                                 abs=1e-9)
        if res.certified[iy, ix]:
            assert v.verdict is Verdict.CERTIFIED
        if any(st[iy, ix] == "FAILS" for st in res.statuses.values()):
            assert v.verdict is Verdict.VIOLATED
        # the map's (33) margin is a lower bound of inf λ_min(Q): below what is attained
        assert res.margins["33"][iy, ix] <= cert["33"].margin_attained * (1 + 1e-9) + 1e-9
    assert decided >= 0.9 * len(points) * len(CLOSED_FORM)


def test_33_lower_bound_is_below_the_attained_value(certified_context, kpkv_map_cheap):
    """Points on both sides of the (33) boundary (condition_33 alone, not a full
    certificate): where the map decides, its status is the certificate's, and its margin is
    a lower bound of what the certificate attains. The map must decide both points."""
    ctx, res = certified_context, kpkv_map_cheap
    pts = _boundary_points(res, "33", k=1)
    assert len(pts) == 2
    for iy, ix in pts:
        s = res.statuses["33"][iy, ix]
        assert s != "INCONCLUSIVE", (res.x[ix], res.y[iy])
        cfg = ctx.config_at(K_p=float(res.x[ix]), K_v=float(res.y[iy]))
        r = condition_33(cfg, ctx.model, ctx.quantities, ctx.region, ctx.q_e,
                         ctx.constants["mu_bar"])
        assert s == r.status.value
        assert res.margins["33"][iy, ix] <= r.margin_attained + 1e-9


VARIANTS = {
    "diagonal": {"K_p": [100.0, 80.0], "K_v": [30.0, 20.0], "rho": [10.0, 8.0]},
    "full": {"K_p": [[100.0, 10.0], [10.0, 80.0]], "K_v": [[30.0, 2.0], [2.0, 20.0]],
             "rho": 10.0},
}


@pytest.mark.slow
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_diagonal_and_full_gains_agree_with_full_certificates(variant):
    """Non-scalar gains and per-axis ρ: (34) per axis or by the sufficient/necessary pair,
    (33) by the Weyl split with branch-and-bound refinement."""
    import copy

    from rnpid_verify.config import parse_config
    from rnpid_verify.design import MapContext
    from tests.conftest import load_example_dict

    data = copy.deepcopy(load_example_dict("certified_two_link.toml"))
    v = VARIANTS[variant]
    data["controller"].update(K_p=v["K_p"], K_v=v["K_v"])
    data["controller"]["s"]["rho"] = v["rho"]
    ctx = MapContext.build(parse_config(data))
    res = feasibility_map(ctx, MapSpec("g", MapAxis.log("K_p", 10.0, 200.0, 8),
                                       MapAxis.log("K_v", 0.5, 100.0, 8)))
    for iy, ix in [(2, 3), (5, 6), (4, 1)]:
        cfg = ctx.config_at(K_p=float(res.x[ix]), K_v=float(res.y[iy]))
        ver = verify(cfg, ctx.model, list(ctx.checks))
        cert = {c.id: c for c in ver.conditions}
        for lab, st in res.statuses.items():
            if lab in cert and st[iy, ix] != "INCONCLUSIVE":
                assert st[iy, ix] == cert[lab].status.value, (variant, lab)
        assert res.certified[iy, ix] == (ver.verdict is Verdict.CERTIFIED)
