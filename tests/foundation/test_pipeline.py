"""The pipeline's verdict policy for the audit, and one end-to-end run of the CLI."""

from __future__ import annotations

import json

import pytest

from rnpid_verify.certificate import Verdict
from rnpid_verify.cli import main
from rnpid_verify.pipeline import verdict_after_audit
from tests.conftest import EXAMPLES


class _Audit:
    def __init__(self, counterexamples):
        self.counterexamples = counterexamples

    @property
    def conclusion_refuted(self):
        return bool(self.counterexamples)


@pytest.mark.parametrize("verdict, cex, expected", [
    (Verdict.CERTIFIED, [], Verdict.CERTIFIED),
    (Verdict.CERTIFIED, ["a state"], Verdict.INCONCLUSIVE),
    (Verdict.VIOLATED, ["a state"], Verdict.VIOLATED),
    (Verdict.INCONCLUSIVE, ["a state"], Verdict.INCONCLUSIVE),
])
def test_a_refuted_proof_never_leaves_a_design_certified(verdict, cex, expected):
    got, reason = verdict_after_audit(verdict, _Audit(cex))
    assert got is expected
    assert bool(reason) == (verdict is Verdict.CERTIFIED and bool(cex))


def test_no_audit_leaves_the_verdict():
    assert verdict_after_audit(Verdict.CERTIFIED, None) == (Verdict.CERTIFIED, "")


@pytest.mark.slow
def test_full_job_on_the_certified_example(tmp_path):
    out = tmp_path / "out"
    assert main([str(EXAMPLES / "certified_two_link.toml"), "--out", str(out), "--quiet"]) == 0
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["verdict"] == "CERTIFIED" and cert["audit"]["counterexamples"] == []
    assert cert["extras"]["gain_synthesis"]["verdict"] == "CERTIFIED"
    for name in ("report.html", "report.pdf", "maps/summary.json", "simulations/summary.json"):
        assert (out / name).stat().st_size > 0, name
