"""The Python API: the job of ``rnpid-verify`` as functions, for notebooks and scripts.

::

    config = load_config("examples/certified_two_link.toml")   # or Config.from_dict(mapping)
    cert = certify(config, design=False)                        # -> Certificate
    result = run(config, simulate=False, maps=False, audit=False)   # -> RunResult
    result = with_simulations(result)    # also with_stability, with_design, with_maps, with_audit
    files = report(result)               # -> ReportFiles: html, pdf, figures

Every function takes objects and returns new ones (a :class:`RunResult` is frozen; the
``with_*`` stages return a copy with their results and the certificate assembled again).
Nothing here writes a file, prints, checks the memory and time budget or handles signals:
that is the CLI's part (:mod:`rnpid_verify.cli`), which calls these same functions.

The stages are :mod:`rnpid_verify.pipeline`'s own; this module adds only reading a
configuration from a path and giving the run its configuration text and hash.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from . import pipeline
from .certificate import Certificate
from .config import Config, config_sha256, load_config, parse_config_text, read_config_text
from .pipeline import (
    Progress,
    RunResult,
    with_audit,
    with_design,
    with_maps,
    with_simulations,
    with_stability,
)

if TYPE_CHECKING:
    from .reports import ReportFiles

__all__ = ["load_config", "Config", "Certificate", "RunResult", "run", "certify",
           "with_stability", "with_simulations", "with_design", "with_maps", "with_audit",
           "report"]

ConfigSource = Config | str | os.PathLike


def _source(config: ConfigSource, config_text: str | None) -> tuple[Config, str]:
    """The configuration and the text it is recorded as: a path is read and parsed (its text
    is what the CLI hashes); a :class:`Config` is recorded as ``config_text`` when given, else
    as its validated values in JSON (``Infinity`` for ``controller.s_I.eps = inf``), which
    :meth:`Config.from_dict` reads back into an equal Config."""
    if isinstance(config, Config):
        if config_text is None:
            config_text = json.dumps(config.model_dump(), indent=2, ensure_ascii=False) + "\n"
        return config, config_text
    if not isinstance(config, (str, os.PathLike)):
        raise TypeError(f"config must be a Config or the path of a TOML file, not "
                        f"{type(config).__name__}")
    if config_text is not None:
        raise TypeError("config_text goes with a Config; a path's text is read from the file")
    text = read_config_text(config)
    return parse_config_text(text, Path(config).name, folder=Path(config).parent), text


def run(config: ConfigSource, *, design: bool = True, simulate: bool = True,
        maps: bool = True, audit: bool = True, stability: bool = True,
        scheduler: str | None = None,
        config_text: str | None = None, progress: Progress | None = None) -> RunResult:
    """The whole job of ``rnpid-verify CONFIG``, or the stages selected, as a RunResult.

    Parameters
    ----------
    config : Config or path
        The configuration, or the path of its TOML file (read with
        :func:`~rnpid_verify.config.load_config`'s checks).
    design, simulate, maps, audit, stability : bool
        Run the design answers (fixes, sensitivity, synthesis, remedies), the simulations
        (and the Monte-Carlo campaign), the feasibility maps, the audit of the proof, the
        closed loop's stability beyond Theorem 1. The derivation and the verification always
        run.
    scheduler : str, optional
        Address of a Dask scheduler for the sweeps; default the cores of this machine.
    config_text : str, optional
        For a Config, the text it was parsed from. The certificate's ``config_sha256`` is the
        SHA-256 of the configuration text: of the file for a path (as the CLI records it),
        else of ``config_text``, or of the Config's validated values in JSON when it is not
        given. The text is kept as ``RunResult.config_text`` for the report.
    progress : callable, optional
        ``progress(stage, fraction, message)``, called as the stages advance.

    Returns
    -------
    RunResult
        The certificate (``.certificate``) and every stage's results.
    """
    config, text = _source(config, config_text)
    stages = pipeline.Stages(simulate=simulate, maps=maps, audit=audit, design=design,
                             scheduler=scheduler, stability=stability)
    # pipeline.run is looked up on the module, so that a caller may wrap it (benchmarks do)
    result = pipeline.run(config, config_sha256(text), progress=progress or _quiet,
                          stages=stages)
    return dataclasses.replace(result, config_text=text)


def certify(config: ConfigSource, *, design: bool = True, config_text: str | None = None,
            progress: Progress | None = None) -> Certificate:
    """The certificate of Theorem 1 for ``config``: the derivation, the verification and,
    unless ``design=False``, the design answers (fixes, sensitivity, synthesis, remedies).

    The audit of the proof is not run; ``with_audit(run(config, ...))`` applies its verdict
    policy (a CERTIFIED design whose proof is refuted becomes INCONCLUSIVE). ``config``,
    ``config_text`` and ``progress`` are as for :func:`run`.
    """
    return run(config, design=design, simulate=False, maps=False, audit=False,
               stability=False, config_text=config_text, progress=progress).certificate


def report(result: RunResult, *, pdf: bool | None = None,
           meanwhile: Callable[[], None] | None = None) -> ReportFiles:
    """The report of ``result``: a :class:`~rnpid_verify.reports.ReportFiles` with the
    self-contained HTML, the PDF bytes (``pdf``: default ``report.pdf`` of the config; None
    with ``pdf_message`` when WeasyPrint cannot make it) and the figure files. It renders
    what the run holds and leaves out what a stage that did not run would have added.
    ``meanwhile()`` runs here while the PDF is laid out (in a forked child)."""
    from .reports import ReportBundle, build_report  # matplotlib: loaded for a report only

    bundle = ReportBundle(config=result.config, config_text=result.config_text,
                          certificate=result.certificate, verification=result.verification,
                          model=result.model, simulations=result.simulations,
                          claims=result.claims, maps=result.maps, synthesis=result.synthesis,
                          tuning=result.tuning, audit=result.audit, timings=result.timings,
                          stability=result.stability)
    return build_report(bundle, pdf=pdf, meanwhile=meanwhile)


def _quiet(stage: str, fraction: float, message: str) -> None:
    pass
