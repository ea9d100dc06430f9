"""The PDF: WeasyPrint renders the report's HTML with its print stylesheet (page numbers, a
table of contents with page numbers). WeasyPrint is optional at run time: without it (or
without Pango) the PDF is None and a message says what to install."""

from __future__ import annotations

import logging
from contextlib import contextmanager

__all__ = ["html_to_pdf", "PDF_INSTALL_HINT"]

PDF_INSTALL_HINT = ("install WeasyPrint (pip install 'weasyprint>=60') and the Pango library "
                    "it needs (Debian/Ubuntu: apt-get install libpango-1.0-0 "
                    "libpangoft2-1.0-0; macOS: brew install pango)")


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(f"WeasyPrint {record.levelname.lower()}: {record.getMessage()}")


@contextmanager
def _collect_weasyprint_messages():
    logger = logging.getLogger("weasyprint")
    handler = _Collect()
    logger.addHandler(handler)
    try:
        yield handler.messages
    finally:
        logger.removeHandler(handler)


def _data_only_fetcher(weasyprint):
    """A URL fetcher that only serves ``data:`` URLs: the PDF never touches the network or
    the file system, whatever the HTML contains."""
    try:
        from weasyprint.urls import URLFetcher
    except ImportError:  # WeasyPrint < 68: fetchers are functions
        def fetch(url, *args, **kwargs):
            if not str(url).startswith("data:"):
                raise ValueError(f"the report is self-contained; refusing to fetch {url!r}")
            return weasyprint.default_url_fetcher(url, *args, **kwargs)
        return fetch
    return URLFetcher(allowed_protocols=["data"])


def html_to_pdf(html: str) -> tuple[bytes | None, str, list[str]]:
    """(PDF bytes or None, message, WeasyPrint warnings). The message is empty on success
    and says what to install when WeasyPrint cannot be loaded."""
    try:
        import weasyprint
    except (ImportError, OSError) as exc:   # OSError: WeasyPrint present, Pango missing
        return None, (f"PDF not written: WeasyPrint could not be loaded "
                      f"({type(exc).__name__}: {exc}); {PDF_INSTALL_HINT}. The HTML report "
                      f"has the same content."), []
    with _collect_weasyprint_messages() as messages:
        doc = weasyprint.HTML(string=html, base_url=None,
                              url_fetcher=_data_only_fetcher(weasyprint))
        pdf = doc.write_pdf()
    return pdf, "", list(messages)
