"""The report as plain data: every string the template shows, built from a
:class:`~rnpid_verify.reports.bundle.ReportBundle` and the encoded figures.

Nothing here verifies or simulates; it reads results and words them. All values are plain
``str`` (or lists/dicts of them); the template escapes every one.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from .. import explain, layout, theorem1
from ..certificate import jsonable
from ..stability.result import START_OUTSIDE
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
from .stability_figures import basin_counts, outcome_label, reach_x_d

__all__ = ["SECTIONS", "verdict_view", "answer_view", "model_view", "parameters_rows",
           "constants_rows", "assumption_rows", "conditions_rows", "model_check_rows",
           "interpretation_rows", "metrics_rows", "runs_rows", "claims_rows", "variant_label",
           "sensitivity_view", "remedies_view", "synthesis_view", "tuning_view", "audit_view",
           "provenance_view", "data_files", "status_class", "closed_loop_view"]

# (id, title, subsections); the HTML shows them in a side table of contents.
SECTIONS = (
    ("answer", "The answer", (("answer-conditions", "Conditions at a glance"),
                              ("answer-simulations", "What the simulations show"),
                              ("answer-remedies", "Remedies and margins"))),
    ("conditions", "The conditions in detail", ()),
    ("sensitivity", "Sensitivity to Ω and p", (("sens-workspace", "Ω shrunk about q_e"),
                                               ("sens-p", "The Jacobian error p"))),
    ("simulations", "Simulations by paper figure", (("sim-runs", "Where the runs went"),
                                                    ("metrics", "Metrics"),
                                                    ("claims", "The paper's claims"))),
    ("maps", "Feasibility maps", ()),
    ("synthesis", "Gain synthesis and ε_I tuning", ()),
    ("model", "The model", (("model-matrices", "Matrices used"),
                            ("model-parameters", "Design parameters"),
                            ("model-checks", "Model checks"),
                            ("interpretations", "Interpretations of the paper"))),
    ("assumption1", "Assumption 1 and the constants", (("constants", "Constants"),
                                                       ("workspace", "The workspace"))),
    ("audit", "Audit of the proof", ()),
    ("provenance", "Data files and provenance", (("data-files", "Data files"),)),
    ("closed-loop", "Closed loop beyond Theorem 1", (("closed-loop-points", "Resting points"),
                                                     ("closed-loop-basin", "Basin map"),
                                                     ("closed-loop-proof",
                                                      "Proved and simulated"))),
    ("appendix", "Appendix: full texts", ()),
)


def _value(status: Any) -> str:
    return str(getattr(status, "value", status))


def status_class(status: Any) -> str:
    s = _value(status)
    if s in ("HOLDS", "PASS", "CERTIFIED", "reproduced", "SUCCESS", "OK", "PROVED"):
        return "st-ok"
    if s in ("FAILS", "FAIL", "VIOLATED", "not reproduced", "GAP", "COUNTEREXAMPLE",
             "REFUTED"):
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
    checked = list(dict.fromkeys(c.equation.split(":")[0].strip() for c in conds))
    fails = _items(certificate, "FAILS")
    open_ = _items(certificate, "INCONCLUSIVE")
    law = config.controller.law
    law_note = ("The paper proves Theorem 1 for the law (20)/(21); this design uses "
                f"{'the simplified law (46)' if law == 'rnpid_simplified' else 'law (51)'}, "
                "to which the tool applies the same conditions (an interpretation of the "
                "paper, listed with the model).") if law != "rnpid" else ""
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
            "The table below says, for each failing condition, what would have to change.",
        ]
        not_means = [
            "It does not mean that the closed loop is unstable: the conditions of Theorem 1 "
            "are sufficient, not necessary. What the loop does is shown by the simulations "
            "below, not by this verdict.",
        ]
    elif certificate.verdict_reason:
        headline = f"NOT CERTIFIED (INCONCLUSIVE): {certificate.verdict_reason}"
        means = ["No stability guarantee is established: the theorem's conditions hold, but its "
                 "proof fails for this design at the states listed in the audit."]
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
                f"The audit of the proof found {gaps} step(s) that do not follow as "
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
            "unit": c.unit or DASH, "quantity_unit": _spec_unit(c.id),
            "required": explain.fmt(c.required, 4),
            "actual": explain.fmt(c.actual, 4), "ratio": explain.fmt(c.ratio, 3),
            "witness": _where(c),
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
        f = getattr(r, "facts", None)
        conv = f is not None and f.converged
        row = {"scheme": label(r.scheme), "scenario": r.scenario,
               "variant": variant_label(getattr(r, "variant", "paper")), "seed": str(r.seed),
               "status": {"text": "reached t_final" if r.success else r.status.name,
                          "mark": "✔" if r.success else "✘",
                          "css": "st-ok" if r.success else "st-bad"},
               "converged": {"text": "converged" if conv else "not converged",
                             "mark": "✔" if conv else "✘",
                             "css": "st-ok" if conv else "st-bad"},
               "tau": DASH if f is None or f.decay_time_constant is None
               else fmt_number(f.decay_time_constant, 2, "s"),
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
def _json(value: Any) -> str:
    """The whole of a value as indented JSON (long texts go into a <details> element)."""
    return json.dumps(jsonable(value), ensure_ascii=False, indent=1, default=str)


def _text(value: Any) -> str:
    v = getattr(value, "value", value)
    if v is None:
        return DASH
    if isinstance(v, float):
        return fmt_number(v, 4)
    if isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) for x in v):
        return fmt_vector(v, 4)
    return str(v)


def _where(c) -> str:
    if c.id in ("28", "48_49", "48_50", "52", "53"):
        return "at q_e"
    if c.witness_q is None:
        return "— (constants of Ω)"
    where = fmt_vector(c.witness_q, 4, "rad")
    if c.witness_on_boundary:
        where += ", on the boundary of Ω"
    elif c.witness_on_boundary is False:
        where += ", inside Ω"
    return where


def answer_view(bundle, sim_label) -> dict[str, Any]:
    """Page 1: the verdict, the summary sentences, one row per condition (required | actual |
    ratio | where it is tightest | best fix), what the simulations show, and what would
    certify the design (the robustness in p for a certified one)."""
    cert = bundle.certificate
    rows = []
    for c in cert.conditions:
        f = explain.best_fix(c)
        rows.append({"id": c.id, "equation": c.equation, "status": _status(c.status),
                     "required": explain.fmt(c.required, 4), "actual": explain.fmt(c.actual, 4),
                     "unit": _spec_unit(c.id), "ratio": explain.fmt(c.ratio, 3),
                     "where": _where(c), "fix": explain.fix_text(f) if f else DASH})
    sims = explain.simulation_headline(bundle.claims, bundle.simulations, sim_label)
    c34 = cert.condition("34")
    robust = None
    if _value(cert.verdict) == "CERTIFIED" and c34 is not None and c34.actual is not None:
        robust = (f"Robustness: the gains tolerate a Jacobian error up to p = "
                  f"{explain.fmt(c34.actual)} m/rad; the design's p is {explain.fmt(c34.required)}"
                  f" ({explain.fmt(c34.ratio)}× margin).")
    remedies = [{"changes": "; ".join(f"{k} = {explain.fmt(v, 5)}" for k, v in
                                      r["changes"].items()),
                 "source": r.get("source", "")} for r in cert.remedies]
    return {"summary": list(cert.summary), "conditions": rows, "simulations": sims,
            "robustness": robust, "remedies": remedies, "remedies_note": cert.remedies_note}


def _spec_unit(cid: str) -> str:
    try:
        return theorem1.spec(cid).quantity_unit
    except KeyError:    # a condition the records do not know (tests build such ones)
        return ""


def runs_rows(simulations, label) -> list[dict[str, Any]]:
    """Where each run went (:class:`~rnpid_verify.sim.result.RunFacts`): the share of its
    time in Ω, when it first left, and its final configuration against q_e and the mirror."""
    rows = []
    for r in simulations:
        f = getattr(r, "facts", None)
        if f is None:
            continue
        rows.append({
            "scheme": label(r.scheme), "scenario": r.scenario,
            "variant": variant_label(getattr(r, "variant", "paper")),
            "inside": f"{100 * f.fraction_in_workspace:.3g} %",
            "exit": DASH if f.first_exit_time is None else fmt_number(f.first_exit_time, 3, "s"),
            "final_q": fmt_vector(f.final_q, 4),
            "q_e": fmt_number(f.distances.get("q_e"), 3) if "q_e" in f.distances else DASH,
            "mirror": fmt_number(f.distances.get("mirror"), 3) if "mirror" in f.distances
            else DASH,
            "nearest": {"q_e": "q_e", "mirror": "mirror"}.get(f.nearest, f.nearest or DASH),
        })
    return rows


def sensitivity_view(cert) -> dict[str, Any] | None:
    """The verdict and margins as Ω shrinks about q_e, the limit Ω → {q_e}, and p."""
    sens = cert.sensitivity or {}
    if not sens:
        return None
    if "workspace" not in sens:
        return {"note": sens.get("note", ""), "rows": [], "ids": [], "limit": [], "p": None}
    rows = sens["workspace"]
    ids = [i for i in ("28", "48_49", "48_50", "33", "34_damping", "34")
           if any(i in r["statuses"] for r in rows)]
    labels = {i: theorem1.spec(i).equation for i in ids}
    table = [{"scale": explain.fmt(r["scale"]), "q0": "yes" if r["contains_q0"] else "no",
              "verdict": _status(r["verdict_without_q0"]),
              "cells": [{"status": _status(r["statuses"].get(i, "—")),
                         "ratio": explain.fmt(r["ratios"].get(i), 3)} for i in ids],
              "mu": explain.fmt(r["constants"].get("mu_bar"), 4),
              "eta": explain.fmt(r["constants"].get("eta"), 4)} for r in rows]
    lim = sens.get("limit", {})
    limit_rows = [(theorem1.spec(i).equation, "fails on every Ω with q_e inside" if st ==
                   "FAILS" else "not excluded: a small Ω might satisfy it")
                  for i, st in lim.get("conditions", {}).items()]
    lows = [(constant_label(k)[0], explain.fmt(v, 4)) for k, v in
            lim.get("constants_lower", {}).items()]
    p = sens.get("p") or {}
    p_rows = [{"p": explain.fmt(r["p"], 4),
               "cells": [_status(r["statuses"].get(i, "—")) for i in ("34_damping", "34")],
               "margin": explain.fmt(r["margins"].get("34"), 4)} for r in p.get("rows", [])]
    return {"note": "", "rows": table, "ids": [labels[i] for i in ids], "limit": limit_rows,
            "limit_constants": lows, "limit_meaning": lim.get("meaning", ""),
            "p": {"p": explain.fmt(p.get("p"), 4), "p_max": explain.fmt(p.get("p_max"), 4),
                  "ratio": explain.fmt(p.get("ratio"), 3), "rows": p_rows}}


def remedies_view(cert) -> dict[str, Any]:
    out = []
    for r in cert.remedies:
        out.append({"source": r.get("source", ""),
                    "changes": [(k, explain.fmt(v, 5)) for k, v in r["changes"].items()],
                    "ratios": ", ".join(f"{k}: {explain.fmt(v, 3)}" for k, v in
                                        (r.get("ratios") or {}).items())})
    return {"designs": out, "note": cert.remedies_note}


def synthesis_view(synthesis) -> dict[str, Any] | None:
    """The SDP gain synthesis as named fields (no object dumps)."""
    if synthesis is None:
        return None
    rows = [("status", _value(synthesis.status)), ("message", synthesis.message),
            ("Jacobian error p used", explain.fmt(synthesis.p, 4)),
            ("α", explain.fmt(synthesis.alpha, 4)),
            ("gain structure, cost", f"{synthesis.structure}, {synthesis.cost}")]
    if synthesis.K_p is not None:
        rows += [("K_p (candidate)", _gain_text(synthesis.K_p)),
                 ("K_v (candidate)", _gain_text(synthesis.K_v)),
                 ("cost value", explain.fmt(synthesis.cost_value, 4)),
                 ("solver", f"{synthesis.solver} ({synthesis.solver_status})")]
        rows += [(f"LMI check: {k}", explain.fmt(v, 4))
                 for k, v in (synthesis.lmi_margins or {}).items()]
    if synthesis.samples is not None:
        rows.append(("samples of Ω in the LMIs", str(len(synthesis.samples))))
    verdict = getattr(synthesis, "verdict", None)
    rows.append(("rigorous re-verification", _value(verdict) if verdict is not None else
                 "not run here: candidates are certified afresh as remedies"))
    return {"rows": rows}


def tuning_view(tuning) -> dict[str, Any] | None:
    """Section 2.3's ε_I interval of the paper (the tuning assistant)."""
    if tuning is None:
        return None
    rows = [("status", _value(tuning.status)),
            ("integral condition, margin condition",
             f"{tuning.integral_condition}, {tuning.margin_condition}"),
            ("ε_I lower limits (integral)", explain.fmt(list(tuning.lower), 4)),
            ("ε_I upper limits (margin)", explain.fmt(list(tuning.upper), 4)),
            ("torque needed at the lower limits [N·m]",
             explain.fmt(list(tuning.torque_at_lower), 4)),
            ("torque available [N·m]", explain.fmt(list(tuning.torque_available), 4))]
    if tuning.box is not None:
        rows.append(("a box of ε_I where both hold", f"{explain.fmt(list(tuning.box[0]), 4)} to "
                                                     f"{explain.fmt(list(tuning.box[1]), 4)}"))
    return {"rows": rows, "message": tuning.message}


def audit_view(audit: Any) -> dict[str, Any] | None:
    """The proof audit: a summary in words, the findings per proof step (their detail in
    full), and the re-checked counterexamples and bound violations."""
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
    rows = [{"id": getattr(f, "id", ""), "step": f.step, "name": f.name,
             "status": _status(f.status), "method": _value(f.method), "detail": f.detail}
            for f in findings]

    def cex_rows(items):
        return [{"kind": c.kind, "step": c.step, "value": f"{c.value:.6g}",
                 "state": "; ".join(f"{k} = {_text(v)}" for k, v in c.state.items()),
                 "recheck": str(c.recheck), "detail": str(c.detail)} for c in items]

    return {"summary": summary, "findings": rows,
            "counterexamples": cex_rows(audit.counterexamples),
            "bound_violations": cex_rows(audit.bound_violations),
            "settings": [(k, _text(v)) for k, v in audit.settings.items()]}


def data_files(bundle) -> list[tuple[str, str]]:
    """(relative path, what it holds) of the files the run writes beside the report."""
    out = [(layout.CERTIFICATE, "the certificate (JSON): every number of this report")]
    if bundle.simulations:
        out += [(layout.SIMULATIONS_SUMMARY, "metrics, run facts and the paper's claims"),
                (layout.SIMULATIONS_NPZ, "every sample of every run (NumPy)")]
        out += [(layout.run_csv(r), f"{variant_label(r.variant)}, {r.scheme}, {r.scenario} "
                                    f"(every 10th sample, CSV)") for r in bundle.simulations]
    for k, mp in enumerate(bundle.maps):
        npz, csv = layout.map_files(k)
        out += [(npz, f"map {mp.name} (NumPy)"), (csv, f"map {mp.name} (CSV)")]
    if bundle.maps:
        out.append((layout.MAPS_SUMMARY, "summaries of the maps"))
    basin = None if bundle.stability is None else bundle.stability.basin
    if basin is not None:
        out.append((basin.file, "the basin map of the closed-loop section: every start's "
                                "outcome, final error and time in Ω (CSV)"))
    return out


def provenance_view(bundle, figure_seconds: float) -> dict[str, Any]:
    cert, config = bundle.certificate, bundle.config
    text = bundle.config_text or ""
    text_sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    prov = dict(cert.provenance or {})
    tol = prov.pop("tolerances", {}) or {}
    timings = prov.pop("timings_s", {}) or {}
    seed = prov.pop("seed", config.simulation.seed)
    sim = config.simulation
    tolerances = [(k, _text(v)) for k, v in tol.items()]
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
    # records the report does not show elsewhere (claims, synthesis, tuning and the
    # sensitivity have sections of their own): short ones in the table, long ones in full in
    # the appendix, each under its JSON path
    shown = {"paper_claims", "gain_synthesis", "eps_I_tuning"}
    other = [(f"provenance.{k}", v) for k, v in prov.items()]
    other += [(f"extras.{k}", v) for k, v in (cert.extras or {}).items() if k not in shown]
    short = [(k, _text(v)) for k, v in other if len(_text(v)) <= 200]
    records = [(k, _json(v)) for k, v in other if len(_text(v)) > 200]
    return {
        "config_text": text, "config_sha256": cert.config_sha256, "text_sha256": text_sha,
        "sha_matches": text_sha == cert.config_sha256,
        "versions": sorted((str(k), str(v)) for k, v in (cert.versions or {}).items()),
        "seed": str(seed), "run_seeds": ", ".join(map(str, seeds)) if seeds else DASH,
        "tolerances": tolerances, "timings": times, "records": records, "other": short,
    }


# ---------------------------------------------------------------------------------------
_PROOF_MARKS = {"PROVED": "✔", "REFUTED": "✘", "INCONCLUSIVE": "?", "NOT_ATTEMPTED": "–"}
_REST_KINDS = {"equilibrium": "equilibrium", "resting_with_drift": "resting with drift"}
# RegionOfAttraction.semi_axes keys (rnpid_verify.stability.attraction)
_SEMI_AXES = {"joint_rad": "the joint angles [rad]", "task_m": "the task coordinates [m] "
              "(first order)", "velocity_rad_s": "the joint velocities [rad/s]"}


def _proof(status: Any) -> dict[str, str]:
    s = _value(status)
    return {"text": s.replace("_", " "), "mark": _PROOF_MARKS.get(s, "?"),
            "css": status_class(s)}


def _yes_no(flag: bool | None) -> str:
    return DASH if flag is None else "yes" if flag else "no"


def _point_detail(point) -> str:
    """What the resting-point table leaves out: w, s_I, the enclosure, how its local
    stability and region of attraction were decided."""
    loc, roa = point.local_stability, point.region_of_attraction
    parts = [f"w = {fmt_vector(['drifts' if v is None else v for v in point.w], 5)}",
             f"s_I = {fmt_vector(point.s_I, 5)}", f"x̃ = {fmt_vector(point.x_error, 4, 'm')}",
             f"enclosure radius {fmt_number(point.enclosure_radius, 3)}",
             f"linearised in ({loc.state})"]
    if point.drifting_axes:
        parts.append("w drifts on axis " + ", ".join(str(a + 1) for a in point.drifting_axes)
                     + " with s_I at its bound")
    text = "; ".join(parts) + "."
    if loc.detail:
        text += f" Local stability: {_sentence(loc.detail)}"
    if roa is None:
        return text
    if _value(roa.status) == "NOT_ATTEMPTED":
        return text + " Region of attraction not attempted" + (
            f": {_sentence(roa.detail)}" if roa.detail else ".")
    bits = [_value(roa.status)]
    bits += [f"semi-axes on {_SEMI_AXES.get(k, k)} {fmt_vector(v, 4)}"
             for k, v in roa.semi_axes.items()]
    if roa.cap is not None:
        bits.append(f"largest level that fits Ω × the velocity and integrator bounds "
                    f"{fmt_number(roa.cap, 4)}")
    if roa.refuted_level is not None:
        bits.append(f"refuted at level {fmt_number(roa.refuted_level, 4)}")
    bits.append(f"{roa.boxes} boxes" + (f", {roa.method}" if roa.method else ""))
    text += " Region of attraction " + "; ".join(bits) + "."
    return text + (f" {_sentence(roa.detail)}" if roa.detail else "")


def _sentence(text: str) -> str:
    text = text.strip()
    return text if text.endswith((".", "!", "?")) else text + "."


def _point_row(k: int, point) -> dict[str, Any]:
    loc, roa = point.local_stability, point.region_of_attraction
    proved_roa = roa is not None and _value(roa.status) == "PROVED"
    return {
        "index": f"#{k}", "kind": _REST_KINDS.get(_value(point.kind), _value(point.kind)),
        "q": fmt_vector(point.q, 5), "error": fmt_number(point.x_error_m, 4),
        "in_workspace": _yes_no(point.in_workspace), "intended": _yes_no(point.intended),
        "local": _proof(loc.status),
        "abscissa": DASH if loc.spectral_abscissa is None else
        fmt_vector(loc.spectral_abscissa, 4),
        "tau": fmt_number(loc.slowest_time_constant_s, 4),
        "roa": None if roa is None else _proof(roa.status),
        "level": fmt_number(roa.level if roa is not None else None, 4),
        "q0": _yes_no(roa.contains_q0) if proved_roa else DASH,
        "detail": _point_detail(point),
    }


def _basin_view(result, figure) -> dict[str, Any] | None:
    basin = result.basin
    if basin is None:
        return None
    counts = basin_counts(basin)
    simulated = sum(m for c, m in counts.items() if c != START_OUTSIDE)
    reach = reach_x_d(result)
    rows = [{"code": str(c), "outcome": outcome_label(c, result.equilibria), "starts": str(m),
             "share": "not simulated" if c == START_OUTSIDE else f"{100 * m / simulated:.3g} %"}
            for c, m in counts.items()]
    return {"figure": figure, "rows": rows, "grid": " × ".join(map(str, basin.grid)),
            "simulated": str(simulated),
            "reach": None if reach is None else f"{100 * reach:.3g} %",
            "intended": next((f"#{k}" for k, e in enumerate(result.equilibria)
                              if e.intended), None),
            "left": f"{100 * basin.fraction_left_workspace:.3g} %",
            "t_final": fmt_number(basin.t_final, 4, "s"),
            "tolerance": fmt_number(basin.tolerance, 3, "m"), "file": basin.file}


def closed_loop_view(result: Any, closed_loop: dict | None = None,
                     basin_figure: dict | None = None) -> dict[str, Any]:
    """The closed loop beyond Theorem 1 (:class:`~rnpid_verify.stability.result.\
ClosedLoopResult`): the page-1 sentence (:func:`rnpid_verify.explain.closed_loop_summary` of
    ``closed_loop``, the certificate's record, or of ``result.to_json()`` without it), one
    row per resting point, the basin map's outcomes with its figure, and what is proved and
    what is simulated. ``result`` None: the stage did not run, and the view says so."""
    if result is None:
        return {"ran": False, "summary": None,
                "absent": "The closed-loop stage did not run for this report "
                          "(--no-stability): no resting points, local stability, region of "
                          "attraction or basin map were computed. Theorem 1's verdict does "
                          "not depend on it."}
    record = closed_loop if closed_loop is not None else result.to_json()
    lo, hi = result.joint_box
    box = " × ".join(f"[{fmt_number(a, 4)}, {fmt_number(b, 4)}]" for a, b in zip(lo, hi))
    n_boxes = result.search_boxes
    search = (f"Searched for resting points over the joint box {box} rad and the range of s_I: "
              + (f"no other resting point exists there (proved by a branch and bound over "
                 f"{n_boxes} boxes)." if result.equilibria_complete else
                 f"the search over {n_boxes} boxes was not exhaustive, so other resting "
                 f"points may exist."))
    proved = [
        "Each resting point: its q (and w, where it is defined) is the centre of an "
        "enclosure proved (Krawczyk, ball arithmetic) to hold exactly one resting point; "
        "the radii are in the rows' details.",
        (f"That the table lists every resting point in the joint box ({n_boxes} boxes)."
         if result.equilibria_complete else
         "Not proved: that the table lists every resting point in the joint box."),
        "Local stability PROVED: a Lyapunov matrix P with P ≻ 0 and AᵀP + PA ≺ 0 for every "
        "linearisation A in the point's enclosure, in ball arithmetic; REFUTED: proved not "
        "exponentially stable; INCONCLUSIVE: neither could be proved. The spectral abscissa "
        "max Re λ(A) is an enclosure [lo, hi]; the slowest time constant is −1/max Re λ.",
        "Region of attraction PROVED: the ellipsoid (z − z_e)ᵀP(z − z_e) ≤ level in the full "
        "state z = (q, q̇, w), on which V̇ < 0 except at z_e, by branch and bound; every "
        "motion that starts in it stays in it and converges to the point. “q(0) inside” is "
        "whether the configured initial state (q(0), q̇(0), w(0)) lies in it.",
    ]
    simulated = []
    if result.basin is not None:
        b = result.basin
        simulated.append(
            f"The basin map: {' × '.join(map(str, b.grid))} starts over Ω's box, each run "
            f"for {fmt_number(b.t_final, 4, 's')} on the nominal loop (actuator saturation "
            f"on; no friction, disturbance or noise) from q̇(0) = 0 and w(0) = 0; a start's "
            f"outcome is where its run ended, which proves nothing about the starts in "
            f"between.")
    simulated.append("The runs of section 4 (with saturation, friction, disturbance and "
                     "noise) are simulations too; they are not part of this analysis.")
    return {
        "ran": True, "summary": explain.closed_loop_summary(record),
        "independence": "This analysis is independent of Theorem 1 and does not change its "
                        "verdict: it looks for the closed loop's resting points and their "
                        "stability directly, without the theorem's conditions (which are "
                        "sufficient, not necessary).",
        "law": result.law, "search": search, "search_detail": result.search_detail,
        "rows": [_point_row(k, p) for k, p in enumerate(result.equilibria)],
        "basin": _basin_view(result, basin_figure), "proved": proved,
        "simulated": simulated,
        "seconds": [(k, fmt_number(v, 4, "s")) for k, v in (result.seconds or {}).items()],
    }
