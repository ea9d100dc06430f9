"""The PDF of the paper example: same content as the HTML (verdict, constants, conditions),
page numbers, a table of contents with page numbers, bookmarks, pages that are not blank;
and the behaviour without WeasyPrint (no PDF, a message naming what to install, HTML kept).
"""

from __future__ import annotations

import io
import re
import shutil
import subprocess
import sys

import pytest

from rnpid_verify import explain
from rnpid_verify.reports import build_report

pypdf = pytest.importorskip("pypdf")


@pytest.fixture(scope="module")
def pdf(paper_report, artifacts):
    if paper_report.pdf is None:
        pytest.skip(paper_report.pdf_message)
    (artifacts / "paper_case1_report.pdf").write_bytes(paper_report.pdf)
    return pypdf.PdfReader(io.BytesIO(paper_report.pdf))


@pytest.fixture(scope="module")
def pages_text(pdf) -> list[str]:
    return [p.extract_text() or "" for p in pdf.pages]


def _flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


def test_pdf_has_the_verdict_first(pages_text):
    first = _flat(pages_text[0])
    assert "NOT CERTIFIED (VIOLATED)" in first
    assert "Theorem 1 does not cover this design" in first
    assert "sufficient, not necessary" in first


def test_pdf_has_the_constants_table(pages_text, paper_bundle):
    text = _flat(" ".join(pages_text))
    assert "Constants (workspace suprema)" in text
    packed = re.sub(r"\s+", "", text)     # long names wrap inside their narrow column
    for name in paper_bundle.certificate.constants:
        assert name in packed, name
    assert "rigorous lower bound of an infimum" in text


def test_pdf_has_the_conditions(pages_text, paper_bundle):
    text = _flat(" ".join(pages_text))
    assert "The conditions in detail" in text
    for c in paper_bundle.certificate.conditions:
        assert c.equation.split(":")[0] in text
    assert "best fix (one parameter)" in _flat(pages_text[0])
    assert "FAILS" in text and "HOLDS" in text


def test_page_1_is_the_answer(pages_text, paper_bundle):
    """The verdict, the summary sentences and one row per condition with required, actual
    and ratio, all on the first page; the conditions in detail start by page 3."""
    first = _flat(pages_text[0])
    cert = paper_bundle.certificate
    for line in cert.summary:
        assert _flat(line.replace("_", ""))[:50] in first.replace("_", ""), line
    for c in cert.conditions:
        assert re.search(re.escape(explain.fmt(c.ratio, 3)), first), c.id
        assert explain.fmt(c.required, 4) in first and explain.fmt(c.actual, 4) in first
    start = next(k for k, t in enumerate(pages_text) if "2 The conditions in detail" in _flat(t))
    assert start <= 2


def test_pdf_has_page_numbers_toc_and_bookmarks(pdf, pages_text):
    n = len(pdf.pages)
    assert n >= 8
    for k in (1, n):
        assert f"page {k} of {n}" in _flat(pages_text[k - 1])
    toc_page = next(t for t in pages_text if "Contents" in t)
    toc = _flat(toc_page)
    names = ("The answer", "The model", "Simulations by paper figure",
             "Data files and provenance")
    pages = {name: int(p) for name, p in re.findall(
        r"(" + "|".join(names) + r")[\s.]*?(\d+)", toc)}
    assert pages.get("The answer") == 1
    assert 1 < pages["Simulations by paper figure"] < pages["The model"] < \
        pages["Data files and provenance"] <= n
    assert "10 Data files and provenance" in _flat(pages_text[pages["Data files and provenance"]
                                                               - 1])
    titles = list(_outline_titles(pdf.outline))
    assert any("The answer" in t for t in titles) and any("provenance" in t for t in titles)


def _outline_titles(items):
    for item in items:
        if isinstance(item, list):
            yield from _outline_titles(item)
        else:
            yield item.title


def test_pdf_warnings_are_empty(pdf, paper_report):
    assert paper_report.warnings == ()


@pytest.mark.skipif(shutil.which("pdftoppm") is None, reason="pdftoppm is not installed")
@pytest.mark.parametrize("page", [1, 7])
def test_pdf_page_renders_and_is_not_blank(pdf, paper_report, artifacts, tmp_path, page):
    from PIL import Image, ImageStat

    src = tmp_path / "report.pdf"
    src.write_bytes(paper_report.pdf)
    out = tmp_path / "page"
    subprocess.run(["pdftoppm", "-r", "60", "-png", "-f", str(page), "-l", str(page),
                    "-singlefile", str(src), str(out)], check=True, timeout=60)
    png = out.with_suffix(".png")
    (artifacts / f"paper_case1_pdf_page_{page}.png").write_bytes(png.read_bytes())
    im = Image.open(png).convert("L")
    assert ImageStat.Stat(im).stddev[0] > 10        # not a blank page
    assert min(im.getextrema()) < 80                # dark ink somewhere


def test_missing_pdf_backend_gives_a_message_and_keeps_html(bare_bundle, monkeypatch):
    monkeypatch.setitem(sys.modules, "weasyprint", None)   # import weasyprint -> ImportError
    files = build_report(bare_bundle, pdf=True)
    assert files.pdf is None
    assert "pip install" in files.pdf_message and "weasyprint" in files.pdf_message.lower()
    assert "Pango" in files.pdf_message
    assert "NOT CERTIFIED (VIOLATED)" in files.html


def test_pdf_can_be_switched_off(bare_report):
    assert bare_report.pdf is None
    assert "not requested" in bare_report.pdf_message


def test_the_pdf_laid_out_alongside_the_callers_work_is_the_pdf_made_here(bare_bundle,
                                                                        monkeypatch):
    """``meanwhile`` runs in this process while a forked child lays out the PDF; the PDF is
    the one laid out here (page for page, text for text but the seconds the provenance
    reports), and an exception of ``meanwhile`` is raised."""
    import os

    from rnpid_verify import scaleout

    ran = []
    alongside = build_report(bare_bundle, pdf=True, meanwhile=lambda: ran.append(os.getpid()))
    assert ran == [os.getpid()]
    if alongside.pdf is None:
        pytest.skip(alongside.pdf_message)
    monkeypatch.setattr(scaleout, "_may_fork", lambda: False)
    here = build_report(bare_bundle, pdf=True)
    texts = [[re.sub(r"\d+", "#", page.extract_text())
              for page in pypdf.PdfReader(io.BytesIO(files.pdf)).pages]
             for files in (alongside, here)]
    assert len(texts[0]) > 3 and texts[0] == texts[1]

    def fails():
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        build_report(bare_bundle, pdf=True, meanwhile=fails)
