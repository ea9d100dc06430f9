"""``build_report(bundle) -> ReportFiles``: the figures, the HTML and the PDF of one run.

Pure rendering: the bundle holds every result; nothing here verifies, simulates, reads or
writes files. The caller (the CLI) writes ``ReportFiles.html``, ``.pdf`` (when not None) and
each of ``.figures``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .bundle import ReportBundle
from .context import (
    SECTIONS,
    assumption_rows,
    audit_view,
    claims_rows,
    conditions_rows,
    constants_rows,
    generic_view,
    interpretation_rows,
    metrics_rows,
    model_check_rows,
    model_view,
    parameters_rows,
    provenance_view,
    verdict_view,
)
from .figure_style import data_uri, report_rc, svg_bytes, svg_size_px
from .formatting import fmt_number
from .map_figures import map_figures
from .render_html import render_html
from .simulation_figures import (
    group_simulations,
    plot_joint_paths,
    scheme_label,
    simulation_figure,
)
from .workspace_figure import (
    witness_rows,
    workspace_data,
    workspace_figure,
    workspace_paths_figure,
)

__all__ = ["ReportFiles", "build_report"]


@dataclass(frozen=True)
class ReportFiles:
    """What a report consists of, for the caller to write.

    ``html`` is self-contained (figures inline, no remote resources). ``pdf`` is None when
    it was not made; ``pdf_message`` then says why (and what to install when WeasyPrint is
    missing). ``figures`` maps a file name (``"workspace.svg"``) to its bytes. ``warnings``
    lists figures that could not be drawn and WeasyPrint's complaints. ``timings`` [s].
    """

    html: str
    pdf: bytes | None
    pdf_message: str
    figures: dict[str, bytes] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)


class _Figures:
    """Numbers, encodes and collects the figures as the report is assembled."""

    def __init__(self) -> None:
        self.files: dict[str, bytes] = {}
        self.warnings: list[str] = []
        self.count = 0

    def add(self, name: str, make: Callable[[], Any], caption: str, alt: str
            ) -> dict[str, Any] | None:
        try:
            svg = svg_bytes(make())
            w, h = svg_size_px(svg)
        except Exception as exc:  # noqa: BLE001 - one bad figure must not stop the report
            self.warnings.append(f"figure {name} could not be drawn: "
                                 f"{type(exc).__name__}: {exc}")
            return None
        self.count += 1
        self.files[f"{name}.svg"] = svg
        return {"id": f"fig-{name}", "number": self.count, "uri": data_uri(svg,
                                                                          "image/svg+xml"),
                "caption": caption, "alt": alt, "width": w, "height": h}


def _safe_name(text: str, k: int) -> str:
    keep = "".join(ch if ch.isalnum() else "_" for ch in str(text))[:40].strip("_")
    return f"map{k + 1}_{keep}" if keep else f"map{k + 1}"


def _map_summary(mp) -> str:
    cert = np.asarray(mp.certified, bool)
    total = int(cert.size)
    share = 100.0 * int(cert.sum()) / total if total else 0.0
    xs = np.asarray(mp.x, float)
    text = (f"{mp.x_param} from {fmt_number(xs.min(), 4)} to {fmt_number(xs.max(), 4)}")
    if mp.y_param is not None and mp.y is not None:
        ys = np.asarray(mp.y, float)
        text += (f" against {mp.y_param} from {fmt_number(ys.min(), 4)} to "
                 f"{fmt_number(ys.max(), 4)}")
    text += f": certified at {int(cert.sum())} of {total} grid points ({share:.3g} %)."
    return text


def _maps_context(bundle, figs: _Figures) -> list[dict[str, Any]]:
    out = []
    for k, mp in enumerate(bundle.maps):
        base = _safe_name(mp.name, k)
        entries = []
        try:
            made = map_figures(mp)
        except Exception as exc:  # noqa: BLE001
            figs.warnings.append(f"map {mp.name!r} could not be drawn: "
                                 f"{type(exc).__name__}: {exc}")
            made = []
        for suffix, caption, fig in made:
            f = figs.add(f"{base}_{suffix}", lambda fig=fig: fig,
                         f"{mp.name}: {caption}; the star (or dashed line) is the design "
                         "point of the configuration.", f"feasibility map {mp.name} {suffix}")
            if f:
                entries.append(f)
        out.append({"name": mp.name, "summary": _map_summary(mp), "notes": mp.notes,
                    "figures": entries})
    return out


def _sims_context(bundle, figs: _Figures) -> list[dict[str, Any]]:
    config = bundle.config
    tau_max = [float(v) for v in config.vector(config.controller.tau_max)]
    x_d = [float(v) for v in config.task.x_d]
    sI = config.shaping("s_I")
    bound = [float(r * e) for r, e in zip(sI["rho"], sI["eps"])]
    out = []
    for g in group_simulations(bundle.simulations):
        schemes = ", ".join(dict.fromkeys(scheme_label(r.scheme) for r in g.runs))
        f = figs.add(g.key, lambda g=g: simulation_figure(g, tau_max, x_d, bound),
                     f"{g.title}. Rows: applied torque with the limits ±τ̄ = "
                     f"{fmt_number(max(tau_max), 4)} N·m; task-space error per axis; "
                     "integrator output s_I(w) with the Sch.-A bound ±ρ_I ε_I; end-effector "
                     f"path and ‖x̃‖ (log scale). Runs: {schemes}.",
                     f"simulation figure: {g.title}")
        if f:
            out.append({"title": g.title, "paper_figure": g.paper_figure, "figure": f})
    return out


def _paths_figure(bundle, ws, figs: _Figures) -> dict[str, Any] | None:
    """Ω with the joint paths of the nominal runs as configured (two joints only)."""
    if ws.n != 2 or not bundle.simulations:
        return None
    runs = [r for r in bundle.simulations if getattr(r, "variant", "paper") == "paper"
            and r.scenario == "nominal"] or list(bundle.simulations[:4])
    return figs.add("workspace_paths",
                    lambda: workspace_paths_figure(ws, runs, plot_joint_paths),
                    "Joint-space paths q(t) of the nominal runs over the workspace of "
                    "Figure 1. The constants of Theorem 1 are suprema over Ω: a path that "
                    "leaves Ω, or crosses det Ĵ(q) = 0, is outside what the certificate "
                    "covers.", "joint-space paths of the simulations over the workspace")


def build_report(bundle: ReportBundle, *, pdf: bool | None = None) -> ReportFiles:
    """Render the report of ``bundle``.

    ``pdf``: make the PDF (default: ``bundle.config.report.pdf``). Returns the HTML text, the
    PDF bytes (or None with a message) and the figure files.
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    config, cert = bundle.config, bundle.certificate
    figs = _Figures()
    with report_rc():
        ws = workspace_data(bundle)
        ws_fig = figs.add(
            "workspace", lambda: workspace_figure(ws),
            "The workspace Ω of Assumption 1 in joint space (grey), its box and constraints, "
            "and the singular sets det Ĵ(q) = 0 and det J(q) = 0 drawn over a box 15 % wider "
            "on each side; q_e (the equilibrium of x_d), q(0), the witness configurations Wk "
            "of the constants (table below) and the configuration where each condition is "
            "tightest.", "joint-space picture of the workspace")
        paths_fig = _paths_figure(bundle, ws, figs)
        maps = _maps_context(bundle, figs)
        sims = _sims_context(bundle, figs)
    timings["figures"] = time.perf_counter() - t0

    title = config.report.title or f"rnpid-verify report: {config.name}"
    context = {
        "title": title, "config_name": config.name, "description": config.description,
        "version": cert.versions.get("rnpid-verify", ""),
        "sections": SECTIONS, "verdict": verdict_view(cert, config),
        "model": model_view(bundle), "parameters": parameters_rows(config),
        "model_checks": model_check_rows(cert.model_checks),
        "interpretations": interpretation_rows(cert.interpretation),
        "assumptions": assumption_rows(cert.assumptions),
        "constants": constants_rows(cert.constants, ws.witness_label),
        "workspace_figure": ws_fig, "workspace_notes": ws.notes, "paths_figure": paths_fig,
        "workspace_absent": "The workspace figure could not be drawn.",
        "witness_rows": witness_rows(ws),
        "conditions": conditions_rows(cert.conditions, cert.constants,
                                      _lambda_min_K_p(bundle.config)),
        "maps": maps, "sim_groups": sims,
        "metrics": metrics_rows(bundle.simulations, scheme_label),
        "claims": claims_rows(bundle.claims),
        "synthesis": generic_view(bundle.synthesis), "audit": audit_view(bundle.audit),
        "provenance": provenance_view(bundle, timings["figures"]),
    }
    t1 = time.perf_counter()
    html = render_html(context)
    timings["html"] = time.perf_counter() - t1

    warnings = list(figs.warnings)
    want_pdf = config.report.pdf if pdf is None else pdf
    if want_pdf:
        from .pdf import html_to_pdf

        t2 = time.perf_counter()
        pdf_bytes, message, pdf_warnings = html_to_pdf(html)
        timings["pdf"] = time.perf_counter() - t2
        warnings += pdf_warnings
    else:
        pdf_bytes = None
        message = ("PDF not requested (report.pdf = false in the configuration)."
                   if pdf is None else "PDF not requested by the caller.")
    return ReportFiles(html=html, pdf=pdf_bytes, pdf_message=message, figures=figs.files,
                       warnings=tuple(warnings), timings=timings)


def _lambda_min_K_p(config) -> float:
    return float(np.linalg.eigvalsh(config.gains()["K_p"]).min())
