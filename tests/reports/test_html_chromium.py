"""The HTML report of the paper example in real headless Chromium (DevTools protocol over
pipes, see :mod:`tests.reports.chromium`): it opens offline, loads every figure, logs no
error and fetches nothing. Screenshots go to ``test-artifacts/reports/`` (gitignored)."""

from __future__ import annotations

import re
from urllib.parse import urlparse

import pytest

from rnpid_verify import explain

from .chromium import chromium_available, load_page

pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(not chromium_available(), reason="chromium is not installed")]


@pytest.fixture(scope="module")
def page(paper_html_file, artifacts):
    report = load_page(paper_html_file)
    for old in artifacts.glob("paper_case1_screenshot_*.png"):
        old.unlink()
    for k, png in enumerate(report.screenshots):
        (artifacts / f"paper_case1_screenshot_{k + 1:02d}.png").write_bytes(png)
    (artifacts / "paper_case1_chromium_stderr.txt").write_text(report.stderr)
    return report


def test_page_loads_without_console_errors(page):
    assert page.errors == []
    assert page.dom["title"].startswith("rnpid-verify report")


def test_no_network_requests(page, paper_html_file):
    own = paper_html_file.resolve().as_uri()
    others = [u for u in page.requests if u != own and urlparse(u).scheme != "data"]
    assert others == []
    assert page.failed_requests == []


def test_every_reference_is_inline_a_fragment_or_a_data_file_beside_it(page, paper_bundle):
    from rnpid_verify.reports.context import data_files

    files = {path for path, _ in data_files(paper_bundle)}
    bad = [r for r in page.dom["refs"]
           if not (r["value"].startswith("data:") or r["value"].startswith("#")
                   or (r["tag"] == "A" and r["value"] in files))]
    assert bad == []
    assert "certificate.json" in {r["value"] for r in page.dom["refs"]}
    assert page.dom["css"] == []          # no url(...) in any stylesheet
    assert page.dom["scripts"] == 0


def test_chromium_log_shows_no_fetch(page):
    fetches = [line for line in page.stderr.splitlines()
               if re.search(r"https?://|net::ERR_|Failed to load resource|CONSOLE\(", line)]
    assert fetches == []


def test_every_figure_loads(page, paper_report):
    imgs = page.dom["imgs"]
    assert len(imgs) == len(paper_report.figures) >= 6
    for img in imgs:
        assert img["complete"] and img["w"] > 0 and img["h"] > 0, img
        assert img["rw"] > 100 and img["rh"] > 50, img
    for svg in page.dom["svgs"]:
        assert svg["rw"] > 0 and svg["rh"] > 0


def test_verdict_and_sections_are_shown(page):
    text = page.dom["text"]
    assert "NOT CERTIFIED (VIOLATED): Theorem 1 does not cover this design" in text
    assert "sufficient, not necessary" in text
    heads = ("1 The answer", "2 The conditions in detail", "3 Sensitivity to Ω and p",
             "4 Simulations by paper figure", "5 Feasibility maps", "7 The model",
             "8 Assumption 1 and the constants", "10 Data files and provenance")
    for heading in heads:
        assert heading in text
    assert [text.index(h) for h in heads] == sorted(text.index(h) for h in heads)
    assert page.dom["sidePosition"] == "fixed"       # the side contents stay in view


def test_the_first_screen_is_the_answer(page, paper_bundle):
    """Without scrolling: the verdict, the summary sentence and one row per condition with
    its required, actual and ratio."""
    cert = paper_bundle.certificate
    screen = page.dom["viewport"]
    assert page.dom["verdict"]["bottom"] <= screen
    assert page.dom["summary"]["bottom"] <= screen
    assert cert.summary[0].split(" — ")[0][:40] in page.dom["summary"]["text"].replace("\n", " ")
    rows = page.dom["answer"]
    assert len(rows) == len(cert.conditions)
    assert all(r["bottom"] <= screen for r in rows)
    for r, c in zip(rows, cert.conditions):
        assert r["cells"][0] == c.equation.replace("_", "")     # K_v shows as K<sub>v</sub>
        assert r["cells"][4] == explain.fmt(c.ratio, 3)
        assert r["cells"][2] == explain.fmt(c.required, 4)


def test_screenshot_is_not_blank(page):
    from io import BytesIO

    from PIL import Image, ImageStat

    assert page.screenshots
    first = Image.open(BytesIO(page.screenshots[0])).convert("L")
    assert first.size[0] == 1280
    assert ImageStat.Stat(first).stddev[0] > 10
