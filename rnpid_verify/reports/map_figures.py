"""Feasibility maps (:class:`~rnpid_verify.design.map_result.MapResult`) as figures: the
certified/binding-condition map and the per-condition status maps as categorical images, p_max
as a filled contour with the config's p as a contour line, the design point marked."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .figure_style import GREY_SAFE, STATUS_COLOURS, STATUS_HATCHES, new_figure
from .formatting import fmt_number, mpl_text

__all__ = ["param_label", "plot_overall_map", "plot_condition_status", "plot_p_max",
           "plot_map_slice", "map_figures", "overall_categories"]

_PARAM_SYMBOLS = {"p": "p", "K_p": "k of K_p = k·K̂_p", "K_v": "k of K_v = k·K̂_v",
                  "K_I": "k of K_I = k·K̂_I", "alpha": "α", "eps_I": "ε_I", "rho": "ρ",
                  "eps": "ε", "m": "m"}
_FAIL_HATCHES = ("\\\\\\", "...", "xxx", "---", "+++", "ooo")
_FAIL_COLOURS = ("#404040", "#D55E00", "#0072B2", "#CC79A7", "#009E73", "#E69F00")


def _unit(mp, *keys: str) -> str:
    """The unit of the first key the map gives one for, without its explanation
    ("N (task-space force ...)" -> "N")."""
    for key in keys:
        unit = (mp.units or {}).get(key)
        if unit:
            return str(unit).split(" (")[0].strip()
    return ""


def param_label(mp, param: str | None) -> str:
    if param is None:
        return ""
    unit = _unit(mp, param)
    text = _PARAM_SYMBOLS.get(param, param)
    return mpl_text(f"{text} [{unit}]" if unit else text)


def _is_geometric(v) -> bool:
    v = np.asarray(v, float)
    if v.size < 3 or np.any(v <= 0):
        return False
    r = np.diff(np.log(v))
    return bool(np.allclose(r, r[0], rtol=1e-6) and not np.allclose(np.diff(v), np.diff(v)[0],
                                                                       rtol=1e-6))


def _axes_scales(ax: Axes, mp) -> None:
    if _is_geometric(mp.x):
        ax.set_xscale("log")
    if mp.y is not None and _is_geometric(mp.y):
        ax.set_yscale("log")
    ax.set_xlabel(param_label(mp, mp.x_param))
    ax.set_ylabel(param_label(mp, mp.y_param))


def _design_point(ax: Axes, mp, handles: list | None = None) -> None:
    x0, y0 = mp.design_point
    if x0 is None or not np.isfinite(x0):
        return
    if mp.y_param is None or y0 is None:
        ax.axvline(x0, color="black", linestyle="--", linewidth=1.2)
        label = "design point (config)"
        if handles is not None:
            handles.append(Line2D([], [], color="black", linestyle="--", label=label))
        return
    ax.plot(x0, y0, marker="*", markersize=15, color="white", markeredgecolor="black",
            markeredgewidth=1.3, linestyle="none", zorder=10)
    if handles is not None:
        handles.append(Line2D([], [], marker="*", markersize=12, color="white",
                              markeredgecolor="black", linestyle="none",
                              label="design point (config)"))


def overall_categories(mp) -> tuple[np.ndarray, list[str]]:
    """Integer category per point and the category names: "certified", "fails (eq)" by the
    binding condition, "inconclusive"."""
    certified = np.asarray(mp.certified, bool)
    fails = np.zeros(certified.shape, bool)
    for st in mp.statuses.values():
        fails |= np.asarray(st) == "FAILS"
    binding = np.asarray(mp.binding, dtype=object)
    names = ["certified"]
    fail_labels = sorted({str(b) for b in binding[fails & ~certified]})
    names += [f"fails {b}" for b in fail_labels]
    names.append("inconclusive")
    cat = np.full(certified.shape, len(names) - 1, dtype=int)
    cat[certified] = 0
    for k, b in enumerate(fail_labels):
        cat[fails & ~certified & (binding == b)] = k + 1
    return cat, names


def _categorical(ax: Axes, mp, cat: np.ndarray, colours: list[str], hatches: list[str]
                 ) -> None:
    k = len(colours)
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(-0.5, k + 0.5), k)
    ax.pcolormesh(mp.x, mp.y, cat, cmap=cmap, norm=norm, shading="nearest",
                  rasterized=True)
    present = set(np.unique(cat).tolist())
    X, Y = np.meshgrid(mp.x, mp.y)
    for c, h in enumerate(hatches):
        if not h or c not in present or len(present) < 2:
            continue
        ax.contourf(X, Y, (cat == c).astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=[h])


def plot_overall_map(ax: Axes, mp) -> None:
    """Certified points and, elsewhere, the binding (failing) condition, as categories."""
    cat, names = overall_categories(mp)
    colours, hatches = ["#FFFFFF"], [""]
    for k in range(1, len(names) - 1):
        colours.append(_FAIL_COLOURS[(k - 1) % len(_FAIL_COLOURS)])
        hatches.append(_FAIL_HATCHES[(k - 1) % len(_FAIL_HATCHES)])
    colours.append(STATUS_COLOURS["INCONCLUSIVE"])
    hatches.append(STATUS_HATCHES["INCONCLUSIVE"])
    _categorical(ax, mp, cat, colours, hatches)
    present = set(np.unique(cat).tolist())
    handles = [Patch(facecolor=c, edgecolor="black", hatch=h, label=mpl_text(nm))
               for k, (nm, c, h) in enumerate(zip(names, colours, hatches)) if k in present]
    _design_point(ax, mp, handles)
    _axes_scales(ax, mp)
    ax.set_title("certified, else the condition that fails")
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    ax.grid(False)


def plot_condition_status(ax: Axes, mp, equation: str) -> None:
    """HOLDS / FAILS / INCONCLUSIVE of one condition over the grid."""
    order = ["HOLDS", "FAILS", "INCONCLUSIVE"]
    st = np.asarray(mp.statuses[equation]).astype(str)
    cat = np.full(st.shape, 2, dtype=int)
    cat[st == "HOLDS"] = 0
    cat[st == "FAILS"] = 1
    _categorical(ax, mp, cat, [STATUS_COLOURS[s] for s in order],
                 [STATUS_HATCHES[s] for s in order])
    _design_point(ax, mp)
    _axes_scales(ax, mp)
    ax.set_title(mpl_text(f"condition {equation}" if equation.startswith("(") else equation))
    ax.grid(False)


def plot_p_max(ax: Axes, mp, fig: Figure | None = None) -> None:
    """p_max (largest certifiable p) as a filled contour; the config's p as a contour line;
    hatched where no p is certifiable."""
    P = np.asarray(mp.p_max, float)
    X, Y = np.meshgrid(mp.x, mp.y)
    handles: list = []
    ax.set_facecolor("white")
    none = ~np.isfinite(P)
    if none.any():
        ax.contourf(X, Y, none.astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["xx"])
        handles.append(Patch(facecolor="white", edgecolor="black", hatch="xx",
                             label="no certifiable p"))
    finite = P[np.isfinite(P)]
    if finite.size and finite.max() > finite.min():
        cs = ax.contourf(X, Y, np.ma.masked_invalid(P), levels=12, cmap="cividis")
        if fig is not None:
            cb = fig.colorbar(cs, ax=ax, shrink=0.9)
            cb.set_label(mpl_text(f"p_max [{_unit(mp, 'p_max', 'p') or 'm/rad'}]"))
    elif finite.size:
        ax.pcolormesh(mp.x, mp.y, np.ma.masked_invalid(P), cmap="cividis", shading="nearest")
    p = mp.config_p
    if p is not None and finite.size and finite.min() < p < finite.max():
        ax.contour(X, Y, np.ma.masked_invalid(P), levels=[p], colors="black",
                   linewidths=2.0)
        handles.append(Line2D([], [], color="black", linewidth=2.0,
                              label=mpl_text(f"p_max = p of the config ({fmt_number(p, 4)})")))
    elif p is not None:
        handles.append(Line2D([], [], color="none",
                              label=mpl_text(f"config p = {fmt_number(p, 4)}: outside the "
                                             "range of p_max")))
    _design_point(ax, mp, handles)
    _axes_scales(ax, mp)
    ax.set_title("largest certifiable Jacobian error p_max")
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.0, -0.16), frameon=False,
              ncol=2)
    ax.grid(False)


def plot_map_slice(ax: Axes, mp) -> None:
    """A 1-D map: each condition's margin against the parameter, certified points shaded."""
    x = np.asarray(mp.x, float)
    cert = np.asarray(mp.certified, bool)
    for k, (eqn, m) in enumerate(mp.margins.items()):
        m = np.asarray(m, float)
        ax.plot(x, np.where(np.isfinite(m), m, np.nan), color=GREY_SAFE[k % len(GREY_SAFE)],
                linestyle=("-", "--", ":", "-.")[k % 4], marker="osD^v"[k % 5],
                markevery=max(1, x.size // 10), markersize=4, label=mpl_text(eqn))
    ax.axhline(0.0, color="black", linewidth=0.8)
    if cert.any():
        ax.fill_between(x, 0, 1, where=cert, transform=ax.get_xaxis_transform(),
                        color="#D9D9D9", alpha=0.8, label="certified", step="mid")
    if mp.p_max is not None:
        tw = ax.twinx()
        tw.plot(x, np.asarray(mp.p_max, float), color="#D55E00", linewidth=2.0,
                linestyle=(0, (6, 2)), label="p_max")
        if mp.config_p is not None:
            tw.axhline(mp.config_p, color="#D55E00", linewidth=0.8)
        tw.set_ylabel(mpl_text(f"p_max [{_unit(mp, 'p_max', 'p') or 'm/rad'}]"))
    _design_point(ax, mp)
    _axes_scales(ax, mp)
    ax.set_ylabel("margin (units of each condition)")
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_title(mpl_text(f"{mp.name}: margins"))
    ax.legend(loc="upper left", bbox_to_anchor=(1.08, 1.0), frameon=False)


def map_figures(mp) -> list[tuple[str, str, Figure]]:
    """(suffix, caption, figure) for one map."""
    out: list[tuple[str, str, Figure]] = []
    if mp.y_param is None or mp.y is None:
        fig = new_figure(7.2, 3.6)
        plot_map_slice(fig.add_subplot(), mp)
        out.append(("slice", "margins of each condition along the slice (positive holds); "
                             "shaded where every condition holds", fig))
        return out
    fig = new_figure(7.2, 4.0)
    plot_overall_map(fig.add_subplot(), mp)
    out.append(("status", "certified points, and elsewhere the condition that decides "
                          "(categorical)", fig))
    if mp.p_max is not None:
        fig = new_figure(7.2, 4.6)
        plot_p_max(fig.add_subplot(), mp, fig)
        out.append(("p_max", "largest certifiable p (filled contour), the config's p as a "
                             "contour line", fig))
    eqs = list(mp.statuses)
    if eqs:
        cols = min(3, len(eqs))
        rows = -(-len(eqs) // cols)
        fig = new_figure(7.2, 2.5 * rows + 0.5)
        for k, eqn in enumerate(eqs):
            plot_condition_status(fig.add_subplot(rows, cols, k + 1), mp, eqn)
        fig.legend(handles=[Patch(facecolor=STATUS_COLOURS[s], edgecolor="black",
                                  hatch=STATUS_HATCHES[s], label=s)
                            for s in ("HOLDS", "FAILS", "INCONCLUSIVE")],
                   loc="outside lower center", ncol=3, frameon=False)
        out.append(("conditions", "status of each condition over the grid (categorical)",
                    fig))
    return out
