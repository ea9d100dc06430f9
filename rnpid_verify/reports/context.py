"""The report as plain data: every string the template shows, built from a
:class:`~rnpid_verify.reports.bundle.ReportBundle` and the encoded figures.

Nothing here verifies or simulates; it reads results and words them. All values are plain
``str`` (or lists/dicts of them); the template escapes every one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from enum import Enum
from typing import Any

from ..certificate import jsonable
from .formatting import (
    DASH,
    constant_label,
    fmt_margin,
    fmt_number,
    fmt_vector,
    formula_text,
    is_infimum,
    relative_gap,
    status_mark,
)

__all__ = ["SECTIONS", "verdict_view", "model_view", "parameters_rows", "constants_rows",
           "assumption_rows", "conditions_rows", "model_check_rows", "interpretation_rows",
           "metrics_rows", "claims_rows", "variant_label", "generic_view", "generic_rows",
           "provenance_view", "status_class"]

SECTIONS = (
    ("verdict", "Verdict"),
    ("model", "The model"),
    ("assumption1", "Assumption 1 and the constants"),
    ("conditions", "The conditions of Theorem 1"),
    ("maps", "Feasibility maps"),
    ("simulations", "Simulations"),
    ("other", "Gain synthesis and proof audit"),
    ("provenance", "Provenance"),
)


def _value(status: Any) -> str:
    return str(getattr(status, "value", status))


def status_class(status: Any) -> str:
    s = _value(status)
    if s in ("HOLDS", "PASS", "CERTIFIED", "reproduced", "SUCCESS", "OK"):
        return "st-ok"
    if s in ("FAILS", "FAIL", "VIOLATED", "not reproduced", "GAP", "COUNTEREXAMPLE"):
        return "st-bad"
    return "st-unknown"


def _status(status: Any) -> dict[str, str]:
    return {"text": _value(status), "mark": status_mark(status), "css": status_class(status)}


def _listing(items: list[str]) -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _singular(items: list[str]) -> bool:
    return len(items) == 1 and not items[0].startswith("conditions ")


def _items(certificate, status: str) -> list[str]:
    """"Assumption 1 (name)" and "conditions (28), (33)" with the given status; a label such
    as "(34): K_v − αηI > 0" counts as its equation number."""
    out = [f"Assumption 1 ({a.name})" for a in certificate.assumptions
           if _value(a.status) == status]
    eqs = list(dict.fromkeys(c.equation.split(":")[0].strip()
                             for c in certificate.conditions if _value(c.status) == status))
    if eqs:
        out.append(("condition " if len(eqs) == 1 else "conditions ") + _listing(eqs))
    return out


# ---------------------------------------------------------------------------------------
def verdict_view(certificate, config) -> dict[str, Any]:
    """The verdict as one sentence that cannot be misread, with what it does and does not
    mean (Theorem 1 is sufficient, not necessary)."""
    v = _value(certificate.verdict)
    conds = certificate.conditions
    checked = [c.equation for c in conds]
    fails = _items(certificate, "FAILS")
    open_ = _items(certificate, "INCONCLUSIVE")
    law = config.controller.law
    law_note = ("The paper proves Theorem 1 for the law (20)/(21); this design uses "
                f"{'the simplified law (46)' if law == 'rnpid_simplified' else 'law (51)'}, "
                "to which the tool applies the same conditions (an interpretation, listed in "
                "Section 2).") if law != "rnpid" else ""
    if v == "CERTIFIED":
        headline = ("CERTIFIED: Theorem 1 covers this design. Assumption 1 and every condition "
                    f"checked ({_listing(checked)}) hold with rigorous bounds on the workspace "
                    "Ω.")
        means = [
            "For the model, gains and Jacobian error bound p shown in this report, Theorem 1 "
            "guarantees q̇ → 0 and x → x_d for motions that start and stay in Ω (every "
            "constant is a supremum over Ω).",
            "Each margin below is positive with rigorous (ball-arithmetic) bounds.",
        ]
        not_means = [
            "It says nothing outside Ω, for another model (the tool checked the model printed "
            "in the configuration; see the model checks), or for friction, noise and "
            "time-varying disturbances, which the theorem does not include (the simulations "
            "show those).",
        ]
    elif v == "VIOLATED":
        headline = ("NOT CERTIFIED (VIOLATED): Theorem 1 does not cover this design, because "
                    f"{_listing(fails)} fail{'s' if _singular(fails) else ''}, each with a "
                    "witness re-checked rigorously. This is not a proof that the closed loop "
                    "is unstable.")
        means = [
            "The theorem gives no stability guarantee for these gains, this Jacobian estimate "
            "and this workspace.",
            "Section 4 says, for each failing condition, what would have to change.",
        ]
        not_means = [
            "It does not mean that the closed loop is unstable: the conditions of Theorem 1 "
            "are sufficient, not necessary. The loop may still converge (see the "
            "simulations); it is just not proved to by this theorem.",
        ]
    elif certificate.verdict_reason:
        headline = f"NOT CERTIFIED (INCONCLUSIVE): {certificate.verdict_reason}"
        means = ["No stability guarantee is established: the theorem's conditions hold, but its "
                 "proof fails for this design at the states listed in Section 7."]
        not_means = ["It does not mean that the loop is unstable; the simulations show how it "
                     "behaves."]
    else:
        what = _listing(open_) if open_ else "some conditions"
        headline = ("NOT CERTIFIED (INCONCLUSIVE): Theorem 1 neither covers nor excludes this "
                    f"design: {what} could not be decided with rigorous bounds, and nothing "
                    "was shown to fail.")
        means = [
            "No stability guarantee has been established; none has been ruled out either.",
            "A smaller verify.relative_tolerance or a larger verify.box_budget may decide the "
            "open items.",
        ]
        not_means = [
            "It does not mean that the loop is unstable, nor that the theorem is violated: "
            "the conditions of Theorem 1 are sufficient, not necessary.",
        ]
    audit = certificate.audit
    if audit is not None and v == "CERTIFIED":
        gaps = sum(f["status"] == "GAP" for f in audit["findings"])
        if gaps:
            not_means.append(
                f"The audit of the proof (Section 7) found {gaps} step(s) that do not follow as "
                "printed, but no state of this design where V̇ > 0 or V ≤ 0.")
    if law_note:
        not_means.append(law_note)
    return {"value": v, "css": status_class(v), "mark": status_mark(v), "headline": headline,
            "means": means, "does_not_mean": not_means, "failing": fails, "open": open_}


# ---------------------------------------------------------------------------------------
def _matrix_rows(m) -> list[list[str]]:
    rows = m.tolist() if hasattr(m, "tolist") else [[m]]
    return [[formula_text(e) for e in row] for row in rows]


def model_view(bundle) -> dict[str, Any]:
    """The matrices the tool used, as plain text."""
    model, config = bundle.model, bundle.config
    if model is None:
        return {"available": False, "matrices": [],
                "note": "The model was not given to the report."}
    c_note = ("Christoffel symbols of M (used; (7) needs it)"
              if config.arm.C_source == "christoffel" else "as printed (used)")
    mats = [("M(q)", "inertia matrix of (3)", model.M),
            ("C(q, q̇)", f"Coriolis matrix: {c_note}", model.C),
            ("g(q)", "gravity vector of (3) [N·m]", model.g),
            ("x(q)", "true forward kinematics [m]", model.x),
            ("J(q)", "true Jacobian (5)", model.J),
            ("x̂(q)", "estimated kinematics of the controller [m]", model.x_hat),
            ("Ĵ(q)", "estimated Jacobian used by the controller", model.Jhat)]
    if model.C_printed is not None:
        mats.append(("C_printed(q, q̇)", "the C printed in the configuration (checked)",
                     model.C_printed))
    if model.Jhat_printed is not None:
        mats.append(("Ĵ_printed(q)", "the Ĵ printed in the configuration (checked)",
                     model.Jhat_printed))
    quantities = getattr(bundle.verification, "quantities", None)
    if quantities is not None:
        mats.append(("det Ĵ(q)", "its zero set is drawn in the workspace figure",
                     quantities.det_Jhat))
        mats.append(("det J(q)", "", quantities.det_J))
    out = [{"symbol": s, "note": note, "rows": _matrix_rows(m)} for s, note, m in mats]
    return {"available": True, "matrices": out,
            "note": f"Model source: {model.source}; joint angles {model.angles}; "
                    f"kinematic convention {model.convention}; gravity "
                    f"{fmt_vector(model.gravity, 4, 'm/s²')}."}


def parameters_rows(config) -> list[tuple[str, str]]:
    """The design as configured: geometry, gains, shaping functions, limits, task."""
    g = config.gains()
    s, sI = config.shaping("s"), config.shaping("s_I")
    t = config.task
    rows = [
        ("link lengths l", fmt_vector(config.kinematics.lengths, 6, "m")),
        ("estimated lengths l̂", fmt_vector(config.estimate.lengths, 6, "m")),
        ("task-frame orientation offset", fmt_number(config.estimate.orientation_offset_deg,
                                                     6, "°")),
        ("Jacobian error bound p", str(config.estimate.p) if config.estimate.p == "derive"
         else fmt_number(config.estimate.p)),
        ("control law", config.controller.law),
        ("K_p", _gain_text(g["K_p"])), ("K_v", _gain_text(g["K_v"])),
        ("K_I", _gain_text(g["K_I"])), ("α", fmt_number(config.controller.alpha)),
        ("s(·)", f"{s['shape']}: ρ = {fmt_vector(s['rho'])}, ε = {fmt_vector(s['eps'])}, "
                 f"m = {fmt_vector(s['m'])}"),
        ("s_I(·)", f"{sI['shape']}: ρ_I = {fmt_vector(sI['rho'])}, ε_I = "
                   f"{fmt_vector(sI['eps'])}, m_I = {fmt_vector(sI['m'])}"),
        ("τ̄ (actuator limit (17))", fmt_vector(config.vector(config.controller.tau_max), 6,
                                                "N·m")),
        ("x_d", fmt_vector(t.x_d, 6, "m")),
        ("q(0)" if t.q0 is not None else "x(0)",
         fmt_vector(t.q0, 6, "rad") if t.q0 is not None else fmt_vector(t.x0, 6, "m")),
        ("δ of (52)/(53)", fmt_vector(config.vector(config.verify.delta), 6, "N·m")),
        ("|τ_d| bound of (48)", fmt_vector(config.vector(config.verify.disturbance_bound), 6,
                                           "N·m")),
    ]
    return rows


def _gain_text(K) -> str:
    import numpy as np

    K = np.asarray(K, float)
    if np.allclose(K, K[0, 0] * np.eye(K.shape[0])):
        return f"{fmt_number(K[0, 0])}·I"
    return "[" + "; ".join(fmt_vector(r)[1:-1] for r in K) + "]"


# ---------------------------------------------------------------------------------------
def constants_rows(constants: dict, witness_label) -> list[dict[str, str]]:
    """Rows of the constants table; an infimum (λ_min_M) reads the other way round."""
    rows = []
    for name, c in constants.items():
        symbol, eqn = constant_label(name)
        inf = is_infimum(name, c.detail)
        bound, attained = (c.lower, c.upper) if inf else (c.upper, c.lower)
        kind = "≥ (rigorous lower bound of an infimum)" if inf else "≤ (rigorous upper bound)"
        if not c.rigorous:
            kind = "not rigorous"
        gap = relative_gap(c.upper, c.lower, c.gap)
        rows.append({
            "name": name, "symbol": symbol, "equation": eqn,
            "bound": fmt_number(bound, 8) if bound is not None else "none established",
            "bound_kind": kind, "attained": fmt_number(attained, 8),
            "witness": fmt_vector(c.witness_q, 6) if c.witness_q is not None else
            "none (composed of other constants)" if c.method.startswith("composed") else DASH,
            "witness_label": witness_label(name), "gap": DASH if gap is None else f"{gap:.2e}",
            "method": c.method, "detail": c.detail, "rigorous": "yes" if c.rigorous else "no",
            "boxes": str(c.boxes), "seconds": fmt_number(c.seconds, 3, "s"),
            "infimum": inf,
        })
    return rows


def assumption_rows(assumptions) -> list[dict[str, Any]]:
    return [{"name": a.name, "status": _status(a.status), "detail": a.detail,
             "witness": fmt_vector(a.witness_q, 6, "rad") if a.witness_q is not None else DASH}
            for a in assumptions]


def conditions_rows(conditions, constants=None, lambda_min_K_p=None) -> list[dict[str, Any]]:
    """Rows of the conditions table: what the condition requires, what the design has, the
    ratio, the one-line reading of it, and the fixes (from the certificate's structured
    fields; nothing is parsed from ``detail``)."""
    from .. import explain

    rows = []
    for c in conditions:
        st = _value(c.status)
        fixes = [{"parameter": explain.symbol(f.parameter), "key": f.parameter,
                  "text": explain.fix_text(f), "reason": f.reason,
                  "proved": "yes" if f.rigorous and f.needed is not None else "no"}
                 for f in c.fixes]
        change = [explain.fix_text(f) for f in c.fixes
                  if st != "HOLDS" and f.needed is not None and f.rigorous]
        rows.append({
            "id": c.id, "equation": c.equation, "name": c.name or DASH,
            "status": _status(c.status), "margin": fmt_margin(c.margin, ""),
            "unit": c.unit or DASH, "required": explain.fmt(c.required, 4),
            "actual": explain.fmt(c.actual, 4), "ratio": explain.fmt(c.ratio, 3),
            "witness": fmt_vector(c.witness_q, 6, "rad") if c.witness_q is not None else
            "not configuration-dependent (constants or q_e)",
            "line": explain.condition_line(c, constants, lambda_min_K_p),
            "detail": c.detail, "change": change, "fixes": fixes,
        })
    return rows


def model_check_rows(checks) -> list[dict[str, Any]]:
    return [{"name": m.name, "equation": m.equation, "subject": m.subject,
             "status": _status(m.status), "detail": m.detail} for m in checks]


def interpretation_rows(interpretations) -> list[dict[str, str]]:
    return [{"topic": i.topic, "choice": i.choice, "reason": i.reason,
             "alternative": i.alternative or DASH, "config_key": i.config_key or DASH}
            for i in interpretations]


# ---------------------------------------------------------------------------------------
def _seconds(v) -> str:
    return "not reached" if v is None else fmt_number(v, 4)


_VARIANTS = {"paper": "as configured", "fig9_orientation_offset_10deg":
             "Fig. 9: 10° orientation error", "extra_gravity_estimate_51":
             "extra: law (51) with ĝ"}


def variant_label(variant: str) -> str:
    return _VARIANTS.get(variant, variant)


def metrics_rows(simulations, label) -> list[dict[str, Any]]:
    """One row per run: status and the indices of :class:`~rnpid_verify.sim.result.Metrics`
    (units in the table header)."""
    rows = []
    for r in simulations:
        m = r.metrics
        row = {"scheme": label(r.scheme), "scenario": r.scenario,
               "variant": variant_label(getattr(r, "variant", "paper")), "seed": str(r.seed),
               "status": {"text": "ok" if r.success else r.status.name,
                          "mark": "✔" if r.success else "✘",
                          "css": "st-ok" if r.success else "st-bad"},
               "status_name": r.status.name, "message": r.message}
        if m is None:
            row.update(dict.fromkeys(("rise", "overshoot", "settling", "sse", "final",
                                      "saturation", "windup", "peak_w", "det", "branch"),
                                     DASH))
        else:
            row.update({
                "rise": _seconds(m.rise_time),
                "overshoot": fmt_vector(m.overshoot, 3),
                "settling": _seconds(m.settling_time),
                "sse": fmt_number(m.steady_state_error, 3),
                "final": fmt_number(m.final_error, 3),
                "saturation": fmt_vector(m.saturation_time, 3),
                "windup": fmt_number(m.windup_time, 3),
                "peak_w": fmt_vector(m.peak_abs_w, 3),
                "det": fmt_number(m.min_abs_det_Jhat, 3),
                "branch": m.final_branch or DASH,
            })
        stats = r.stats or {}
        row["method"] = str(stats.get("method", DASH))
        row["wall"] = fmt_number(stats.get("wall_time"), 3, "s") if "wall_time" in stats \
            else DASH
        rows.append(row)
    return rows


def claims_rows(claims) -> list[dict[str, Any]]:
    return [{"figure": c.figure, "case": str(c.case), "statement": c.statement,
             "verdict": {"text": c.verdict, "mark": "✔" if c.verdict == "reproduced" else "✘",
                         "css": status_class(c.verdict)},
             "reason": c.reason, "evidence": [e.strip() for e in c.evidence.split(" | ")]}
            for c in claims]


# ---------------------------------------------------------------------------------------
def _short(value: Any, limit: int = 600) -> str:
    if isinstance(value, str):
        text = value
    else:
        try:
            text = json.dumps(jsonable(value), ensure_ascii=False, default=str)
        except (TypeError, ValueError):
            text = str(value)
    return text if len(text) <= limit else text[:limit] + " …"


def _plain(value: Any, limit: int = 300) -> str:
    """A short text of a field value; objects the report does not know by their type."""
    import numpy as np

    if value is None or isinstance(value, (str, bool, int, float, Enum)):
        v = getattr(value, "value", value)
        return fmt_number(v) if isinstance(v, float) else _short("—" if v is None else str(v),
                                                                  limit)
    if isinstance(value, np.ndarray):
        return _short(value.tolist(), limit) if value.size <= 12 else \
            f"array of shape {tuple(value.shape)}"
    if isinstance(value, (dict, list, tuple)) and not any(
            dataclasses.is_dataclass(v) for v in (value.values() if isinstance(value, dict)
                                                 else value)):
        return _short(value, limit)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return f"{type(value).__name__}: " + "; ".join(
            f"{f.name} = {_plain(getattr(value, f.name), 80)}"
            for f in dataclasses.fields(value)[:4])
    if isinstance(value, (list, tuple)):
        return f"{len(value)} items"
    return type(value).__name__


def _column_widths(cols: list[str], rows: list[list[str]]) -> list[int]:
    """Percent widths that grow with the square root of each column's mean text length
    (long texts wrap into more lines instead of starving short columns; at least 7 %)."""
    mean = [max(len(c), sum(len(r[k]) for r in rows) / max(1, len(rows)))
            for k, c in enumerate(cols)]
    roots = [m ** 0.5 for m in mean]
    raw = [max(7.0, 100.0 * r / sum(roots)) for r in roots]
    total = sum(raw)
    return [int(round(100.0 * w / total)) for w in raw]


def audit_view(audit: Any) -> dict[str, Any] | None:
    """The proof audit: a summary in words, the findings per proof step, and the re-checked
    counterexamples (states where V̇ > 0 or V ≤ 0) and bound violations."""
    if audit is None:
        return None
    findings = list(audit.findings)
    gaps = [f for f in findings if _value(f.status) == "GAP"]
    if audit.counterexamples:
        summary = (f"The audit found {len(audit.counterexamples)} re-checked state(s) where "
                   f"the Lyapunov argument fails (V̇ > 0 or V ≤ 0): the proof of Theorem 1 "
                   f"does not hold for this design.")
    elif gaps:
        summary = (f"The audit found {len(gaps)} step(s) of the proof that do not follow as "
                   f"printed (GAP below), but no state where V̇ > 0 or V ≤ 0 for this design.")
    else:
        summary = "Every audited step of the proof checks out for this design."
    rows = [{"step": f.step, "name": f.name, "status": _status(f.status),
             "method": _value(f.method), "detail": _short(f.detail)} for f in findings]

    def cex_rows(items):
        return [{"kind": c.kind, "step": c.step, "value": f"{c.value:.6g}",
                 "state": ", ".join(f"{k} = {_plain(v, 120)}" for k, v in c.state.items()),
                 "recheck": _short(c.recheck), "detail": _short(c.detail)} for c in items]

    return {"summary": summary, "findings": rows,
            "counterexamples": cex_rows(audit.counterexamples),
            "bound_violations": cex_rows(audit.bound_violations),
            "settings": [(k, _plain(v, 300)) for k, v in audit.settings.items()]}


def generic_view(obj: Any) -> dict[str, Any] | None:
    """A result whose type the report does not know in detail (gain synthesis, proof
    audit): its plain fields as rows, and each field that is a list of records as a table."""
    if obj is None:
        return None
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        items = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    elif isinstance(obj, dict):
        items = dict(obj)
    elif hasattr(obj, "to_json"):
        items = obj.to_json()
    else:
        return {"fields": [("value", _short(str(obj)))], "tables": []}
    fields, tables = [], []
    for key, value in items.items():
        records = list(value) if isinstance(value, (list, tuple)) else []
        if records and all(dataclasses.is_dataclass(r) and not isinstance(r, type)
                           for r in records):
            cols = [f.name for f in dataclasses.fields(records[0])]
            rows = [[_plain(getattr(r, c, None), 1500 if c == "detail" else 300)
                     for c in cols] for r in records]
            tables.append({"title": str(key), "columns": cols, "rows": rows,
                           "widths": _column_widths(cols, rows)})
        elif isinstance(value, (list, tuple)) and not value:
            fields.append((str(key), "none"))
        else:
            fields.append((str(key), _plain(value, 600)))
    return {"fields": fields, "tables": tables}


def generic_rows(obj: Any) -> list[tuple[str, str]]:
    """(field, value) rows of :func:`generic_view` (its tables left out)."""
    view = generic_view(obj)
    return [] if view is None else view["fields"]


def provenance_view(bundle, figure_seconds: float) -> dict[str, Any]:
    cert, config = bundle.certificate, bundle.config
    text = bundle.config_text or ""
    text_sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    prov = dict(cert.provenance or {})
    tol = prov.pop("tolerances", {}) or {}
    timings = prov.pop("timings_s", {}) or {}
    seed = prov.pop("seed", config.simulation.seed)
    sim = config.simulation
    tolerances = [(k, _short(v)) for k, v in tol.items()]
    given = {k.replace(".", "_") for k in tol}
    tolerances += [(k, v) for k, v in (
        ("simulation.rtol", fmt_number(sim.rtol)), ("simulation.atol", fmt_number(sim.atol)),
        ("simulation.dt_output", fmt_number(sim.dt_output, 6, "s")),
        ("simulation.t_final", fmt_number(sim.t_final, 6, "s"))) if k.replace(".", "_")
        not in given]
    times = [(k, fmt_number(v, 4, "s")) for k, v in timings.items()]
    times += [(f"run: {k}", fmt_number(v, 4, "s")) for k, v in (bundle.timings or {}).items()
              if k not in timings]
    sim_seconds = sum(float((r.stats or {}).get("wall_time", 0.0) or 0.0)
                      for r in bundle.simulations)
    if bundle.simulations:
        times.append(("simulations (integrator wall time, sum)", fmt_number(sim_seconds, 4,
                                                                            "s")))
    times.append(("report figures", fmt_number(figure_seconds, 4, "s")))
    seeds = sorted({int(r.seed) for r in bundle.simulations})
    return {
        "config_text": text, "config_sha256": cert.config_sha256, "text_sha256": text_sha,
        "sha_matches": text_sha == cert.config_sha256,
        "versions": sorted((str(k), str(v)) for k, v in (cert.versions or {}).items()),
        "seed": str(seed), "run_seeds": ", ".join(map(str, seeds)) if seeds else DASH,
        "tolerances": tolerances, "timings": times,
        "other": [(str(k), _short(v)) for k, v in prov.items()],
        "extras": [(str(k), "shown in Section 6 (the paper's claims)"
                    if k == "paper_claims" and bundle.claims else _short(v))
                   for k, v in (cert.extras or {}).items()],
    }
