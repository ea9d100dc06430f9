"""``build_report(bundle) -> ReportFiles``: the figures, the HTML and the PDF of one run.

Pure rendering: the bundle holds every result; nothing here verifies, simulates, reads or
writes files. The caller (the CLI) writes ``ReportFiles.html``, ``.pdf`` (when not None) and
each of ``.figures``.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import explain
from ..design.axes import basis
from ..design.remedies import apply_changes
from ..errors import ConfigError
from ..scaleout import forked_map, in_background
from .bundle import ReportBundle
from .context import (
    SECTIONS,
    answer_view,
    assumption_rows,
    audit_view,
    claims_rows,
    closed_loop_view,
    conditions_rows,
    constants_rows,
    data_files,
    interpretation_rows,
    metrics_rows,
    model_check_rows,
    model_view,
    parameters_rows,
    provenance_view,
    remedies_view,
    runs_rows,
    sensitivity_view,
    synthesis_view,
    tuning_view,
    verdict_view,
)
from .figure_style import PDF_DPI, data_uri, report_rc, svg_and_png, svg_size_px
from .formatting import fmt_number
from .map_figures import map_figures, map_sentence
from .render_html import render_html
from .simulation_figures import (
    arm_figure,
    coinciding_runs,
    group_simulations,
    plot_joint_paths,
    scheme_label,
    simulation_figure,
)
from .stability_figures import basin_caption, basin_figure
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


@dataclass(eq=False)
class _Pending:
    """A figure asked for and not drawn yet: its place in the report's context until
    :meth:`_Figures.resolve` puts the drawn figure (or nothing) there."""

    name: str
    make: Callable[[], Any]
    caption: str
    alt: str


def _draw(make: Callable[[], Any], raster: bool) -> tuple[bytes, float, float, bytes | None]:
    """(SVG, its width and height [px], PNG for the PDF or None) of the figure ``make()``."""
    svg, png = svg_and_png(make(), PDF_DPI if raster else None)
    w, h = svg_size_px(svg)
    return svg, w, h, png


class _Figures:
    """Collects the figures as the report's context is assembled, draws them all at once
    (:meth:`draw`: in forked processes, one figure per task, since each is independent
    of the others and Matplotlib's text layout is most of the report's time), then numbers
    and encodes them.

    With ``raster`` each figure is also drawn as a PNG for the PDF: WeasyPrint draws an
    inline SVG node by node in Python (about 15 s for the report's ~30 000 nodes, most of
    them glyphs of the labels), a raster image at once; the HTML and the figure files keep
    the vectors."""

    def __init__(self, raster: bool = False) -> None:
        self.files: dict[str, bytes] = {}
        self.warnings: list[str] = []
        self.count = 0
        self.raster = raster
        self.pdf_uris: dict[str, str] = {}   # SVG data URI -> PNG data URI
        self._pending: list[_Pending] = []
        self._drawn: dict[int, dict[str, Any] | None] = {}   # id(pending) -> figure

    def add(self, name: str, make: Callable[[], Any], caption: str, alt: str) -> _Pending:
        """Ask for the figure ``make()``; it is drawn by :meth:`draw`."""
        pending = _Pending(name, make, caption, alt)
        self._pending.append(pending)
        return pending

    def draw(self, workers: int | None = None) -> None:
        """Draw every figure asked for (``workers``: forked processes, default the cores
        available), numbered in the order they were asked for. A figure that fails is
        left out with a warning: one bad figure must not stop the report."""
        def task(k: int):
            try:
                return _draw(self._pending[k].make, self.raster)
            except Exception as exc:  # noqa: BLE001 - reported, the others are drawn
                return f"{type(exc).__name__}: {exc}"

        for pending, drawn in zip(self._pending, forked_map(task, len(self._pending),
                                                            workers)):
            self._drawn[id(pending)] = self._entry(pending, drawn)

    def _entry(self, pending: _Pending, drawn) -> dict[str, Any] | None:
        if isinstance(drawn, str):
            self.warnings.append(f"figure {pending.name} could not be drawn: {drawn}")
            return None
        svg, w, h, png = drawn
        self.count += 1
        self.files[f"{pending.name}.svg"] = svg
        uri = data_uri(svg, "image/svg+xml")
        if png is not None:
            self.pdf_uris[uri] = data_uri(png, "image/png")
        return {"id": f"fig-{pending.name}", "number": self.count, "uri": uri,
                "caption": pending.caption, "alt": pending.alt, "width": w, "height": h}

    def resolve(self, obj: Any) -> Any:
        """``obj`` (the context: dicts and lists) with each figure asked for replaced by the
        drawn one; one that could not be drawn becomes None, or leaves its list."""
        if isinstance(obj, _Pending):
            return self._drawn[id(obj)]
        if isinstance(obj, dict):
            return {k: self.resolve(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [self.resolve(v) for v in obj
                    if not (isinstance(v, _Pending) and self._drawn[id(v)] is None)]
        return obj

    def for_pdf(self, html: str) -> str:
        """``html`` with each figure's SVG replaced by its PNG (same size on the page)."""
        for svg_uri, png_uri in self.pdf_uris.items():
            html = html.replace(svg_uri, png_uri)
        return html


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


def _map_point(config, mp) -> tuple[float, float | None] | None:
    """The coordinates of a configuration on a map's axes (K = k·K̂: k = λ_max or max)."""
    try:
        b = basis(config)
        x = b.design(mp.x_param) if mp.x_param != "p" else None
        y = None if mp.y_param is None else (b.design(mp.y_param) if mp.y_param != "p"
                                             else None)
    except (KeyError, ValueError):
        return None
    return None if x is None else (float(x), None if y is None else float(y))


def _map_markers(bundle, mp) -> list[dict[str, Any]]:
    """The synthesis candidate and the remedies where they differ from the design on the
    map's axes."""
    out = []
    design = mp.design_point
    syn = bundle.synthesis
    cands = []
    if syn is not None and getattr(syn, "config", None) is not None:
        cands.append(("synthesis", "SDP synthesis candidate", syn.config))
    for k, r in enumerate(bundle.certificate.remedies):
        try:
            cands.append(("remedy", f"remedy {k + 1}", apply_changes(bundle.config,
                                                                      r["changes"])))
        except ConfigError:
            continue
    for kind, label, cfg in cands:
        pt = _map_point(cfg, mp)
        if pt is None or (pt[0] == design[0] and pt[1] == design[1]):
            continue
        out.append({"label": label, "x": pt[0], "y": pt[1], "kind": kind})
    return out


def _maps_context(bundle, figs: _Figures) -> list[dict[str, Any]]:
    out = []
    for k, mp in enumerate(bundle.maps):
        base = _safe_name(mp.name, k)
        sentence = None
        try:
            sentence = map_sentence(mp)
            made = map_figures(mp, markers=_map_markers(bundle, mp))
        except Exception as exc:  # noqa: BLE001 - one bad map must not stop the report
            figs.warnings.append(f"map {mp.name!r} could not be drawn: "
                                 f"{type(exc).__name__}: {exc}")
            made = []
        entries = [figs.add(f"{base}_{suffix}", lambda fig=fig: fig, f"{mp.name}: {caption}",
                            f"feasibility map {mp.name} {suffix}")
                   for suffix, caption, fig in made]
        out.append({"name": mp.name, "summary": _map_summary(mp), "notes": mp.notes,
                    "sentence": sentence, "figures": entries})
    return out


_NUMBERS = re.compile(r"\d+")


def _figure_numbers(text: str) -> set[int]:
    return {int(x) for x in _NUMBERS.findall(text or "")}


def _sims_context(bundle, figs: _Figures) -> list[dict[str, Any]]:
    """One block per simulation group (a paper figure or an extra run): the claims about it,
    why they hold or fail (where the runs went), and the panels."""
    config = bundle.config
    tau_max = [float(v) for v in config.vector(config.controller.tau_max)]
    x_d = [float(v) for v in config.task.x_d]
    sI = config.shaping("s_I")
    bound = [float(m * e) for m, e in zip(sI["m"], sI["eps"])]
    c28 = bundle.certificate.condition("28") or bundle.certificate.condition("48_49")
    required = list(c28.required) if c28 is not None and c28.required is not None else None
    configured = config.controller.law
    claims = list(bundle.claims)
    used: set[int] = set()
    out = []
    for g in group_simulations(bundle.simulations):
        nums = _figure_numbers(g.paper_figure)
        case = next((getattr(r, "paper_case", None) for r in g.runs), None)
        mine = []
        for k, c in enumerate(claims):
            if k not in used and nums and c.case == case and _figure_numbers(c.figure) & nums:
                mine.append(c)
                used.add(k)
        groups = coinciding_runs(list(g.runs))
        coincide = " ".join(f"{', '.join(grp)} coincide on these axes (their curves are "
                            f"identical), drawn with offset markers." for grp in groups)
        f = figs.add(g.key, lambda g=g: simulation_figure(
            g, tau_max, x_d, bound, s_I_required=required, configured=configured),
            f"{g.title}. Rows: commanded and applied torque with ±τ̄ = "
            f"{fmt_number(max(tau_max), 4)} N·m; task-space error; the integrator state w and "
            "its shaped value s_I(w) with the bound ±m_Iε_I and the level s_I(w₀) that holding "
            "gravity at q_e requires; end-effector path and ‖x̃‖ (log scale). " + coincide,
            f"simulation figure: {g.title}")
        out.append({"id": f"sim-{g.key}", "title": g.title, "paper_figure": g.paper_figure,
                    "claims": claims_rows(mine), "figure": f, "coincide": coincide,
                    "why": explain.runs_line(g.runs, scheme_label),
                    "decay": [explain.decay_line(r, scheme_label) for r in g.runs
                              if r.scheme == configured]})
    return out


def _arm_figure(bundle, figs: _Figures) -> dict[str, Any] | None:
    """The arm in task space at q(0), q_e and the mirror configuration, over the image of Ω."""
    ver, model = bundle.verification, bundle.model
    if ver is None or model is None or model.n != 2 or ver.equilibrium is None:
        return None
    eq = ver.assumption("unique_equilibrium")
    q0_result = ver.assumption("q0_in_workspace")
    mirror = next((np.asarray(s["q"]) for s in (eq.data.get("solutions", []) if eq else [])
                   if s["role"] == "mirror"), None)
    rng = np.random.default_rng(0)
    Z = ver.region.box.sample(3000, rng)
    Z = Z[ver.region.feasible_mask(Z)]
    q0 = None if q0_result is None else q0_result.witness_q
    return figs.add("arm", lambda: arm_figure(model, q0, ver.equilibrium.center, mirror, Z,
                                              bundle.config.task.x_d),
                    "The arm in task space at q(0), at the equilibrium q_e of x_d and at the "
                    "mirror configuration (the other elbow branch), over the image x(Ω) of the "
                    "workspace: the certificate covers motions that stay in Ω.",
                    "the arm at q(0), q_e and the mirror configuration")


def _paths_figure(bundle, ws, figs: _Figures) -> dict[str, Any] | None:
    """Ω with the joint paths of the nominal runs as configured (two joints only)."""
    if ws.n != 2 or not bundle.simulations:
        return None
    runs = [r for r in bundle.simulations if getattr(r, "variant", "paper") == "paper"
            and r.scenario == "nominal"] or list(bundle.simulations[:4])
    return figs.add("workspace_paths",
                    lambda: workspace_paths_figure(ws, runs, plot_joint_paths),
                    "Joint-space paths q(t) of the nominal runs over the workspace of the "
                    "figure in Section 8. The constants of Theorem 1 are suprema over Ω: a path "
                    "that leaves Ω, or crosses det Ĵ(q) = 0, is outside what the certificate "
                    "covers.", "joint-space paths of the simulations over the workspace")


def _basin_figure(bundle, ws, figs: _Figures) -> dict[str, Any] | None:
    """The closed-loop stage's basin map over Ω, with the resting points and the proved
    regions of attraction (when the stage ran and made one)."""
    result = bundle.stability
    if result is None or result.basin is None:
        return None
    return figs.add("basin", lambda: basin_figure(result, ws), basin_caption(result),
                    "basin map of the closed loop over the workspace")


def build_report(bundle: ReportBundle, *, pdf: bool | None = None,
                 meanwhile: Callable[[], None] | None = None) -> ReportFiles:
    """Render the report of ``bundle``.

    ``pdf``: make the PDF (default: ``bundle.config.report.pdf``). Returns the HTML text, the
    PDF bytes (or None with a message) and the figure files. ``meanwhile()`` (the caller's
    other work, e.g. writing the run's data files) runs while WeasyPrint lays out the PDF
    in a forked child, which leaves the second core idle otherwise; an exception it raises
    stops the child and is raised here.
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    config, cert = bundle.config, bundle.certificate
    want_pdf = config.report.pdf if pdf is None else pdf
    figs = _Figures(raster=want_pdf)
    with report_rc():
        ws = workspace_data(bundle)
        ws_fig = figs.add(
            "workspace", lambda: workspace_figure(ws),
            "The workspace Ω of Assumption 1 in joint space (grey), its box and constraints, "
            "and the singular sets det Ĵ(q) = 0 and det J(q) = 0 drawn over a box 15 % wider "
            "on each side; q_e (the equilibrium of x_d), q(0), the witness configurations Wk "
            "of the constants (table below) and the configuration where each condition is "
            "tightest.", "joint-space picture of the workspace")
        sims = _sims_context(bundle, figs)
        arm_fig = _arm_figure(bundle, figs)
        paths_fig = _paths_figure(bundle, ws, figs)
        maps = _maps_context(bundle, figs)
        basin_fig = _basin_figure(bundle, ws, figs)
        figs.draw()
    timings["figures"] = time.perf_counter() - t0

    title = config.report.title or f"rnpid-verify report: {config.name}"
    context = {
        "title": title, "config_name": config.name, "description": config.description,
        "version": cert.versions.get("rnpid-verify", ""),
        "sections": SECTIONS, "verdict": verdict_view(cert, config),
        "answer": answer_view(bundle, scheme_label),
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
        "sensitivity": sensitivity_view(cert), "remedies": remedies_view(cert),
        "maps": maps, "sim_blocks": sims, "arm_figure": arm_fig, "level_figure": None,
        "runs": runs_rows(bundle.simulations, scheme_label),
        "metrics": metrics_rows(bundle.simulations, scheme_label),
        "claims": claims_rows(bundle.claims),
        "synthesis": synthesis_view(bundle.synthesis), "tuning": tuning_view(bundle.tuning),
        "audit": audit_view(bundle.audit), "data_files": data_files(bundle),
        "closed_loop": closed_loop_view(bundle.stability, cert.closed_loop, basin_fig),
        "provenance": provenance_view(bundle, timings["figures"]),
    }
    context = figs.resolve(context)
    t1 = time.perf_counter()
    html = render_html(context)
    timings["html"] = time.perf_counter() - t1

    warnings = list(figs.warnings)
    if want_pdf:
        from .pdf import html_to_pdf

        pdf_html = figs.for_pdf(html)
        with in_background(lambda: html_to_pdf(pdf_html)) as job:
            if meanwhile:
                meanwhile()
            pdf_bytes, message, pdf_warnings = job.result()
        timings["pdf"] = job.seconds
        warnings += pdf_warnings
    else:
        if meanwhile:
            meanwhile()
        pdf_bytes = None
        message = ("PDF not requested (report.pdf = false in the configuration)."
                   if pdf is None else "PDF not requested by the caller.")
    return ReportFiles(html=html, pdf=pdf_bytes, pdf_message=message, figures=figs.files,
                       warnings=tuple(warnings), timings=timings)


def _lambda_min_K_p(config) -> float:
    return float(np.linalg.eigvalsh(config.gains()["K_p"]).min())
