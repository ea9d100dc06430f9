"""What the report says: the verdict sentence for each verdict, the constants and conditions
tables, absent inputs, and the pieces of text the context builder makes."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
import sympy as sp

from rnpid_verify import explain
from rnpid_verify.certificate import ConditionResult, ConstantBound, Status, Verdict
from rnpid_verify.reports import build_report
from rnpid_verify.reports.context import (
    conditions_rows,
    constants_rows,
    synthesis_view,
    verdict_view,
)
from rnpid_verify.reports.formatting import fmt_margin, fmt_number, formula_text

from .builders import synthetic_simulation


def _text(html: str) -> str:
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", html))


@pytest.mark.parametrize("verdict, start, must", [
    (Verdict.CERTIFIED, "CERTIFIED: Theorem 1 covers this design", "says nothing outside Ω"),
    (Verdict.VIOLATED, "NOT CERTIFIED (VIOLATED): Theorem 1 does not cover this design",
     "sufficient, not necessary"),
    (Verdict.INCONCLUSIVE, "NOT CERTIFIED (INCONCLUSIVE): Theorem 1 neither covers nor "
     "excludes", "sufficient, not necessary"),
])
def test_verdict_sentence_cannot_be_misread(paper_bundle, verdict, start, must):
    cert = paper_bundle.certificate
    status = {Verdict.CERTIFIED: Status.HOLDS, Verdict.VIOLATED: Status.FAILS,
              Verdict.INCONCLUSIVE: Status.INCONCLUSIVE}[verdict]
    conds = [dataclasses.replace(c, status=status) for c in cert.conditions]
    cert = dataclasses.replace(cert, verdict=verdict, conditions=conds)
    view = verdict_view(cert, paper_bundle.config)
    assert view["headline"].startswith(start)
    assert any(must in t for t in view["means"] + view["does_not_mean"])
    if verdict is Verdict.VIOLATED:
        assert "not a proof that the closed loop is unstable" in view["headline"]
        # "(34): K_v − αηI > 0" and "(34)" are one equation in the sentence
        assert "conditions (28), (33), (34) and (52) fail," in view["headline"]
    # the law (46) is not the law the paper proves Theorem 1 for: the report says so
    assert any("(46)" in t for t in view["does_not_mean"])


def test_paper_verdict_names_the_failing_conditions(paper_report):
    text = _text(paper_report.html)
    assert ("NOT CERTIFIED (VIOLATED): Theorem 1 does not cover this design, because "
            "conditions (28), (33) and (34) fail") in text


def test_constants_table_reads_the_infimum_the_other_way_round(paper_bundle):
    consts = paper_bundle.certificate.constants
    rows = {r["name"]: r for r in constants_rows(consts, lambda name: "")}
    lam = consts["lambda_min_M"]
    assert rows["lambda_min_M"]["bound"] == fmt_number(lam.lower, 8)
    assert rows["lambda_min_M"]["attained"] == fmt_number(lam.upper, 8)
    assert "lower bound" in rows["lambda_min_M"]["bound_kind"]
    p = consts["p"]
    assert rows["p"]["bound"] == fmt_number(p.upper, 8)
    assert "upper bound" in rows["p"]["bound_kind"]
    assert rows["p"]["gap"] != "—"


def test_constant_without_a_bound_says_so():
    rows = constants_rows({"k_g": ConstantBound(None, None, None, "not computed", False,
                                                detail="not computed: singular")},
                          lambda name: "")
    assert rows[0]["bound"] == "none established"
    assert rows[0]["bound_kind"] == "not rigorous"


def test_failing_condition_says_what_would_have_to_change(paper_bundle):
    rows = {r["id"]: r for r in conditions_rows(paper_bundle.certificate.conditions)}
    fix28 = next(f for f in paper_bundle.certificate.condition("28").fixes
                 if f.parameter == "controller.s_I.eps")
    assert fix28.needed[0] == pytest.approx(21.6, abs=0.1)    # both axes, not only axis 2
    assert fix28.needed[1] == pytest.approx(35.5, abs=0.1)
    assert explain.fix_text(fix28) in rows["28"]["change"]
    assert rows["28"]["ratio"] == explain.fmt(paper_bundle.certificate.condition("28").ratio)
    assert rows["52"]["change"] == []                # holds: nothing to change
    assert rows["52"]["witness"] == "at q_e"            # a condition of the equilibrium
    assert rows["33"]["witness"].endswith("on the boundary of Ω")
    assert "N·m" in rows["52"]["unit"]


def test_a_condition_without_fixes_gets_no_invented_hint():
    """No circular "the margin must rise by …" sentence: only proved fixes are listed."""
    c = ConditionResult("(99)", Status.FAILS, -2.5, [0.1, 0.2], "it fails", unit="N·m",
                        id="33")
    (row,) = conditions_rows([c])
    assert row["change"] == [] and row["fixes"] == []
    assert fmt_margin(2.5) == "+2.5"


def test_absent_inputs_are_said_briefly(bare_report):
    text = _text(bare_report.html)
    assert "No feasibility maps were computed for this run." in text
    assert "No simulations were run for this report." in text
    assert "No gain synthesis was run." in text
    assert "No proof audit was run." in text
    assert "No ε" in text


def test_report_without_verification_or_model(bare_bundle):
    files = build_report(dataclasses.replace(bare_bundle, verification=None, model=None),
                         pdf=False)
    text = _text(files.html)
    assert "The model matrices were not given to the report." in text
    assert "workspace.svg" in files.figures            # Ω from the config alone
    assert "singular sets are not drawn" in text


def test_failed_and_empty_simulations_render(bare_bundle):
    ok = synthetic_simulation("rnpid_simplified", k=501)
    bad = synthetic_simulation("npid_unbounded", k=501, failed=True)
    empty = dataclasses.replace(synthetic_simulation("npid_back_calculation", k=501),
                                metrics=None)
    empty = dataclasses.replace(empty, **{name: np.zeros((0, 2)) for name in (
        "q", "qd", "x", "tau_cmd", "tau_app", "w", "s_I_w", "tau_d", "tau_f")},
        t=np.zeros(0))
    files = build_report(dataclasses.replace(bare_bundle, simulations=[ok, bad, empty]),
                         pdf=False)
    assert files.warnings == ()
    text = _text(files.html)
    assert "DIVERGED: the state left the divergence bound" in text
    assert "sim1.svg" in files.figures


@dataclasses.dataclass(frozen=True)
class _Finding:
    name: str
    status: Status
    detail: str


@dataclasses.dataclass(frozen=True)
class _Audit:
    proof_holds: bool | None
    findings: tuple
    notes: list


def test_synthesis_has_named_fields_and_the_audit_its_findings_in_full(bare_bundle,
                                                                       paper_bundle):
    from rnpid_verify.audit import AuditFinding, AuditResult, AuditStatus, Counterexample

    long_detail = "<b>x</b> is not symmetric; " + "the asymmetry grows along the path. " * 40
    findings = (AuditFinding("K_v term is a gradient", "(36)", AuditStatus.GAP, "sampled",
                             long_detail, id="gradient_kv"),
                AuditFinding("(41) with the square", "(41)", AuditStatus.OK, "sampled", "fine",
                             id="bound_41"))
    cex = Counterexample(kind="Vdot > 0", step="(43)", lyapunov="path integral",
                         state={"q": [0.2, 0.1], "qd": [-17.0, 10.5]}, value=2.5e6,
                         float_value=2.5e6, recheck="mpmath, 50 digits", detail="")
    audit = AuditResult(findings, False, (cex,), ())
    files = build_report(dataclasses.replace(bare_bundle, audit=audit,
                                             synthesis=paper_bundle.synthesis), pdf=False)
    text = _text(files.html)
    assert "re-checked state(s) where the Lyapunov argument fails" in text
    assert "term is a gradient" in text and "GAP" in text and "2.5e+06" in text
    # the long detail in full (in the appendix), escaped
    assert "the asymmetry grows along the path. " * 40 in text
    assert "&lt;b&gt;x&lt;/b&gt; is not symmetric" in files.html and "<b>x</b>" not in files.html
    rows = dict(synthesis_view(paper_bundle.synthesis)["rows"])
    assert rows["status"] == paper_bundle.synthesis.status.value
    assert synthesis_view(None) is None


@pytest.mark.parametrize("which", ["paper_report", "bare_report"])
def test_no_raw_dumps_and_no_cut_text(which, request):
    """No object reprs, no array placeholders, no text cut with an ellipsis."""
    text = _text(request.getfixturevalue(which).html)
    for bad in ("array of shape", "Config(", "Verification(", "ConstantBound(",
                "ConditionResult(", "MapContext(", "GainSynthesis(", " …", "...\"",
                "lmi_margins {}"):
        assert bad not in text, bad
    assert not re.search(r"\b[A-Z][A-Za-z]+\([a-z_]+=", text)     # a dataclass repr


def test_formula_text_is_readable():
    q1, q2, dq1 = sp.symbols("q1 q2 dq1")
    assert formula_text(sp.Rational(32, 5) * sp.cos(q2 - q1)) == "6.4·cos(q₁ − q₂)"
    assert formula_text(sp.Rational(1, 3) * q1**2) == "q₁²/3"
    assert formula_text(-sp.Rational(16, 5) * dq1 * sp.sin(q1 - q2)) == \
        "−3.2·q̇₁·sin(q₁ − q₂)"


def test_provenance_has_config_hash_versions_and_times(paper_report, paper_bundle):
    text = _text(paper_report.html)
    assert paper_bundle.certificate.config_sha256 in text
    assert "(the text below has this hash)" in text
    assert "Versions" in text and "sympy" in text
    assert "Run times" in text and "report figures" in text
    assert "seeds of the runs shown" in text
    assert 'name = "Paper Section 4, Case 1"' in _text(paper_report.html).replace(
        "&#34;", '"')


def test_claims_table_verdicts_equal_the_summary_json(paper_run, paper_report, tmp_path):
    """The report and simulations/summary.json (as the CLI writes it) give each paper figure
    the same verdict."""
    import json

    from rnpid_verify import layout
    from rnpid_verify.cli import _write_simulations

    _write_simulations(tmp_path, paper_run)
    data = json.loads((tmp_path / layout.SIMULATIONS_SUMMARY).read_text())
    table = paper_report.html.split('id="claims-table"', 1)[1].split("</table>", 1)[0]
    rows = re.findall(r"<tr><td>(Figs?\. [\d–-]+)<br>.*?class=\"status [^\"]+\">[^&]*&nbsp;"
                      r"([a-z ]+)</span>", table)
    assert len(rows) == len(data["paper_claims"]) == 4
    assert rows == [(c["figure"], c["verdict"]) for c in data["paper_claims"]]


def test_every_report_figure_has_units_on_its_axes(paper_bundle):
    """The figures the report draws from the paper run: every axis labelled with a unit."""
    from rnpid_verify.reports.figure_style import report_rc
    from rnpid_verify.reports.map_figures import map_figures
    from rnpid_verify.reports.simulation_figures import group_simulations, simulation_figure

    with report_rc():
        figs = [f for mp in paper_bundle.maps for _, _, f in map_figures(mp)]
        g = group_simulations(paper_bundle.simulations)[0]
        figs.append(simulation_figure(g, [85.0, 85.0], [1.2, 0.9], [15.0, 15.0],
                                      s_I_required=[64.7, 106.3],
                                      configured="rnpid_simplified"))
    assert len(figs) >= 3
    for fig in figs:
        for ax in fig.axes:
            labels = [ax.get_xlabel(), ax.get_ylabel()]
            if ax.get_label() == "<colorbar>":
                assert any(labels), "a colour bar without a label"
                continue
            if not ax.has_data() and not ax.get_visible():
                continue
            for text in labels:
                assert "[" in text and "]" in text, (fig, text)
