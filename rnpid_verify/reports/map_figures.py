"""Feasibility maps (:class:`~rnpid_verify.design.map_result.MapResult`) as figures that answer
a design question.

* The margin of every condition that varies over a 2-D map, one panel each: a diverging colour
  centred at zero (blue holds, red fails), logarithmic in |margin| beyond a small linear zone so
  that conditions of very different size read alike, and the zero contour, where the condition
  stops holding, as a solid black line; undecided points grey and hatched.
* The largest certifiable p (a (K_p, K_v) map): a filled contour, the contour p_max = design p
  and, in the caption, p_max at the design point.
* The tuning band of paper §2.3 (a (K_I, ε_I) map): where (28)/(48) holds and where (52)/(53)
  holds, two hatched regions; the caption says whether they intersect.
* A 1-D slice: each condition's margin against the swept parameter.

The design point (a star, drawn last), a synthesis candidate (a diamond) and remedies
(triangles) are marked. A map whose every point has the same outcome gets no figure but a
sentence (:func:`map_sentence`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap, Normalize, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from ..design.map_result import MapResult, StatusCode
from .figure_style import GREY_SAFE, STATUS_COLOURS, STATUS_HATCHES, new_figure
from .formatting import fmt_number, mpl_text

__all__ = ["MapMarker", "MARKER_KINDS", "MAX_CELLS", "map_figures", "map_sentence",
           "param_label", "signed_log_margin", "plot_margin", "plot_p_max",
           "plot_tuning_band", "plot_map_slice", "downsample_map"]

MARKER_KINDS = ("design", "synthesis", "remedy")
# Row ids of paper §2.3's two tuning conditions (the integral bound, the actuator margin).
INTEGRAL_IDS = ("28", "48_49", "48_50")
ACTUATOR_IDS = ("52", "53")
ASSUMPTION_ID = "assumption_1"

_SYMBOLS = {"p": "$p$", "K_p": "$K_p$", "K_v": "$K_v$", "K_I": "$K_I$", "alpha": r"$\alpha$",
            "eps_I": r"$\varepsilon_I$", "rho": r"$\rho$", "eps": r"$\varepsilon$",
            "m": "$m$"}
_WORDS = {"p": "p", "K_p": "K_p", "K_v": "K_v", "K_I": "K_I", "alpha": "α", "eps_I": "ε_I",
          "rho": "ρ", "eps": "ε", "m": "m"}
_MARGIN_CMAP = "RdBu"          # red where a condition fails, blue where it holds
_P_MAX_CMAP = "cividis"
_UNDECIDED = STATUS_HATCHES["INCONCLUSIVE"]
_BAND_COLOUR = "#BFE3C7"       # where both tuning conditions hold
_LINESTYLES = ("-", "--", ":", "-.", (0, (6, 2, 1, 2)), (0, (1, 1)))
_LINE_MARKERS = "osD^vP"
# A signed-log colour scale resolves margins down to 10⁻⁴ of the largest one.
_SCALE_FLOOR = 1e-4
# Colour-bar ticks at least this far apart on the normalised [−1, 1] scale.
_TICK_GAP = 0.22
# Cells a 2-D map figure draws per axis at most: more than a report page resolves, few
# enough that a 2000 × 2000 map draws in bounded time and memory.
MAX_CELLS = 400


@dataclass(frozen=True)
class MapMarker:
    """A point to mark on a map: the design (a star), a synthesis candidate (a diamond) or a
    remedy (a triangle); ``y`` is None for a point given by its x value only."""

    label: str
    x: float
    y: float | None
    kind: str

    @classmethod
    def parse(cls, item: Mapping, index: int = 0) -> MapMarker:
        """A marker from a dict ``{"label", "x", "y", "kind"}``; raises ``ValueError`` on a
        missing key, a non-numeric coordinate or an unknown kind."""
        try:
            label, x, kind = str(item["label"]), float(item["x"]), str(item["kind"])
            y = item.get("y")
            y = None if y is None else float(y)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"marker {index}: expected a dict with 'label', 'x', 'y' and "
                             f"'kind' (numbers for x and y), got {item!r}") from exc
        if kind not in MARKER_KINDS:
            raise ValueError(f"marker {index}: kind must be one of {list(MARKER_KINDS)}, got "
                             f"{kind!r}")
        return cls(label, x, y, kind)


# --- names, units and grids -----------------------------------------------------------------
def _compact_unit(text: str | None) -> str:
    """A unit without its explanation: "N (task-space force ...)" -> "N"."""
    return str(text or "").split(" (")[0].strip()


def _unit(mp, key: str, default: str = "") -> str:
    return _compact_unit((mp.units or {}).get(key)) or default


def param_label(mp, param: str | None) -> str:
    """An axis label: the parameter's symbol and its compact unit, e.g. "$K_p$ [N]".

    Parameters
    ----------
    mp : MapResult
        Gives the unit (``mp.units[param]``, its explanation in brackets dropped).
    param : str or None
        A map parameter ("K_p", "eps_I", ...); None gives "".

    Returns
    -------
    str
    """
    if param is None:
        return ""
    symbol = _SYMBOLS.get(param, mpl_text(param))
    return f"{symbol} [{mpl_text(_unit(mp, param, '1'))}]"


def _row_label(mp, row: str) -> str:
    return (mp.labels or {}).get(row, row)


def _p_unit(mp) -> str:
    return _unit(mp, "p_max") or _unit(mp, "p", "m/rad")


def _status(mp, row: str) -> np.ndarray:
    """The int8 :class:`StatusCode` of a row (compare with ``StatusCode.HOLDS``, ...)."""
    return mp.status_codes[row]


def _is_geometric(v) -> bool:
    v = np.asarray(v, float)
    if v.size < 3 or np.any(v <= 0):
        return False
    r = np.diff(np.log(v))
    return bool(np.allclose(r, r[0], rtol=1e-6)
                and not np.allclose(np.diff(v), np.diff(v)[0], rtol=1e-6))


def _nearest(values, v: float) -> int:
    values = np.asarray(values, float)
    if _is_geometric(values) and v > 0:
        return int(np.argmin(np.abs(np.log(values) - math.log(v))))
    return int(np.argmin(np.abs(values - v)))


def _finite(x) -> bool:
    return x is not None and math.isfinite(float(x))


def _span(mp) -> str:
    def one(param, values):
        v = np.asarray(values, float)
        unit = _unit(mp, param)
        return (f"{_WORDS.get(param, param)} from {fmt_number(v.min(), 3)} to "
                f"{fmt_number(v.max(), 3)}" + (f" {unit}" if unit and unit != "1" else ""))

    text = one(mp.x_param, mp.x)
    if mp.y_param is not None and mp.y is not None:
        text += " and " + one(mp.y_param, mp.y)
    return text


def _set_scales(ax: Axes, mp) -> None:
    if _is_geometric(mp.x):
        ax.set_xscale("log")
    if mp.y is not None and _is_geometric(mp.y):
        ax.set_yscale("log")
    ax.set_xlabel(param_label(mp, mp.x_param))
    if mp.y_param is not None:
        ax.set_ylabel(param_label(mp, mp.y_param))
    ax.grid(False)


def _finite_range(a) -> tuple[float, float] | None:
    """(min, max) of the finite entries (None if there are none), without copying."""
    a = np.asarray(a, float)
    ok = np.isfinite(a)
    if not ok.any():
        return None
    return (float(np.min(a, where=ok, initial=np.inf)),
            float(np.max(a, where=ok, initial=-np.inf)))


def _rows_with_margins(mp) -> list[str]:
    return [r for r, m in mp.margins.items() if np.isfinite(np.asarray(m, float)).any()]


def _varies(mp, row: str) -> bool:
    lo, hi = _finite_range(mp.margins[row]) or (0.0, 0.0)
    tol = 1e-12 * max(1.0, abs(lo), abs(hi))
    st = _status(mp, row)
    return bool(hi - lo > tol or st.min() != st.max())


# --- what a figure draws of a large map ----------------------------------------------------
def _block_axis(values: np.ndarray, factor: int, blocks: int) -> np.ndarray:
    """The centres of ``blocks`` blocks of ``factor`` grid values, spaced as the axis is
    (geometric, even or by interpolation), so a log axis stays one."""
    v = np.asarray(values, float)
    centre = np.arange(blocks) * factor + (factor - 1) / 2.0
    last = len(v) - 1
    if _is_geometric(v):
        return v[0] * (v[-1] / v[0]) ** (centre / last)
    if len(v) > 1 and np.allclose(np.diff(v), (v[-1] - v[0]) / last, rtol=1e-6):
        return v[0] + (v[-1] - v[0]) * centre / last
    return np.interp(centre, np.arange(len(v)), v)


def _blocks(a: np.ndarray, factors: tuple[int, int], reduce) -> np.ndarray:
    """``reduce`` over blocks of ``factors`` points; the last blocks are padded with copies
    of the edge points, which change no minimum, maximum or all()."""
    (fy, fx), (ny, nx) = factors, a.shape
    my, mx = -(-ny // fy), -(-nx // fx)
    padded = np.pad(a, ((0, my * fy - ny), (0, mx * fx - nx)), mode="edge")
    return reduce(reduce(padded.reshape(my, fy, mx, fx), axis=3), axis=1)


def _block_factors(mp, max_cells: int = MAX_CELLS) -> tuple[int, int] | None:
    """Grid points per block along y and x, or None when the map is drawn point by point."""
    if mp.y is None or (len(mp.x) <= max_cells and len(mp.y) <= max_cells):
        return None
    return -(-len(mp.y) // max_cells), -(-len(mp.x) // max_cells)


def downsample_map(mp: MapResult, max_cells: int = MAX_CELLS) -> MapResult:
    """A 2-D map in blocks of grid points, at most ``max_cells`` per axis, for drawing.

    Each block shows its worst status (FAILS, else INCONCLUSIVE, else HOLDS), its smallest
    margin, its smallest p_max (none when a point of it has none) and is certified only
    when all its points are; its binding row is that of its first point (figures do not
    draw it). The axes are the blocks' centres. A map that is small enough, or a slice, is
    returned as it is.

    Parameters
    ----------
    mp : MapResult
    max_cells : int
        Blocks per axis at most.

    Returns
    -------
    MapResult
    """
    factors = _block_factors(mp, max_cells)
    if factors is None:
        return mp

    def worst(a):
        return _blocks(a, factors, np.min)

    def smallest(a):
        return _blocks(np.asarray(a, float), factors, np.fmin.reduce)

    codes = {row: worst(c) for row, c in mp.status_codes.items()}
    shape = next(iter(codes.values())).shape
    return MapResult(
        name=mp.name, x_param=mp.x_param, x=_block_axis(mp.x, factors[1], shape[1]),
        y_param=mp.y_param, y=_block_axis(mp.y, factors[0], shape[0]), statuses=codes,
        margins={row: smallest(m) for row, m in mp.margins.items()},
        binding=np.asarray(mp.binding_codes)[::factors[0], ::factors[1]],
        certified=_blocks(np.asarray(mp.certified, bool), factors, np.all),
        p_max=None if mp.p_max is None else worst(np.asarray(mp.p_max, float)),
        design_point=mp.design_point, config_p=mp.config_p, units=mp.units,
        notes=mp.notes, labels=mp.labels)


def _drawing_note(mp: MapResult) -> str:
    """The caption's words when a figure shows blocks of the grid ("" when it does not)."""
    factors = _block_factors(mp)
    if factors is None:
        return ""
    (fy, fx), shown = factors, (-(-len(mp.y) // factors[0]), -(-len(mp.x) // factors[1]))
    return (f" Drawn as {shown[1]} × {shown[0]} blocks of up to {fx} × {fy} grid "
            f"points (of {len(mp.x)} × {len(mp.y)}): each block shows its worst status "
            "(FAILS, else INCONCLUSIVE, else HOLDS) and its smallest margin and p_max.")


# --- the colour scale of margins ------------------------------------------------------------
def _margin_scale(m: np.ndarray) -> float:
    """The linear zone of the signed-log scale: a power of ten near the small margins."""
    a = np.abs(m[np.isfinite(m) & (m != 0)])
    if a.size == 0:
        return 1.0
    q = max(float(np.percentile(a, 10)), float(a.max()) * _SCALE_FLOOR)
    return 10.0 ** math.floor(math.log10(q))


def signed_log_margin(m, scale: float) -> np.ndarray:
    """sign(m)·log₁₀(1 + |m|/scale): margins of any size on one scale, zero kept at zero.

    Parameters
    ----------
    m : array_like
        Margins (positive: the condition holds).
    scale : float
        Below it the scale is nearly linear (in the margin's unit).

    Returns
    -------
    ndarray
    """
    m = np.asarray(m, float)
    return np.sign(m) * np.log10(1.0 + np.abs(m) / scale)


@dataclass(frozen=True)
class _MarginColour:
    """Margins to colour positions in [−1, 1]: the signed-log margin divided by its largest
    size on its own side, so −1 is the most negative, +1 the largest and 0 stays at 0."""

    scale: float
    neg: float
    pos: float

    @classmethod
    def of(cls, m: np.ndarray) -> _MarginColour:
        s = _margin_scale(m)
        f = signed_log_margin(m[np.isfinite(m)], s)
        pos, neg = max(float(f.max(initial=0.0)), 0.0), max(-float(f.min(initial=0.0)), 0.0)
        pos, neg = pos or neg or 1.0, neg or pos or 1.0
        return cls(s, neg, pos)

    def __call__(self, m) -> np.ndarray:
        f = signed_log_margin(m, self.scale)
        return np.where(f >= 0, f / self.pos, f / self.neg)

    @staticmethod
    def cmap_norm(lo: float, hi: float) -> tuple:
        """The diverging map, white at zero; only its blue (red) half for margins that are
        never negative (positive)."""
        full = matplotlib.colormaps[_MARGIN_CMAP]
        if lo >= 0:
            return ListedColormap(full(np.linspace(0.5, 1.0, 128))), Normalize(0.0, 1.0)
        if hi <= 0:
            return ListedColormap(full(np.linspace(0.0, 0.5, 128))), Normalize(-1.0, 0.0)
        return full, TwoSlopeNorm(0.0, -1.0, 1.0)

    def ticks(self, lo: float, hi: float) -> list[float]:
        """0 and 1-2-5 values within [lo, hi], spread on the colour scale."""
        top = max(abs(lo), abs(hi), self.scale)
        mags = [c * 10.0 ** k for k in range(math.floor(math.log10(self.scale)) - 1,
                                             math.ceil(math.log10(top)) + 1)
                for c in (1.0, 2.0, 5.0)]
        out = [0.0]
        for sign in (1.0, -1.0):
            last = 0.0
            for v in sorted(mags):
                t = float(self(sign * v))
                if lo <= sign * v <= hi and abs(t - last) >= _TICK_GAP:
                    out.append(sign * v)
                    last = t
        return sorted(out)


# --- markers -----------------------------------------------------------------------------------
_MARKER_STYLE = {
    "synthesis": dict(marker="D", markersize=13, markerfacecolor="none", edge="#0072B2",
                      markeredgewidth=2.0, zorder=10),
    "remedy": dict(marker="^", markersize=10, markerfacecolor="none", edge="#D55E00",
                   markeredgewidth=1.8, zorder=11),
    "design": dict(marker="*", markersize=14, markerfacecolor="white", edge="black",
                   markeredgewidth=1.2, zorder=12),
}
_REMEDY_SHAPES = "^v<>"
_MARKER_LINES = {"synthesis": dict(color="#0072B2", linestyle="-.", linewidth=1.4),
                 "remedy": dict(color="#D55E00", linestyle=":", linewidth=1.6),
                 "design": dict(color="black", linestyle="--", linewidth=1.4)}


def _all_markers(mp, markers: Sequence[Mapping] | None) -> list[MapMarker]:
    """The caller's markers and the map's design point, in drawing order (design last)."""
    given = [MapMarker.parse(m, k) for k, m in enumerate(markers or ())]
    x0, y0 = mp.design_point
    if _finite(x0) and not any(m.kind == "design" and np.isclose(m.x, x0)
                               and (m.y is None or y0 is None or np.isclose(m.y, y0))
                               for m in given):
        given.append(MapMarker("design point (configuration)", float(x0),
                               None if y0 is None else float(y0), "design"))
    order = {"remedy": 0, "synthesis": 1, "design": 2}
    return sorted(given, key=lambda m: order[m.kind])


def _inside(mp, m: MapMarker) -> bool:
    x = np.asarray(mp.x, float)
    ok = x.min() <= m.x <= x.max()
    if m.y is not None and mp.y is not None:
        y = np.asarray(mp.y, float)
        ok = ok and y.min() <= m.y <= y.max()
    return bool(ok)


def _draw_markers(ax: Axes, mp, markers: list[MapMarker]) -> list:
    """Markers on a map (vertical lines for points with x only); the axis limits stay those
    of the grid. Returns their legend handles."""
    xlim, ylim = ax.get_xlim(), ax.get_ylim()
    handles = []
    remedies = 0
    for m in markers:
        label = mpl_text(m.label + ("" if _inside(mp, m) else " (outside the map)"))
        if m.y is None or mp.y is None:
            style = _MARKER_LINES[m.kind]
            ax.axvline(m.x, zorder=9, **style)
            handles.append(Line2D([], [], label=label, **style))
            continue
        style = dict(_MARKER_STYLE[m.kind])
        if m.kind == "remedy":
            style["marker"] = _REMEDY_SHAPES[remedies % len(_REMEDY_SHAPES)]
            remedies += 1
        edge = style.pop("edge")
        (line,) = ax.plot(m.x, m.y, linestyle="none", markeredgecolor=edge, label=label,
                          **style)
        handles.append(line)
    ax.set_xlim(xlim)
    ax.set_ylim(ylim)
    return handles


def _legend(fig: Figure, handles: list) -> None:
    seen, unique = set(), []
    for h in handles:
        if h.get_label() not in seen:
            seen.add(h.get_label())
            unique.append(h)
    if unique:
        fig.legend(handles=unique, loc="outside lower center", ncol=min(3, len(unique)),
                   frameon=False)


def _colorbar(fig: Figure, mappable, ax: Axes, label: str):
    """A labelled colour bar whose colour strip is rasterized like the map."""
    cb = fig.colorbar(mappable, ax=ax)
    if cb.solids is not None:
        cb.solids.set_rasterized(True)
    cb.set_label(mpl_text(label))
    return cb


def _region(ax: Axes, X, Y, mask: np.ndarray, hatch_colour: str = "black", **kw) -> None:
    """Fill (or hatch, in ``hatch_colour``) where ``mask`` is True."""
    if mask.any():
        with matplotlib.rc_context({"hatch.color": hatch_colour}):
            ax.contourf(X, Y, mask.astype(float), levels=[0.5, 1.5], **kw)


def _outline(ax: Axes, X, Y, mask: np.ndarray, **kw) -> None:
    """The boundary of the region where ``mask`` is True (nothing if it is all or nothing)."""
    if mask.any() and not mask.all():
        ax.contour(X, Y, mask.astype(float), levels=[0.5], **kw)


# --- 2-D panels --------------------------------------------------------------------------------
def plot_margin(ax: Axes, mp, row: str, fig: Figure) -> list:
    """One condition's margin over a 2-D map.

    Parameters
    ----------
    ax : Axes
    mp : MapResult
        A 2-D map (drawn in blocks beyond :data:`MAX_CELLS` per axis, see
        :func:`downsample_map`).
    row : str
        The row id of the condition ("33", "34", ...).
    fig : Figure
        The figure that receives the colour bar.

    Returns
    -------
    list
        Legend handles of what the panel draws (zero contour, undecided points).
    """
    mp = downsample_map(mp)
    m = np.asarray(mp.margins[row], float)
    undecided = (_status(mp, row) == StatusCode.INCONCLUSIVE) | ~np.isfinite(m)
    colour = _MarginColour.of(m)
    finite = m[np.isfinite(m)]
    cmap, norm = colour.cmap_norm(float(finite.min()), float(finite.max()))
    X, Y = np.meshgrid(mp.x, mp.y)
    ax.set_facecolor(STATUS_COLOURS["INCONCLUSIVE"])
    mesh = ax.pcolormesh(mp.x, mp.y, np.ma.masked_array(colour(np.nan_to_num(m)), undecided),
                         cmap=cmap, norm=norm, shading="nearest", rasterized=True)
    handles = []
    _region(ax, X, Y, undecided, colors="none", hatches=[_UNDECIDED])
    if undecided.any():
        handles.append(Patch(facecolor=STATUS_COLOURS["INCONCLUSIVE"], edgecolor="black",
                             hatch=_UNDECIDED, label="undecided (INCONCLUSIVE)"))
    if finite.min() < 0 < finite.max():
        ax.contour(X, Y, np.ma.masked_invalid(m), levels=[0.0], colors="black",
                   linewidths=1.6)
        handles.append(Line2D([], [], color="black", linewidth=1.6,
                              label="margin = 0: where the condition stops holding"))
    ticks = colour.ticks(float(finite.min()), float(finite.max()))
    cb = _colorbar(fig, mesh, ax, f"{_row_label(mp, row)} [{_unit(mp, row, '1')}]")
    cb.set_ticks([float(colour(t)) for t in ticks], labels=[fmt_number(t, 3) for t in ticks])
    _set_scales(ax, mp)
    ax.set_title(mpl_text(f"margin of {_row_label(mp, row)}"))
    return handles


def plot_p_max(ax: Axes, mp, fig: Figure) -> list:
    """The largest certifiable p over a 2-D map: a filled contour with its colour bar, the
    contour p_max = design p labelled "design p", hatched where no p is certifiable.

    Parameters
    ----------
    ax : Axes
    mp : MapResult
        A 2-D map with ``p_max`` (drawn in blocks beyond :data:`MAX_CELLS` per axis).
    fig : Figure
        The figure that receives the colour bar.

    Returns
    -------
    list
        Legend handles.
    """
    mp = downsample_map(mp)
    P = np.asarray(mp.p_max, float)
    X, Y = np.meshgrid(mp.x, mp.y)
    ok = np.isfinite(P)
    unit = _p_unit(mp)
    handles = []
    ax.set_facecolor("white")
    lo, hi = float(P[ok].min()), float(P[ok].max())
    levels = MaxNLocator(10).tick_values(lo, hi) if hi > lo else \
        np.array([lo, hi]) * np.array([0.99, 1.01])
    fill = ax.contourf(X, Y, np.ma.masked_invalid(P), levels=levels, cmap=_P_MAX_CMAP)
    fill.set_rasterized(True)
    cb = _colorbar(fig, fill, ax, f"largest certifiable p [{unit}]")
    if not ok.all():
        _region(ax, X, Y, ~ok, colors="none", hatches=["xx"])
        handles.append(Patch(facecolor="white", edgecolor="black", hatch="xx",
                             label="no certifiable p"))
    p = mp.config_p
    if _finite(p):
        text = f"{fmt_number(p, 3)} {unit}"
        if p > hi:
            handles.append(Line2D([], [], color="none",
                                  label=mpl_text(f"design p = {text} (above every p_max of "
                                                 "the map)")))
        elif p < lo:
            handles.append(Line2D([], [], color="none",
                                  label=mpl_text(f"design p = {text} (below every p_max of "
                                                 "the map)")))
        else:
            if hi > lo:
                cs = ax.contour(X, Y, np.ma.masked_invalid(P), levels=[p], colors="black",
                                linewidths=2.0)
                ax.clabel(cs, fmt={p: "design p"}, fontsize=8)
            cb.ax.axhline(p, color="black", linewidth=2.0)
            handles.append(Line2D([], [], color="black", linewidth=2.0,
                                  label=mpl_text(f"p_max = design p = {text}")))
    _set_scales(ax, mp)
    ax.set_title("largest certifiable Jacobian error p_max")
    return handles


def _tuning_rows(mp) -> tuple[list[str], list[str]] | None:
    """The integral-bound and actuator-margin rows of a (K_I, ε_I) map, else None."""
    if mp.y is None or {mp.x_param, mp.y_param} != {"K_I", "eps_I"}:
        return None
    integral = [r for r in INTEGRAL_IDS if r in mp.statuses]
    actuator = [r for r in ACTUATOR_IDS if r in mp.statuses]
    return (integral, actuator) if integral and actuator else None


def _holds(mp, rows: list[str]) -> np.ndarray:
    return np.all([_status(mp, r) == StatusCode.HOLDS for r in rows], axis=0)


def _joined(mp, rows: list[str]) -> str:
    return " and ".join(_row_label(mp, r) for r in rows)


def plot_tuning_band(ax: Axes, mp) -> list:
    """The tuning band of paper §2.3 over a (K_I, ε_I) map: where the integral bound (28)/(48)
    holds and where the actuator margin (52)/(53) holds, two hatched and outlined regions,
    their intersection filled.

    Parameters
    ----------
    ax : Axes
    mp : MapResult
        A map over K_I and ε_I with an integral-bound and an actuator-margin row (drawn in
        blocks beyond :data:`MAX_CELLS` per axis).

    Returns
    -------
    list
        Legend handles.
    """
    mp = downsample_map(mp)
    integral, actuator = _tuning_rows(mp)
    X, Y = np.meshgrid(mp.x, mp.y)
    a, b = _holds(mp, integral), _holds(mp, actuator)
    undecided = np.any([_status(mp, r) == StatusCode.INCONCLUSIVE
                        for r in integral + actuator], axis=0)
    ax.set_facecolor("white")
    handles = []
    _region(ax, X, Y, undecided, colors=[STATUS_COLOURS["INCONCLUSIVE"]])
    if undecided.any():
        handles.append(Patch(facecolor=STATUS_COLOURS["INCONCLUSIVE"], edgecolor="black",
                             label="undecided (INCONCLUSIVE)"))
    _region(ax, X, Y, a & b, colors=[_BAND_COLOUR])
    if (a & b).any():
        handles.append(Patch(facecolor=_BAND_COLOUR, edgecolor="black",
                             label="both hold: the tuning band of paper §2.3"))
    for rows, mask, hatch, colour, style in ((integral, a, "///", "#0072B2", "-"),
                                             (actuator, b, "\\\\\\", "#D55E00", "--")):
        _region(ax, X, Y, mask, colour, colors="none", hatches=[hatch])
        _outline(ax, X, Y, mask, colors=colour, linewidths=2.0, linestyles=style)
        handles.append(Patch(facecolor="none", edgecolor=colour, hatch=hatch, linewidth=2.0,
                             linestyle=style, label=mpl_text(f"{_joined(mp, rows)} holds")))
    _set_scales(ax, mp)
    ax.set_xlim(X.min(), X.max())
    ax.set_ylim(Y.min(), Y.max())
    ax.set_title(mpl_text(f"where {_joined(mp, integral)} and {_joined(mp, actuator)} hold"))
    return handles


# --- 1-D slices --------------------------------------------------------------------------------
def plot_map_slice(fig: Figure, mp, markers: list[MapMarker]) -> list:
    """A 1-D map: each condition's margin against the swept parameter (one line per condition,
    symmetric-log axis, zero line), certified points shaded, undecided points hatched; a second
    panel with p_max when the map has one.

    Parameters
    ----------
    fig : Figure
    mp : MapResult
        A 1-D map (``y`` is None).
    markers : list of MapMarker
        Drawn as vertical lines.

    Returns
    -------
    list
        Legend handles.
    """
    has_p = mp.p_max is not None and np.isfinite(np.asarray(mp.p_max, float)).any()
    axes = fig.subplots(2 if has_p else 1, 1, sharex=True, squeeze=False)[:, 0]
    ax = axes[0]
    x = np.asarray(mp.x, float)
    rows = _rows_with_margins(mp)
    scales = []
    for k, row in enumerate(rows):
        m = np.asarray(mp.margins[row], float)
        scales.append(_margin_scale(m))
        ax.plot(x, m, color=GREY_SAFE[k % len(GREY_SAFE)],
                linestyle=_LINESTYLES[k % len(_LINESTYLES)],
                marker=_LINE_MARKERS[k % len(_LINE_MARKERS)], markevery=max(1, x.size // 10),
                markersize=4.5, markerfacecolor="white", linewidth=1.5,
                label=mpl_text(f"{_row_label(mp, row)} [{_unit(mp, row, '1')}]"))
    handles = list(ax.lines)
    ax.axhline(0.0, color="black", linewidth=0.9)
    ax.set_yscale("symlog", linthresh=min(scales, default=1.0))
    cert = np.asarray(mp.certified, bool)
    undecided = np.any([_status(mp, r) == StatusCode.INCONCLUSIVE for r in mp.statuses],
                       axis=0) \
        & ~cert
    for target in axes:
        if cert.any():
            target.fill_between(x, 0, 1, where=cert, transform=target.get_xaxis_transform(),
                                color="#D9D9D9", step="mid", linewidth=0)
        if undecided.any():
            target.fill_between(x, 0, 1, where=undecided, step="mid", facecolor="none",
                                transform=target.get_xaxis_transform(), hatch=_UNDECIDED,
                                edgecolor=STATUS_COLOURS["INCONCLUSIVE"], linewidth=0)
    if cert.any():
        handles.append(Patch(facecolor="#D9D9D9", label="certified"))
    if undecided.any():
        handles.append(Patch(facecolor="none", edgecolor=STATUS_COLOURS["INCONCLUSIVE"],
                             hatch=_UNDECIDED, label="some condition undecided"))
    ax.set_ylabel("margin [unit of each condition]")
    ax.set_title(mpl_text(f"margins along {_WORDS.get(mp.x_param, mp.x_param)}"))
    if has_p:
        ax2 = axes[1]
        P = np.asarray(mp.p_max, float)
        ax2.plot(x, P, color="#0072B2", linewidth=1.8, label="p_max")
        handles.append(ax2.lines[-1])
        if _finite(mp.config_p):
            ax2.axhline(mp.config_p, color="black", linestyle=(0, (6, 2)), linewidth=1.2)
            handles.append(Line2D([], [], color="black", linestyle=(0, (6, 2)),
                                  label=mpl_text(f"design p = {fmt_number(mp.config_p, 3)} "
                                                 f"{_p_unit(mp)}")))
        ax2.set_ylabel(mpl_text(f"largest certifiable p [{_p_unit(mp)}]"))
    for target in axes:
        if _is_geometric(x):
            target.set_xscale("log")
        target.set_xlim(x.min(), x.max())
        target.set_xlabel(param_label(mp, mp.x_param))
        target.grid(True)
        drawn = _draw_markers(target, mp, markers)
        if target is ax:
            handles += drawn
    return handles


# --- words -----------------------------------------------------------------------------------
def _range_text(mp, row: str) -> str:
    span = _finite_range(mp.margins.get(row, np.nan))
    if span is None:
        return ""
    unit = _unit(mp, row)
    lo, hi = fmt_number(span[0], 3), fmt_number(span[1], 3)
    text = lo if lo == hi else f"between {lo} and {hi}"
    return text + (f" {unit}" if unit else "")


def _binding_counts(mp) -> tuple[np.ndarray, np.ndarray]:
    """The rows that bind somewhere (sorted by id) and at how many points each."""
    codes = np.asarray(mp.binding_codes)
    counts = np.array([np.count_nonzero(codes == k) for k in range(len(mp.rows))])
    rows = np.array(mp.rows)
    present = np.flatnonzero(counts)
    order = np.argsort(rows[present], kind="stable")
    return rows[present][order], counts[present][order]


def _flat_binding(mp) -> str | None:
    rows, _ = _binding_counts(mp)
    return str(rows[0]) if rows.size == 1 else None


def map_sentence(mp) -> str | None:
    """One sentence for a map whose every point has the same outcome, else None.

    A map is flat when every point is certified, or when no point is certified and the same
    row binds everywhere; a picture of it would be one colour, so a report shows this
    sentence instead (:func:`map_figures` then returns no figure).

    Parameters
    ----------
    mp : MapResult

    Returns
    -------
    str or None
    """
    cert = np.asarray(mp.certified, bool)
    row = _flat_binding(mp)
    span = _span(mp)
    if cert.size and cert.all():
        text = f"Every point of the map ({span}) is certified"
        if row is not None:
            margin = _range_text(mp, row)
            text += (f"; the tightest condition is {_row_label(mp, row)} everywhere"
                     + (f" (margin {margin})" if margin else ""))
        if mp.p_max is not None and np.isfinite(np.asarray(mp.p_max, float)).any():
            P = np.asarray(mp.p_max, float)
            text += (f"; p_max ranges from {fmt_number(np.nanmin(P), 3)} to "
                     f"{fmt_number(np.nanmax(P), 3)} {_p_unit(mp)}")
        return text + "."
    if cert.any() or row is None:
        return None
    lab = _row_label(mp, row)
    st = _status(mp, row) if row in mp.statuses else np.array([StatusCode.FAILS])
    margin = _range_text(mp, row)
    if np.all(st == StatusCode.FAILS):
        return (f"Every point of the map fails {lab}"
                + (f": its margin stays {margin}" if margin else "") + f" over {span}.")
    if np.all(st == StatusCode.INCONCLUSIVE):
        return f"{lab} is undecided (INCONCLUSIVE) at every point of the map over {span}."
    return (f"No point of the map is certified: {lab} fails or is undecided at every point "
            f"over {span}.")



def _counts(mp) -> str:
    cert = np.asarray(mp.certified, bool)
    rows, n = _binding_counts(mp)
    order = np.argsort(-n)
    binding = ", ".join(f"{_row_label(mp, rows[k])} at {n[k]}" for k in order)
    return (f"certified at {int(cert.sum())} of {cert.size} grid points; the binding condition "
            f"(failing, else undecided, else smallest relative margin): {binding} points")


def _constant_rows_text(mp, rows: list[str]) -> str:
    parts = []
    for row in rows:
        status = StatusCode(int(_status(mp, row).flat[0])).name.lower()
        margin = _range_text(mp, row)
        parts.append(f"{_row_label(mp, row)} {status}" + (f" (margin {margin})" if margin
                                                           else ""))
    return "; constant over the map: " + ", ".join(parts) if parts else ""


def _margins_caption(mp, constant: list[str]) -> str:
    return ("margin of each condition that varies over the map (colour: blue holds, red "
            "fails, logarithmic in |margin| beyond a small linear zone; colour-bar ticks are "
            "margins in the condition's unit); solid black: margin = 0, where the condition "
            "stops holding; grey hatched: undecided; " + _counts(mp)
            + _constant_rows_text(mp, constant) + ".")


def _design_index(mp) -> tuple[int, int] | None:
    x0, y0 = mp.design_point
    if not (_finite(x0) and _finite(y0)):
        return None
    return _nearest(mp.y, float(y0)), _nearest(mp.x, float(x0))


def _p_max_caption(mp) -> str:
    text = ("largest certifiable p (filled contour; the black contour is p_max = design p, "
            "certified below it where the p-independent conditions also hold)")
    idx = _design_index(mp)
    if idx is None:
        return text + "."
    iy, ix = idx
    at = (f"nearest grid point {_WORDS.get(mp.x_param)} = {fmt_number(mp.x[ix], 3)}, "
          f"{_WORDS.get(mp.y_param)} = {fmt_number(mp.y[iy], 3)}")
    value = float(np.asarray(mp.p_max, float)[iy, ix])
    if not math.isfinite(value):
        return f"{text}; no p works at the design point ({at})."
    text += f"; p_max at the design point: {fmt_number(value, 3)} {_p_unit(mp)} ({at})"
    if _finite(mp.config_p):
        text += f", design p = {fmt_number(mp.config_p, 3)} {_p_unit(mp)}"
    return text + "."


def _tuning_caption(mp) -> str:
    integral, actuator = _tuning_rows(mp)
    a, b = _holds(mp, integral), _holds(mp, actuator)
    both = int((a & b).sum())
    pair = f"{_joined(mp, integral)} and {_joined(mp, actuator)}"
    text = (f"The tuning band of paper §2.3: where {_joined(mp, integral)} holds (hatched ///, "
            f"solid outline) and where {_joined(mp, actuator)} holds (hatched \\\\\\, dashed "
            "outline); ")
    if both:
        return text + (f"the regions of {pair} intersect at {both} of {a.size} grid points "
                       "(filled): there K_I and ε_I satisfy both.")
    return text + (f"the regions of {pair} do not intersect: no (K_I, ε_I) of the map "
                   "satisfies both.")


def _slice_caption(mp) -> str:
    text = ("margin of each condition along the slice (positive holds; symmetric-log axis in "
            "each condition's unit); shaded where certified, hatched where a condition is "
            "undecided; " + _counts(mp))
    x0 = mp.design_point[0]
    if mp.p_max is not None and _finite(x0):
        value = float(np.asarray(mp.p_max, float)[_nearest(mp.x, float(x0))])
        text += (f"; p_max at the design point: {fmt_number(value, 3)} {_p_unit(mp)}"
                 if math.isfinite(value) else "; no p works at the design point")
    return text + "."


# --- the entry point ---------------------------------------------------------------------------
def map_figures(mp, *, markers: Sequence[Mapping] | None = None
                ) -> list[tuple[str, str, Figure]]:
    """The figures of one map, as (file-name suffix, caption, figure).

    Parameters
    ----------
    mp : MapResult
    markers : sequence of dict, optional
        Points to mark, each ``{"label": str, "x": float, "y": float | None, "kind":
        "design" | "synthesis" | "remedy"}``; the map's own design point is always marked.

    Returns
    -------
    list of (str, str, Figure)
        Empty for a flat map (see :func:`map_sentence`). A slice: "slice". A 2-D map:
        "tuning_band" for a (K_I, ε_I) map, "p_max" when p_max varies over the map, and
        "margins", one panel per condition that varies. A map of more than
        :data:`MAX_CELLS` points per axis is drawn in blocks (:func:`downsample_map`; its
        captions say so) and described point by point.

    Raises
    ------
    ValueError
        If a marker is malformed.
    """
    points = _all_markers(mp, markers)
    if map_sentence(mp) is not None:
        return []
    out: list[tuple[str, str, Figure]] = []
    if mp.y_param is None or mp.y is None:
        fig = new_figure(7.2, 5.4 if mp.p_max is not None else 3.8)
        _legend(fig, plot_map_slice(fig, mp, points))
        return [("slice", _slice_caption(mp), fig)]
    shown, note = downsample_map(mp), _drawing_note(mp)
    if _tuning_rows(mp) is not None:
        fig = new_figure(6.4, 5.0)
        ax = fig.add_subplot()
        handles = plot_tuning_band(ax, shown)
        _legend(fig, handles + _draw_markers(ax, mp, points))
        out.append(("tuning_band", _tuning_caption(mp) + note, fig))
    if mp.p_max is not None:
        span = _finite_range(mp.p_max)
        if span is not None and (not np.isfinite(mp.p_max).all() or span[1] > span[0]):
            fig = new_figure(6.4, 5.2)
            ax = fig.add_subplot()
            handles = plot_p_max(ax, shown, fig)
            _legend(fig, handles + _draw_markers(ax, mp, points))
            out.append(("p_max", _p_max_caption(mp) + note, fig))
    rows = _rows_with_margins(mp)
    varying = [r for r in rows if _varies(mp, r)]
    if varying:
        cols = 1 if len(varying) == 1 else 2
        nrows = -(-len(varying) // cols)
        fig = new_figure(7.2 if cols == 2 else 5.6, 2.9 * nrows + 0.9)
        handles = []
        for k, row in enumerate(varying):
            ax = fig.add_subplot(nrows, cols, k + 1)
            handles += plot_margin(ax, shown, row, fig)
            handles += _draw_markers(ax, mp, points)
        _legend(fig, handles)
        constant = [r for r in rows if r not in varying]
        out.append(("margins", _margins_caption(mp, constant) + note, fig))
    return out
