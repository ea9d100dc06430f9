"""Fixtures of the report tests.

The paper example (Section 4, Case 1, ``examples/paper_case1.toml``) is verified and
simulated once per session (about 20 s) and rendered once per session (HTML and PDF, about
15 s); every test module reads that one rendering, with the design stage (fixes, remedies,
sensitivity, synthesis) and the real maps of the run. A second, small bundle (no
simulations, no maps, no PDF) serves the tests of absent inputs and escaping.
"""

from __future__ import annotations

import dataclasses
import inspect
from pathlib import Path

import pytest

from rnpid_verify.config import config_sha256, load_config, read_config_text
from rnpid_verify.reports import ReportBundle, build_report

ROOT = Path(__file__).resolve().parents[2]
PAPER_CASE1 = ROOT / "examples" / "paper_case1.toml"
ARTIFACTS = ROOT / "test-artifacts" / "reports"


def _run(config, text):
    from rnpid_verify import pipeline

    if "stages" in inspect.signature(pipeline.run).parameters:
        stages = pipeline.Stages(**{k: k in ("simulate", "design", "maps") for k in
                                    (f.name for f in dataclasses.fields(pipeline.Stages))
                                    if k != "scheduler"})
        return pipeline.run(config, config_sha256(text), stages=stages)
    return pipeline.run(config, config_sha256(text))


@pytest.fixture(scope="session")
def artifacts() -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS


@pytest.fixture(scope="session")
def paper_text() -> str:
    return read_config_text(PAPER_CASE1)


@pytest.fixture(scope="session")
def paper_run(paper_text):
    """The pipeline on the paper example: certificate, verification, model, simulations."""
    return _run(load_config(PAPER_CASE1), paper_text)


@pytest.fixture(scope="session")
def paper_bundle(paper_run, paper_text) -> ReportBundle:
    sims = list(getattr(paper_run, "simulations", []) or [])
    claims = list(getattr(paper_run, "claims", []) or [])
    if not sims:  # a pipeline without the simulation stage: run Section 4 here
        from rnpid_verify.sim import paper_claims, run_paper_section4

        sims = run_paper_section4(paper_run.model, paper_run.config)
        claims = paper_claims(sims)
    return ReportBundle(config=paper_run.config, config_text=paper_text,
                        certificate=paper_run.certificate,
                        verification=paper_run.verification, model=paper_run.model,
                        simulations=sims, claims=claims, maps=list(paper_run.maps),
                        synthesis=paper_run.synthesis, tuning=paper_run.tuning,
                        timings=dict(paper_run.timings))


@pytest.fixture(scope="session")
def paper_report(paper_bundle):
    """The one full rendering (HTML + PDF) of the paper example."""
    return build_report(paper_bundle, pdf=True)


@pytest.fixture(scope="session")
def paper_html_file(paper_report, artifacts) -> Path:
    path = artifacts / "paper_case1_report.html"
    path.write_text(paper_report.html, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def bare_bundle(paper_bundle) -> ReportBundle:
    """The paper example's certificate without simulations, maps, synthesis or audit."""
    return dataclasses.replace(paper_bundle, simulations=[], claims=[], maps=[],
                               synthesis=None, tuning=None, audit=None)


@pytest.fixture(scope="session")
def bare_report(bare_bundle):
    return build_report(bare_bundle, pdf=False)
