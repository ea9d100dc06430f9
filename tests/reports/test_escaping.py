"""Nothing from the configuration can inject markup: a name, description and title with
HTML in them appear as text, and the page holds no script element from them."""

from __future__ import annotations

import dataclasses
import html
import tomllib
from html.parser import HTMLParser

import pytest

from rnpid_verify.config import config_sha256, parse_config
from rnpid_verify.reports import ReportBundle, build_report

from .chromium import chromium_available, load_page

NAME = "<script>alert(1)</script>"
DESCRIPTION = 'x <img src=x onerror="alert(2)"> & </td></table><b>bold</b>'
TITLE = "</title><script>alert(3)</script>"


class _Elements(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


@pytest.fixture(scope="module")
def hostile(paper_text, bare_bundle, artifacts):
    lines = paper_text.splitlines()
    lines = [f"name = {NAME!r}".replace("'", '"') if ln.startswith("name =") else
             f"description = '{DESCRIPTION}'" if ln.startswith("description =") else ln
             for ln in lines]
    text = "\n".join(lines) + f"\n\n[report]\ntitle = '{TITLE}'\n"
    config = parse_config(tomllib.loads(text))
    assert config.name == NAME and config.description == DESCRIPTION
    cert = dataclasses.replace(bare_bundle.certificate, config_sha256=config_sha256(text),
                               provenance={**bare_bundle.certificate.provenance,
                                           "config_name": NAME})
    bundle = ReportBundle(config=config, config_text=text, certificate=cert,
                          verification=bare_bundle.verification, model=bare_bundle.model)
    files = build_report(bundle, pdf=False)
    path = artifacts / "hostile_name_report.html"
    path.write_text(files.html, encoding="utf-8")
    return files, path


def test_hostile_strings_are_escaped(hostile):
    files, _ = hostile
    page = files.html
    assert html.escape(NAME, quote=False) in page
    assert NAME not in page
    assert "<img src=x" not in page and "<b>bold</b>" not in page
    assert "</title><script>" not in page
    parser = _Elements()
    parser.feed(page)
    tags = [t for t, _ in parser.tags]
    assert "script" not in tags
    assert "b" not in tags
    assert all(not any(k.startswith("on") for k in a) for _, a in parser.tags)
    text = "".join(parser.text)
    assert NAME in text and DESCRIPTION in text and TITLE in text
    assert tags.count("title") == 1


@pytest.mark.browser
@pytest.mark.skipif(not chromium_available(), reason="chromium is not installed")
def test_hostile_strings_show_as_text_in_chromium(hostile):
    _, path = hostile
    page = load_page(path, max_height=1)
    assert page.dom["scripts"] == 0
    assert page.errors == []
    assert NAME in page.dom["text"] and DESCRIPTION in page.dom["text"]
    assert page.dom["title"] == TITLE
    own = path.resolve().as_uri()
    assert [u for u in page.requests if u != own and not u.startswith("data:")] == []
