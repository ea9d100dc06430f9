"""Fixtures of the proof-audit tests: the certified example and the paper's Case 1, each
verified once per session and audited with the default settings.

To keep the suite fast the examples are verified with ``verify.relative_tolerance = 1e-2``
(instead of 1e-3): the constants stay rigorous upper bounds, only less tight, and the
verdicts are the ones the examples claim (CERTIFIED, VIOLATED).
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from rnpid_verify.audit import AuditResult, audit
from rnpid_verify.config import parse_config
from rnpid_verify.derivations.checks import model_checks
from rnpid_verify.derivations.model import build_model
from rnpid_verify.verify.certify import Verification, verify
from tests.conftest import load_example_dict


@dataclass(frozen=True)
class Audited:
    config: object
    model: object
    verification: Verification
    result: AuditResult


def _audited(name: str) -> Audited:
    data = load_example_dict(name)
    data.setdefault("verify", {})["relative_tolerance"] = 1e-2
    config = parse_config(data)
    model = build_model(config)
    checks = model_checks(model, list(zip(config.workspace.q_lower, config.workspace.q_upper)))
    ver = verify(config, model, checks)
    return Audited(config, model, ver, audit(config, model, ver))


@pytest.fixture(scope="session")
def certified_audit() -> Audited:
    return _audited("certified_two_link.toml")


@pytest.fixture(scope="session")
def paper_audit() -> Audited:
    return _audited("paper_case1.toml")
