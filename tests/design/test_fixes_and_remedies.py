"""The answers of the certificate to "what would have to change" (design/fixes.py,
design/remedies.py), checked against fresh certificates.

Every fix sets one parameter alone. Where that parameter leaves every workspace constant
unchanged (K_p, K_I, α, τ̄, ε_I: μ̄, η, λ̄ and p do not depend on them), a fresh certificate
recomputes exactly the same constants, so deciding the conditions with the run's constants
*is* the fresh certificate; the other parameters (K_v, ρ, ε, p) are checked with complete
fresh runs of ``verify`` (all of them under ``-m slow``).
"""

from __future__ import annotations

import pytest

from rnpid_verify import pipeline
from rnpid_verify.certificate import Status, Verdict
from rnpid_verify.config import parse_config
from rnpid_verify.design.fixes import SHORT
from rnpid_verify.design.remedies import apply_changes
from rnpid_verify.verify.certify import verify
from rnpid_verify.verify.conditions import (
    actuator_margin,
    condition_28,
    condition_33,
    condition_34,
    condition_48,
)
from tests.conftest import load_example_dict

CONSTANT_FREE = {"controller.K_p", "controller.K_I", "controller.alpha", "controller.tau_max",
                 "controller.s_I.eps"}


def _run(name: str):
    config = parse_config(load_example_dict(name))
    stages = pipeline.Stages(simulate=False, maps=False, audit=False, design=True,
                             stability=False)
    return pipeline.run(config, "test", stages=stages)


@pytest.fixture(scope="module")
def violated():
    return _run("violated_two_link.toml")


def _short(value, direction):
    f = 1 - SHORT if direction == "at least" else 1 + SHORT
    if isinstance(value, list):
        return [v * f for v in value]
    return value * f


def _status(run, fix, value, cid, fresh: bool) -> Status:
    cfg = apply_changes(run.config, {fix.parameter: value})
    ver = run.verification
    if fresh:
        conds = verify(cfg, run.model, list(ver.model_checks)).conditions
        return next(c for c in conds if c.id == cid).status
    # the constants do not move: the certificate's own decision of that one condition
    if cid == "33":
        return condition_33(cfg, run.model, ver.quantities, ver.region, ver.equilibrium.center,
                            ver.constants["mu_bar"]).status
    if cid in ("34", "34_damping"):
        return next(c for c in condition_34(cfg, ver.constants) if c.id == cid).status
    if cid in ("52", "53"):
        return actuator_margin(cfg, run.model, ver.equilibrium.balls).status
    return (condition_28 if cid == "28" else condition_48)(cfg, run.model,
                                                           ver.equilibrium.balls).status


def _fixes(run):
    return [(c.id, f) for c in run.certificate.conditions for f in c.fixes
            if f.needed is not None and f.parameter != "workspace"]


def test_every_condition_has_a_fix_per_parameter(violated):
    from rnpid_verify import theorem1 as t1

    for c in violated.certificate.conditions:
        assert [f.parameter for f in c.fixes] == list(t1.spec(c.id).parameter_keys), c.id
        for f in c.fixes:
            assert f.reason, (c.id, f.parameter)
            if f.needed is None:
                assert not f.tight


def test_the_violated_design_is_fixed_by_raising_K_p(violated):
    """K_p = 10 against μ̄ ≈ 26: (34) holds with K_p alone above about 27.6."""
    c34 = violated.certificate.condition("34")
    assert c34.status is Status.FAILS
    kp = next(f for f in c34.fixes if f.parameter == "controller.K_p")
    assert kp.direction == "at least" and kp.tight and 26 < kp.needed < 30
    assert any("K_p = 10" in line and "μ̄" in line for line in violated.certificate.summary)


def test_constant_free_fixes_hold_and_are_tight(violated):
    checked = 0
    for cid, f in _fixes(violated):
        if f.parameter not in CONSTANT_FREE:
            continue
        assert _status(violated, f, f.needed, cid, fresh=False) is Status.HOLDS, (cid, f)
        if f.tight:
            assert _status(violated, f, _short(f.needed, f.direction), cid, fresh=False) \
                is not Status.HOLDS, (cid, f)
        checked += 1
    assert checked >= 6


@pytest.mark.parametrize("cid, parameter", [
    ("34", "controller.s.rho"),
    pytest.param("34_damping", "estimate.p", marks=pytest.mark.slow)])
def test_a_fix_that_moves_the_constants_holds_in_a_fresh_certificate(violated, cid,
                                                                      parameter):
    fix = next(f for f in violated.certificate.condition(cid).fixes if f.parameter == parameter)
    assert fix.needed is not None and fix.tight
    assert _status(violated, fix, fix.needed, cid, fresh=True) is Status.HOLDS
    assert _status(violated, fix, _short(fix.needed, fix.direction), cid, fresh=True) \
        is not Status.HOLDS


@pytest.mark.slow
@pytest.mark.parametrize("example", ["violated_two_link.toml", "certified_two_link.toml",
                                     "paper_case1.toml"])
def test_every_fix_holds_in_a_fresh_certificate(example):
    run = _run(example)
    for cid, f in _fixes(run):
        assert _status(run, f, f.needed, cid, fresh=True) is Status.HOLDS, (example, cid, f)
        if f.tight:
            assert _status(run, f, _short(f.needed, f.direction), cid, fresh=True) \
                is not Status.HOLDS, (example, cid, f)


def test_a_remedy_is_certified_when_run(violated):
    remedies = violated.certificate.remedies
    assert remedies, violated.certificate.remedies_note
    assert {"controller.K_p"} in [set(r["changes"]) for r in remedies]
    r = remedies[0]
    cfg = apply_changes(violated.config, r["changes"])
    v = verify(cfg, violated.model, list(violated.verification.model_checks))
    assert v.verdict is Verdict.CERTIFIED, r["changes"]


@pytest.mark.slow
def test_every_remedy_is_certified_when_run(violated):
    for r in violated.certificate.remedies:
        cfg = apply_changes(violated.config, r["changes"])
        v = verify(cfg, violated.model, list(violated.verification.model_checks))
        assert v.verdict is Verdict.CERTIFIED, r["changes"]


@pytest.mark.parametrize("param", ["K_p", "eps"])
def test_fix_sweeps_in_forked_children_are_the_serial_sweeps(violated, param):
    """The run sweeps in forked children (ForkedExecutor); a sweep there decides every point
    as the same sweep in this process does (φ(t) of (33) for K_p, μ̄ per value for ε)."""
    import dataclasses

    import numpy as np

    from rnpid_verify.design.fixes import FixSearch, _scan
    from rnpid_verify.scaleout import ForkedExecutor, SerialExecutor

    sweeps = []
    for executor in (SerialExecutor(), ForkedExecutor(2)):
        ctx = dataclasses.replace(violated.context, cache={})   # nothing computed yet
        sweeps.append(_scan(ctx, param, FixSearch(executor=executor))[1])
    (serial, forked) = sweeps
    assert np.array_equal(serial.values, forked.values)
    assert serial.statuses.keys() == forked.statuses.keys() and serial.statuses
    for cid in serial.statuses:
        assert np.array_equal(serial.statuses[cid], forked.statuses[cid]), cid


def test_the_joint_remedy_applies_only_fixes_of_configuration_entries(violated):
    """A condition whose least change is to shrink Ω about q_e (a workspace fix, which no
    configuration entry expresses) joins the joint candidate with its least change of an
    entry; with no such fix there is no joint candidate, never an invalid configuration."""
    import dataclasses

    from rnpid_verify.certificate import Fix
    from rnpid_verify.design.remedies import _joint, remedies

    c34 = violated.certificate.condition("34")
    kp = next(f for f in c34.fixes if f.parameter == "controller.K_p")
    shrink = Fix("workspace", 1.0, 0.9, "Ω scaled by 0.9 about q_e", True,
                 direction="at most")                     # a 10 % change: the least
    both = dataclasses.replace(c34, fixes=(shrink, kp))
    assert _joint([both])["changes"] == {"controller.K_p": kp.needed}
    alone = dataclasses.replace(c34, fixes=(shrink,))
    assert _joint([alone]) is None
    found, note = remedies(violated.config, violated.model,
                           violated.verification.model_checks, [alone])
    assert found == [] and "not a valid configuration" not in note
