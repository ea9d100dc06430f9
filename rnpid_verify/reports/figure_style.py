"""How report figures look and how they become bytes: line styles that survive grey print,
the categorical palettes, and SVG/PNG encoding without pyplot's global state.

Figures are :class:`matplotlib.figure.Figure` objects made here, never through ``pyplot``,
so nothing is registered with a GUI backend, nothing needs ``plt.close`` and nothing is
shown; PNG output goes through the Agg canvas.
"""

from __future__ import annotations

import base64
import io
import re
from contextlib import contextmanager
from dataclasses import dataclass

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.backends.backend_svg import FigureCanvasSVG
from matplotlib.figure import Figure

__all__ = ["LineStyle", "scheme_style", "new_figure", "svg_bytes", "png_bytes", "svg_and_png",
           "data_uri",
           "PDF_DPI", "report_rc", "svg_size_px", "GREY_SAFE", "STATUS_COLOURS", "STATUS_HATCHES",
           "PNG_DPI",
           "CONFIGURATION_STYLES"]

PNG_DPI = 150   # print quality for the PNG copies (A4 at ~7 in width is ~1000 px)
PDF_DPI = 150   # the PDF's raster figures: crisp in print, drawn at once by WeasyPrint

# Okabe-Ito colours, ordered so that neighbours also differ in lightness in grey print.
GREY_SAFE = ("#000000", "#E69F00", "#0072B2", "#009E73", "#CC79A7", "#D55E00", "#56B4E9",
             "#F0E442")

# HOLDS light, FAILS dark, INCONCLUSIVE mid grey: lightness alone tells them apart; the
# hatches make it certain.
STATUS_COLOURS = {"HOLDS": "#F2F2F2", "FAILS": "#404040", "INCONCLUSIVE": "#A6A6A6"}
STATUS_HATCHES = {"HOLDS": "", "FAILS": "", "INCONCLUSIVE": "///"}


@dataclass(frozen=True)
class LineStyle:
    """How one series is drawn: colour, dash pattern (a Matplotlib linestyle), marker and
    line width [pt]. The dash pattern and the marker alone must tell series apart in grey."""

    color: str
    linestyle: str | tuple
    marker: str
    linewidth: float = 1.4

    def kwargs(self, n_points: int, phase: float = 0.0) -> dict:
        """Line keywords with a marker every ~1/12 of the points (tells lines apart in grey).

        Parameters
        ----------
        n_points : int
            Number of points of the line that will be drawn.
        phase : float
            Where in each marker interval the markers sit, a fraction in [0, 1): lines whose
            data coincide get different phases so that all of their markers stay visible.
        """
        step = max(1, n_points // 12)
        start = int(round((phase % 1.0) * step)) % step
        return {"color": self.color, "linestyle": self.linestyle, "marker": self.marker,
                "markevery": (start, step) if start else step, "markersize": 4.5,
                "linewidth": self.linewidth, "markerfacecolor": "white"
                if self.marker in "os^Dv" else self.color}


# Sch.-A solid, Sch.-B dotted, as in the paper ("solid" and "dot" curves of Figs. 4-9); they
# alone have no marker. Every scheme has its own dash pattern and every other one a marker,
# so that no two schemes share a (dash pattern, marker) pair.
_SCHEME_STYLES = {
    "rnpid_simplified": LineStyle("#000000", "-", "", 1.6),
    "npid_unbounded": LineStyle("#D55E00", ":", "", 2.0),
    "rnpid": LineStyle("#0072B2", (0, (7, 2)), "o"),
    "rnpid_gravity": LineStyle("#56B4E9", (0, (7, 2, 1.5, 2)), "s"),
    "npid_back_calculation": LineStyle("#009E73", (0, (3.5, 2)), "^"),
    "npid_conditional_integration": LineStyle("#CC79A7", (0, (5, 1.5, 1, 1.5, 1, 1.5)), "D"),
    "open_loop": LineStyle("#999999", (0, (1.5, 4)), "x"),
}
# Unknown scheme names cycle through these (distinct from the named ones above).
_FALLBACK = (LineStyle("#E69F00", (0, (10, 3)), "v"),
             LineStyle("#F0E442", (0, (2, 1.5, 6, 1.5)), "*"))


def scheme_style(scheme: str, index: int = 0) -> LineStyle:
    """The line style of a controller scheme (a fallback cycle for unknown names)."""
    return _SCHEME_STYLES.get(scheme, _FALLBACK[index % len(_FALLBACK)])


# The arm drawings of the simulation section: q(0), the equilibrium q_e of x_d and the other
# inverse-kinematics solution of x_d ("mirror", the other elbow branch).
CONFIGURATION_STYLES = {
    "q0": LineStyle("#0072B2", "-", "o", 4.0),
    "q_e": LineStyle("#000000", (0, (5, 1.5)), "o", 4.0),
    "mirror": LineStyle("#D55E00", (0, (1, 1)), "o", 4.0),
}


_RC = {
    "font.size": 9.0, "axes.titlesize": 9.5, "axes.labelsize": 9.0, "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0, "ytick.labelsize": 8.0, "axes.grid": True, "grid.alpha": 0.35,
    "grid.linewidth": 0.5, "svg.fonttype": "path", "svg.hashsalt": "rnpid-verify",
    "axes.prop_cycle": matplotlib.cycler(color=list(GREY_SAFE)),
    "font.family": "DejaVu Sans", "mathtext.fontset": "dejavusans",
}


@contextmanager
def report_rc():
    """The report's Matplotlib settings, for the duration of a block."""
    with matplotlib.rc_context(_RC):
        yield


def new_figure(width: float, height: float) -> Figure:
    """A Figure (inches) with a constrained layout, not registered with pyplot."""
    return Figure(figsize=(width, height), layout="constrained")


# "tight" grows or crops the canvas to what is drawn, so no label or outside legend is cut
# off whatever the layout engine did with fixed-aspect axes.
_SAVE = {"bbox_inches": "tight", "pad_inches": 0.06}


# No dates or versions in the files: the same figure gives the same bytes.
_METADATA = {"svg": {"Date": None, "Creator": None}, "png": {"Software": None}}


def _encoded(fig: Figure, fmt: str, **kwargs) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, metadata=_METADATA[fmt], **kwargs)
    return buf.getvalue()


def svg_bytes(fig: Figure) -> bytes:
    FigureCanvasSVG(fig)
    return _encoded(fig, "svg", **_SAVE)


def png_bytes(fig: Figure, dpi: int = PNG_DPI) -> bytes:
    FigureCanvasAgg(fig)
    return _encoded(fig, "png", dpi=dpi, **_SAVE)


def svg_and_png(fig: Figure, dpi: int | None = PNG_DPI) -> tuple[bytes, bytes | None]:
    """The SVG of ``fig`` and, unless ``dpi`` is None, its PNG at ``dpi``, laid out once.

    Each ``savefig`` with a layout engine or a "tight" box draws the figure twice (once to
    lay it out and measure it, once for real); here the constrained layout is computed
    once (with the SVG renderer's text metrics, as the SVG alone would be) and kept, and
    each file is cropped to its own tight box, measured with its own renderer (Agg's text
    at 150 dpi is a little wider than the SVG's outlines), so nothing is cut off in
    either. Three drawings instead of four."""
    FigureCanvasSVG(fig)
    fig.draw_without_rendering()
    pad = _SAVE["pad_inches"]
    svg_box = fig.get_tightbbox().padded(pad)
    fig.set_layout_engine(None)   # keep the layout just computed: no engine, no re-layout
    svg = _encoded(fig, "svg", bbox_inches=svg_box)
    if dpi is None:
        return svg, None
    fig.set_dpi(dpi)
    FigureCanvasAgg(fig)
    png_box = fig.get_tightbbox(fig.canvas.get_renderer()).padded(pad)
    return svg, _encoded(fig, "png", dpi=dpi, bbox_inches=png_box)


_SVG_SIZE = re.compile(rb'<svg[^>]*?\swidth="([\d.]+)pt"\s+height="([\d.]+)pt"')


def svg_size_px(svg: bytes) -> tuple[int, int]:
    """(width, height) in CSS px of a Matplotlib SVG (its size is given in pt)."""
    m = _SVG_SIZE.search(svg[:2000])
    if not m:
        return 0, 0
    return round(float(m.group(1)) * 4 / 3), round(float(m.group(2)) * 4 / 3)


def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")
