"""Reports of a run: HTML (self-contained), PDF (WeasyPrint) and figure files, rendered from
a :class:`ReportBundle`. Rendering only: no verification, no simulation, no file I/O.

Public API::

    build_report(bundle, *, pdf=None) -> ReportFiles
    ReportFiles(html, pdf, pdf_message, figures, warnings, timings)
    ReportBundle(config, config_text, certificate, verification, model, simulations,
                 claims, maps, synthesis, audit, timings)

Plotting functions (take an ``Axes`` or return a ``Figure``) live in
:mod:`.workspace_figure`, :mod:`.simulation_figures` and :mod:`.map_figures`.
"""

from .build import ReportFiles, build_report
from .bundle import ReportBundle

__all__ = ["build_report", "ReportFiles", "ReportBundle"]
