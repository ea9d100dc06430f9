"""Remedies: whole designs that a fresh, fully rigorous certificate proves CERTIFIED.

Candidates, in order (at most ``max_candidates`` are certified, each a complete run of
:func:`~rnpid_verify.verify.certify.verify`):

1. one parameter alone: where every failing condition has a proved fix in the same
   parameter and the fixes agree (the largest of the "at least" values, below every "at most"
   one), that value;
2. the fixes together: for each failing condition its least-change fix of a configuration
   entry, each parameter at the most demanding of the values asked of it;
3. the SDP gain synthesis (:mod:`.synthesis`) for K_p and K_v, joined with the fixes of the
   other failing conditions.

Only a candidate whose own certificate is CERTIFIED becomes a remedy; the note says why none
was found otherwise.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from .. import explain
from ..certificate import ConditionResult, Fix, Status, Verdict
from ..config import Config, parse_config
from ..derivations.model import ArmModel
from ..errors import ConfigError
from ..verify.certify import verify
from ..verify.constants import reusable_constants

__all__ = ["remedies", "apply_changes", "MAX_CANDIDATES"]

Progress = Callable[[float, str], None]

MAX_CANDIDATES = 3


def apply_changes(config: Config, changes: dict) -> Config:
    """``config`` with the dotted keys of ``changes`` ("controller.K_p": 30.0, ...) set."""
    data = config.model_dump(mode="python")
    for key, value in changes.items():
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = tuple(value) if isinstance(value, list) else value
    return parse_config(data)


def _merge(fixes: Sequence[Fix]):
    """One value for a parameter that satisfies every fix in ``fixes`` (None if they
    conflict): elementwise for per-axis values."""
    lows = [f.needed for f in fixes if f.direction == "at least"]
    highs = [f.needed for f in fixes if f.direction == "at most"]

    def combine(vals, pick):
        if not vals:
            return None
        if all(isinstance(v, list) for v in vals):
            return [pick(col) for col in zip(*vals)]
        if all(isinstance(v, (int, float)) for v in vals):
            return pick(vals)
        return None

    lo, hi = combine(lows, max), combine(highs, min)
    if lo is None:
        return hi
    if hi is None:
        return lo
    pairs = zip(lo, hi) if isinstance(lo, list) and isinstance(hi, list) else \
        [(lo, hi)] if not isinstance(lo, list) and not isinstance(hi, list) else None
    if pairs is None or any(a > b for a, b in pairs):
        return None
    return lo


def _usable(f: Fix) -> bool:
    """A fix a candidate can apply: a proved bound on a configuration entry (a workspace
    fix scales Ω about q_e, which no entry of :func:`apply_changes` expresses)."""
    return f.needed is not None and f.rigorous and f.direction in ("at least", "at most") \
        and f.parameter != "workspace"


def _single(failing: Sequence[ConditionResult]) -> list[dict]:
    keys = {f.parameter for c in failing for f in c.fixes if _usable(f)}
    out = []
    for key in sorted(keys):
        per = [[f for f in c.fixes if f.parameter == key and _usable(f)] for c in failing]
        if any(not fs for fs in per):
            continue
        value = _merge([f for fs in per for f in fs])
        if value is not None:
            out.append({"changes": {key: value}, "source": "one parameter"})
    return out


def _joint(failing: Sequence[ConditionResult]) -> dict | None:
    chosen: dict[str, list[Fix]] = {}
    for c in failing:
        f = explain.best_fix(c, among=_usable)
        if f is None:
            return None
        chosen.setdefault(f.parameter, []).append(f)
    changes = {}
    for key, fs in chosen.items():
        value = _merge(fs)
        if value is None:
            return None
        changes[key] = value
    return {"changes": changes, "source": "the fixes together"}


def remedies(config: Config, model: ArmModel, checks, conditions: Sequence[ConditionResult],
             synthesis=None, *, max_candidates: int = MAX_CANDIDATES,
             progress: Progress | None = None, constants: dict | None = None
             ) -> tuple[list[dict], str]:
    """(remedies, note): re-verified CERTIFIED designs for a design that is not certified,
    from the fixes of ``conditions`` and the SDP ``synthesis`` (a
    :class:`~.synthesis.GainSynthesis`, optional). ``constants``: those of ``config``'s
    certificate; a candidate's certificate reuses the ones it shares
    (:func:`~rnpid_verify.verify.constants.reusable_constants`)."""
    say = progress or (lambda f, m: None)
    failing = [c for c in conditions if c.status is not Status.HOLDS]
    if not failing:
        return [], "none needed: every condition holds"
    cands = _single(failing)
    joint = _joint(failing)
    if joint is not None and all(joint["changes"] != c["changes"] for c in cands):
        cands.append(joint)
    if synthesis is not None and getattr(synthesis, "K_p", None) is not None:
        rest = [c for c in failing if c.id not in ("33", "34_damping", "34")]
        extra = _joint(rest) if rest else {"changes": {}}
        if extra is not None:
            changes = {"controller.K_p": synthesis.config.controller.K_p,
                       "controller.K_v": synthesis.config.controller.K_v} | extra["changes"]
            cands.append({"changes": changes, "source": "SDP synthesis with the other fixes"})
    found, tried = [], []
    for k, cand in enumerate(cands[:max_candidates]):
        say(k / max(1, min(len(cands), max_candidates)),
            f"certifying remedy {k + 1}: {cand['source']}")
        try:
            cfg = apply_changes(config, cand["changes"])
        except ConfigError as exc:
            tried.append(f"{cand['source']}: not a valid configuration ({exc})")
            continue
        known = reusable_constants(config, cfg, constants) if constants else None
        v = verify(cfg, model, list(checks), known=known)
        tried.append(f"{_describe(cand['changes'])} → {v.verdict.value}")
        if v.verdict is Verdict.CERTIFIED:
            found.append(cand | {"verdict": v.verdict.value,
                                 "margins": {c.id: c.margin for c in v.conditions},
                                 "ratios": {c.id: c.ratio for c in v.conditions}})
    say(1.0, f"{len(found)} remedies")
    if found:
        return found, f"{len(found)} of {len(tried)} candidate designs certified"
    if not cands:
        none = [c.equation for c in failing
                if not any(_usable(f) for f in c.fixes)]
        return [], ("no candidate: " + (
            f"no single parameter makes {', '.join(none)} hold" if none else
            "the fixes of the failing conditions conflict") + (
            "; the SDP synthesis found no K_p, K_v within the gain caps" if synthesis is not None
            and getattr(synthesis, "K_p", None) is None else ""))
    return [], "no candidate design certified: " + "; ".join(tried)


def _describe(changes: dict) -> str:
    return ", ".join(f"{explain.symbol(k)} = {explain.fmt(v)}" for k, v in changes.items()) \
        or "no change"

