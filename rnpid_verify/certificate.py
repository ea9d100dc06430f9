"""The certificate's records (DESIGN.md, "certificate.json"): frozen results that carry
their status, margin, witness and how they were obtained."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from enum import Enum, StrEnum
from typing import Any

__all__ = ["CheckStatus", "Status", "Verdict", "ModelCheck", "AssumptionResult",
           "ConstantBound", "Fix", "ConditionResult", "Interpretation", "Certificate",
           "jsonable"]


class CheckStatus(StrEnum):
    PASS = "PASS"
    FAIL = "FAIL"
    INCONCLUSIVE = "INCONCLUSIVE"


class Status(StrEnum):
    HOLDS = "HOLDS"
    FAILS = "FAILS"
    INCONCLUSIVE = "INCONCLUSIVE"


class Verdict(StrEnum):
    CERTIFIED = "CERTIFIED"
    VIOLATED = "VIOLATED"
    INCONCLUSIVE = "INCONCLUSIVE"


@dataclass(frozen=True)
class ModelCheck:
    name: str
    equation: str
    subject: str
    status: CheckStatus
    detail: str
    id: str = ""


@dataclass(frozen=True)
class AssumptionResult:
    """One part of Assumption 1 (or the model properties (6)-(7) the proof uses).

    ``id`` is stable ("J_nonsingular", "Jhat_nonsingular", "unique_equilibrium",
    "q0_in_workspace", "model_properties"); ``data`` holds its numbers (e.g. every solution
    of x(q) = x_d in the joint box, with whether it lies in Ω)."""

    name: str
    status: Status
    detail: str
    witness_q: list[float] | None = None
    id: str = ""
    data: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ConstantBound:
    """A workspace supremum: ``upper`` is rigorous (None if none was established), ``lower``
    is attained at ``witness_q``."""

    upper: float | None
    lower: float | None
    witness_q: list[float] | None
    method: str
    rigorous: bool
    detail: str = ""
    gap: float | None = None
    boxes: int = 0
    seconds: float = 0.0

    def __post_init__(self) -> None:
        # An infinite or NaN "bound" bounds nothing (an overflow, a failed enclosure): it is
        # stored as no bound, so that no consumer can compare against it and conclude.
        for name in ("upper", "lower"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(v):
                object.__setattr__(self, name, None)


@dataclass(frozen=True)
class Fix:
    """What one parameter alone, the others fixed, would have to be for a condition to hold.

    ``needed`` is the value (same shape as ``current``: a number, or one entry per axis) at
    which the condition holds, the nearest to ``current`` in the direction ``direction``
    ("raise" or "lower"); null when no value in the searched range makes it hold, with the
    reason. ``holds_on`` is the interval of the parameter's scale (relative to ``current``)
    on which the condition was proved, when it was searched as a scale. ``rigorous``: the
    condition was proved at ``needed`` with rigorous bounds; ``tight``: a value 1 % short
    of ``needed`` (in its direction) no longer holds."""

    parameter: str
    current: Any
    needed: Any
    reason: str
    rigorous: bool
    direction: str = ""
    tight: bool = False
    holds_on: tuple[float | None, float | None] | None = None


@dataclass(frozen=True)
class ConditionResult:
    """A condition of Theorem 1 or Section 2.3, decided (see :mod:`.verify.conditions`).

    ``margin`` is rigorous (positive where the condition holds), ``margin_attained`` the same
    quantity with the attained constants; ``required``/``actual`` are what the design must
    beat and what it has (per axis where the condition is per axis), in the spec's
    ``quantity_unit``; ``ratio`` = actual/required (> 1 where it holds); ``fixes`` one
    :class:`Fix` per parameter that enters the condition."""

    equation: str
    status: Status
    margin: float | None
    witness_q: list[float] | None
    detail: str
    unit: str = ""
    name: str = ""
    id: str = ""
    required: Any = None
    actual: Any = None
    ratio: float | None = None
    margin_attained: float | None = None
    fixes: tuple[Fix, ...] = ()
    witness_on_boundary: bool | None = None


@dataclass(frozen=True)
class Interpretation:
    topic: str
    choice: str
    reason: str
    alternative: str = ""
    config_key: str = ""


@dataclass(frozen=True)
class Certificate:
    verdict: Verdict
    config_sha256: str
    versions: dict[str, str]
    interpretation: list[Interpretation]
    model_checks: list[ModelCheck]
    assumptions: list[AssumptionResult] = field(default_factory=list)
    constants: dict[str, ConstantBound] = field(default_factory=dict)
    conditions: list[ConditionResult] = field(default_factory=list)
    provenance: dict[str, Any] = field(default_factory=dict)
    audit: dict[str, Any] | None = None
    verdict_reason: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    summary: tuple[str, ...] = ()
    remedies: tuple[dict[str, Any], ...] = ()
    remedies_note: str = ""
    sensitivity: dict[str, Any] = field(default_factory=dict)

    def condition(self, condition_id: str) -> ConditionResult | None:
        """The condition with the stable id ``condition_id`` ("28", "33", ...), if any."""
        return next((c for c in self.conditions if c.id == condition_id), None)

    def assumption(self, assumption_id: str) -> AssumptionResult | None:
        return next((a for a in self.assumptions if a.id == assumption_id), None)

    def to_json(self) -> dict[str, Any]:
        return jsonable(asdict(self))


def jsonable(obj):
    """Plain JSON values: enums by value, NaN/inf as null (certificate.json has neither)."""
    if isinstance(obj, Enum):
        return obj.value
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):
        return jsonable(obj.tolist())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj
