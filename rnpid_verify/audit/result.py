"""The records of the proof audit (:mod:`rnpid_verify.audit`): frozen results that
carry their status, method, numbers and witness."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Any

from ..certificate import jsonable

__all__ = ["AuditStatus", "AuditFinding", "Counterexample", "AuditResult", "summary",
           "SYMBOLIC", "RIGOROUS", "SAMPLED"]

SYMBOLIC, RIGOROUS, SAMPLED = "symbolic", "rigorous", "sampled"


class AuditStatus(StrEnum):
    """Outcome of one step of the proof."""

    OK = "OK"                            # the step checks out (sampled: nothing found)
    GAP = "GAP"                          # the step is wrong or incomplete as printed
    COUNTEREXAMPLE = "COUNTEREXAMPLE"    # a re-checked state violates the step
    INCONCLUSIVE = "INCONCLUSIVE"        # could not be decided


@dataclass(frozen=True)
class AuditFinding:
    """One audited step: ``step`` is the paper's equation number, ``method`` one of
    ``symbolic``/``rigorous``/``sampled``, ``numbers`` the values behind the detail,
    ``witness`` the state coordinates (``q``, ``qd``, ``w``, ``varpi``) where it is
    tightest or fails, or None."""

    name: str
    step: str
    status: AuditStatus
    method: str
    detail: str
    numbers: dict[str, Any] = field(default_factory=dict)
    witness: dict[str, Any] | None = None
    id: str = ""


@dataclass(frozen=True)
class Counterexample:
    """A re-checked state where a claim of the proof fails.

    ``kind``: ``V_dot_positive`` (V̇ > 0), ``V_not_positive`` (V ≤ 0 away from the
    equilibrium) or ``bound_exceeded`` (an inequality as printed fails). ``lyapunov``: which
    V (``path-integral V`` or ``proof's gradient field``). ``value``: the re-checked value of
    the quantity the proof claims to be ≤ 0 (V̇, −V, lhs − rhs); ``float_value`` the double
    value the search found; ``recheck``: how it was re-evaluated.
    """

    kind: str
    step: str
    lyapunov: str
    state: dict[str, Any]
    value: float
    float_value: float
    recheck: str
    detail: str


@dataclass(frozen=True)
class AuditResult:
    """Everything the audit found (see the module notes).

    ``proof_holds``: False when some step is a GAP or has a counterexample (the argument as
    printed does not establish the theorem for this configuration), True when every step
    checks out, None when some step is inconclusive and none fails.
    """

    findings: tuple[AuditFinding, ...]
    proof_holds: bool | None
    counterexamples: tuple[Counterexample, ...] = ()
    bound_violations: tuple[Counterexample, ...] = ()
    settings: dict[str, Any] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def conclusion_refuted(self) -> bool:
        """Whether a re-checked state with V̇ > 0 or V ≤ 0 was found."""
        return bool(self.counterexamples)

    def finding(self, finding_id: str) -> AuditFinding:
        """The finding with the stable id ``finding_id`` (KeyError if there is none)."""
        for f in self.findings:
            if f.id == finding_id:
                return f
        raise KeyError(finding_id)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON values (enums by value, no NaN or infinity)."""
        out = jsonable(asdict(self))
        out["conclusion_refuted"] = self.conclusion_refuted
        return out


def summary(findings: Sequence[AuditFinding]) -> bool | None:
    """proof_holds of a list of findings (see :class:`AuditResult`)."""
    statuses = {f.status for f in findings}
    if statuses & {AuditStatus.GAP, AuditStatus.COUNTEREXAMPLE}:
        return False
    if AuditStatus.INCONCLUSIVE in statuses:
        return None
    return True
