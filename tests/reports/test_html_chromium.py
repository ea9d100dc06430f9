"""The HTML report of the paper example in real headless Chromium (DevTools protocol over
pipes, see :mod:`tests.reports.chromium`): it opens offline, loads every figure, logs no
error and fetches nothing. Screenshots go to ``test-artifacts/reports/`` (gitignored)."""

from __future__ import annotations

import re
from urllib.parse import urlparse

import pytest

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


def test_every_reference_is_inline_or_a_fragment(page):
    bad = [r for r in page.dom["refs"]
           if not (r["value"].startswith("data:") or r["value"].startswith("#"))]
    assert bad == []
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
    for heading in ("1 Verdict", "2 The model", "3 Assumption 1 and the constants",
                    "4 The conditions of Theorem 1", "5 Feasibility maps", "6 Simulations",
                    "8 Provenance"):
        assert heading in text
    assert text.index("1 Verdict") < text.index("2 The model")


def test_screenshot_is_not_blank(page):
    from io import BytesIO

    from PIL import Image, ImageStat

    assert page.screenshots
    first = Image.open(BytesIO(page.screenshots[0])).convert("L")
    assert first.size[0] == 1280
    assert ImageStat.Stat(first).stddev[0] > 10
