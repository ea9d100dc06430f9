"""The certificate's records (DESIGN.md, "certificate.json"): frozen results that carry
their status, margin, witness and how they were obtained."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from enum import Enum, StrEnum
from typing import Any

__all__ = ["CheckStatus", "Status", "Verdict", "ModelCheck", "AssumptionResult",
           "ConstantBound", "ConditionResult", "Interpretation", "Certificate", "jsonable"]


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


@dataclass(frozen=True)
class AssumptionResult:
    name: str
    status: Status
    detail: str
    witness_q: list[float] | None = None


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


@dataclass(frozen=True)
class ConditionResult:
    equation: str
    status: Status
    margin: float | None
    witness_q: list[float] | None
    detail: str
    unit: str = ""
    name: str = ""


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
