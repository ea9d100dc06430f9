"""The public API of the proof audit: validation, degenerate inputs, the slow full run."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from rnpid_verify.audit import AuditStatus, audit
from rnpid_verify.config import parse_config
from rnpid_verify.derivations.model import build_model
from tests.conftest import load_example_dict


@pytest.fixture(scope="module")
def certified_model():
    config = parse_config(load_example_dict("certified_two_link.toml"))
    return config, build_model(config)


def test_bad_arguments_raise(certified_model):
    config, model = certified_model
    with pytest.raises(ValueError, match="samples"):
        audit(config, model, SimpleNamespace(), samples=3)
    with pytest.raises(ValueError, match="qd_max"):
        audit(config, model, SimpleNamespace(), qd_max=0)


def test_without_an_equilibrium_the_audit_is_inconclusive(certified_model):
    """No q_e (Assumption 1 failed): nothing of the proof can be evaluated."""
    config, model = certified_model
    ver = SimpleNamespace(equilibrium=None, constants={}, region=None, quantities=None)
    res = audit(config, model, ver)
    assert [f.status for f in res.findings] == [AuditStatus.INCONCLUSIVE]
    assert res.proof_holds is None and res.counterexamples == ()
    json.dumps(res.to_json(), allow_nan=False)


@pytest.mark.slow
def test_thorough_audit_of_the_certified_example_with_default_settings():
    """The example as shipped (default verify tolerances), audited thoroughly: more samples
    and starts, four more simulations, and the α-corrected (33) by branch and bound."""
    from rnpid_verify.derivations.checks import model_checks
    from rnpid_verify.verify.certify import verify

    config = parse_config(load_example_dict("certified_two_link.toml"))
    model = build_model(config)
    checks = model_checks(model, list(zip(config.workspace.q_lower, config.workspace.q_upper)))
    ver = verify(config, model, checks)
    res = audit(config, model, ver, thorough=True)
    assert res.counterexamples == ()
    f = res.finding("alpha_37")
    assert f.method == "rigorous" and f.numbers["corrected_33_inf_rigorous_lower"] > 0
    sims = [g for g in res.findings if g.name.startswith("V along")]
    assert len(sims) == 6 and all(g.status is AuditStatus.OK for g in sims)
