"""The certificate's records (DESIGN.md, "certificate.json"): frozen results that carry
their status, margin, witness and how they were obtained.

A :class:`Certificate` reads back from its own JSON (:meth:`Certificate.from_json`) and shows
itself in a notebook: a one-line ``repr`` and an HTML table of its conditions."""

from __future__ import annotations

import html
import json
import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import MISSING, asdict, dataclass, field, fields, is_dataclass
from enum import Enum, StrEnum
from types import UnionType
from typing import Any, Union, get_args, get_origin, get_type_hints

from .errors import CertificateError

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
    closed_loop: dict[str, Any] | None = None

    def condition(self, condition_id: str) -> ConditionResult | None:
        """The condition with the stable id ``condition_id`` ("28", "33", ...), if any."""
        return next((c for c in self.conditions if c.id == condition_id), None)

    def assumption(self, assumption_id: str) -> AssumptionResult | None:
        return next((a for a in self.assumptions if a.id == assumption_id), None)

    def to_json(self) -> dict[str, Any]:
        """The certificate as plain JSON values (the content of ``certificate.json``)."""
        return jsonable(asdict(self))

    def to_json_text(self) -> str:
        """The text of ``certificate.json``: :meth:`to_json` as indented UTF-8 JSON without
        NaN or infinity, ending in a newline."""
        return json.dumps(self.to_json(), indent=2, ensure_ascii=False, allow_nan=False) + "\n"

    @classmethod
    def from_json(cls, data: str | bytes | Mapping[str, Any]) -> Certificate:
        """The certificate that ``data`` describes: the text of ``certificate.json`` (or the
        mapping :meth:`to_json` returns), with its records, statuses and tuples rebuilt, so
        that ``Certificate.from_json(c.to_json()).to_json() == c.to_json()``.

        Raises :class:`~rnpid_verify.errors.CertificateError` naming the first field that is
        missing, unknown or of the wrong kind."""
        if isinstance(data, (str, bytes, bytearray)):
            try:
                data = json.loads(data)
            except ValueError as exc:       # JSONDecodeError, or bytes that are not UTF-8
                raise CertificateError(f"the certificate is not JSON: {exc}") from None
        return _record(cls, data, "")

    def __repr__(self) -> str:
        """``<Certificate CERTIFIED: 5 of 5 conditions hold, 0 fail>``."""
        return f"<Certificate {self.verdict.value}: {self._counts()}>"

    def _counts(self) -> str:
        """"5 of 5 conditions hold, 0 fail", with the number left undecided when any is."""
        counts = Counter(c.status for c in self.conditions)
        text = (f"{counts[Status.HOLDS]} of {len(self.conditions)} conditions hold, "
                f"{counts[Status.FAILS]} fail")
        if counts[Status.INCONCLUSIVE]:
            text += f", {counts[Status.INCONCLUSIVE]} inconclusive"
        return text

    def _repr_html_(self) -> str:
        """For notebooks: the verdict, the summary sentences and the conditions table the CLI
        prints (:func:`rnpid_verify.explain.conditions_cells`), with each condition's id;
        every text is escaped."""
        from . import explain  # explain words these records: importing it above is a cycle

        esc = html.escape
        lines = list(self.summary)
        if self.verdict_reason and self.verdict_reason not in " ".join(lines):
            lines.append(self.verdict_reason)
        head = "".join(f"<th>{esc(h)}</th>" for h in ("id", *explain.CONDITIONS_HEADER))
        body = "".join(
            f"<tr><td><code>{esc(c.id)}</code></td>"
            + "".join(f"<td>{esc(cell)}</td>" for cell in cells) + "</tr>"
            for c, cells in zip(self.conditions, explain.conditions_cells(self.conditions)))
        summary = "".join(f"<li>{esc(line)}</li>" for line in lines)
        return (f'<div class="rnpid-certificate"><p><strong>{esc(self.verdict.value)}</strong>: '
                f"{esc(self._counts())}</p>" + (f"<ul>{summary}</ul>" if summary else "")
                + f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>")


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


# --- reading a certificate back from its JSON ----------------------------------------------------
def _record(cls: type, value: Any, path: str):
    """The dataclass ``cls`` from the JSON object ``value`` (every field it has, no other)."""
    if not isinstance(value, Mapping):
        raise CertificateError(f"must be an object with the fields of {cls.__name__}; got "
                               f"{_kind(value)}", path)
    names = [f.name for f in fields(cls)]
    unknown = [k for k in value if k not in names]
    if unknown:
        raise CertificateError(f"{cls.__name__} has no field {unknown[0]!r}",
                               _at(path, unknown[0]))
    missing = [f.name for f in fields(cls) if f.name not in value
               and f.default is MISSING and f.default_factory is MISSING]
    if missing:
        raise CertificateError(f"{cls.__name__} needs this field", _at(path, missing[0]))
    hints = get_type_hints(cls)
    return cls(**{k: _value(hints[k], v, _at(path, k)) for k, v in value.items()})


def _value(tp: Any, value: Any, path: str):
    """``value`` as the annotation ``tp`` of a record field says (the records use enums,
    records, ``X | None``, lists, tuples, string-keyed dicts, numbers, strings and Any)."""
    if tp is Any:
        return value
    origin, args = get_origin(tp), get_args(tp)
    if origin in (Union, UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _value(inner, value, path)
    if isinstance(tp, type) and issubclass(tp, Enum):
        try:
            return tp(value)
        except ValueError:
            allowed = ", ".join(m.value for m in tp)
            raise CertificateError(f"must be one of {allowed}; got {value!r}", path) from None
    if is_dataclass(tp):
        return _record(tp, value, path)
    if origin in (list, tuple):
        _expect(value, list, "a list", path)
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                raise CertificateError(f"must be a list of {len(args)} entries; got "
                                       f"{len(value)}", path)
            return tuple(_value(a, v, _at(path, k))
                         for k, (a, v) in enumerate(zip(args, value)))
        items = [_value(args[0], v, _at(path, k)) for k, v in enumerate(value)]
        return items if origin is list else tuple(items)
    if origin is dict:
        _expect(value, dict, "an object", path)
        return {k: _value(args[1], v, _at(path, k)) for k, v in value.items()}
    if tp is float:
        _expect(value, (int, float), "a number", path)
        return value
    if tp in (int, str, bool):
        _expect(value, tp, {int: "an integer", str: "a string", bool: "true or false"}[tp],
                path)
        return value
    raise TypeError(f"{path}: no JSON reading of the annotation {tp!r}")


def _expect(value: Any, types, what: str, path: str) -> None:
    if not isinstance(value, types) or (isinstance(value, bool) and bool not in
                                        (types if isinstance(types, tuple) else (types,))):
        raise CertificateError(f"must be {what}; got {_kind(value)}", path)


def _kind(value: Any) -> str:
    """What a JSON value is, in JSON's words."""
    for types, name in ((bool, "true or false"), (str, "a string"), ((int, float), "a number"),
                        (list, "a list"), (dict, "an object"), (type(None), "null")):
        if isinstance(value, types):
            return name
    return f"a {type(value).__name__}"


def _at(path: str, key: Any) -> str:
    return f"{path}.{key}" if path else str(key)
