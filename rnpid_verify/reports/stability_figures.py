"""The closed loop beyond Theorem 1 as a figure: the basin map in the joint plane.

Each simulated start q(0) of the basin map (:class:`~rnpid_verify.stability.result.BasinMap`)
is a cell coloured by where it went, with a marker of its own shape per outcome so that the
outcomes stay apart in grey print; the resting points are stars, Ω's joint box a solid
rectangle and its constraints a dashed contour, and the rigorous region of attraction of a
resting point is drawn twice: its projection on the two joints (every q of the region, at
any q̇ and w) and its slice at q̇ = 0, w = 0 (the starts of this map that it contains).

For an ellipsoid {δ : δᵀPδ ≤ c} in the full state δ = z − z_e = (q, q̇, w) − z_e, the
projection on the coordinates (i, j) is {d : dᵀS⁻¹d ≤ c} with S the 2×2 block of P⁻¹ at
(i, j) (:func:`projection_matrix`): the largest value of vᵀd over the ellipsoid is
√(c vᵀSv) in every direction v, the support function of that ellipse.

The functions are pure: records in, a :class:`~matplotlib.figure.Figure` or arrays out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from numpy.typing import ArrayLike

from ..stability.result import BasinMap, BasinOutcome, ClosedLoopResult, RestingPoint, RestKind
from .figure_style import new_figure
from .formatting import fmt_number, mpl_text
from .workspace_figure import ENLARGE, WorkspaceData

__all__ = ["MARKER_CELLS", "ELLIPSE_POINTS", "projection_matrix", "ellipse_projection",
           "ellipse_slice", "region_curves", "resting_label", "outcome_label", "basin_counts",
           "reach_x_d",
           "plot_basin", "basin_figure", "basin_caption"]

MARKER_CELLS = 25      # markers per axis at most (a finer grid shows every k-th start's)
ELLIPSE_POINTS = 241   # points of a drawn ellipse (closed: the last repeats the first)
GRID = 241             # grid points per axis of the contour of Ω's constraints
AXES_INCHES = (6.6, 4.6)   # about the largest size of the basin axes above the legend [in]
MARKER_GAP = 6.0       # least distance of two start markers on the page [pt]
TINY_POINTS = 1.5      # a region drawn smaller than this [pt] is said to be too small to see

# Resting point k: fill colour and marker (Okabe-Ito; light fills so that black markers
# read on them). The other outcomes after them.
_POINT_STYLES = (("#56B4E9", "o"), ("#E69F00", "^"), ("#CC79A7", "s"), ("#009E73", "D"),
                 ("#F0E442", "v"), ("#0072B2", "P"))
_OUTCOME_STYLES = {BasinOutcome.NOT_SETTLED: ("#FFFFFF", "x"),
                   BasinOutcome.FAILED: ("#404040", "X"),
                   BasinOutcome.START_OUTSIDE: ("#D9D9D9", "")}
_REGION_LINES = ({"color": "black", "linestyle": "-", "linewidth": 1.9},
                 {"color": "#7A3B00", "linestyle": (0, (6, 2)), "linewidth": 1.6})
_SLICE_LINE = {"color": "black", "linestyle": (0, (1.2, 1.6)), "linewidth": 1.6}
_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def _joint(k: int) -> str:
    return f"q{k + 1}".translate(_SUB)


# --- the ellipsoid's curves -----------------------------------------------------------------
def projection_matrix(P: ArrayLike, axes: tuple[int, int]) -> np.ndarray:
    """S, the 2×2 block of P⁻¹ at the coordinates ``axes``: the projection of
    {δ : δᵀPδ ≤ c} on those coordinates is {d : dᵀS⁻¹d ≤ c}.

    Parameters
    ----------
    P : array (m, m)
        A symmetric positive definite matrix (the Lyapunov matrix of a resting point).
    axes : (int, int)
        Two distinct coordinates of δ.

    Returns
    -------
    ndarray (2, 2)
        Symmetric positive definite.

    Raises
    ------
    ValueError
        If P is not square, the axes are not two distinct coordinates, or P is not
        positive definite.
    """
    P = np.asarray(P, float)
    i, j = axes
    if P.ndim != 2 or P.shape[0] != P.shape[1]:
        raise ValueError(f"P must be a square matrix, got shape {P.shape}")
    if i == j or not (0 <= i < P.shape[0] and 0 <= j < P.shape[0]):
        raise ValueError(f"axes must be two distinct coordinates below {P.shape[0]}, got "
                         f"{axes}")
    P = 0.5 * (P + P.T)
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise ValueError("P is not positive definite") from None
    E = np.zeros((P.shape[0], 2))
    E[i, 0] = E[j, 1] = 1.0
    S = E.T @ np.linalg.solve(P, E)
    return 0.5 * (S + S.T)


def _ellipse(center: np.ndarray, M: np.ndarray, level: float, points: int) -> np.ndarray:
    """The boundary {center + d : dᵀM⁻¹d = level} (M ≻ 0) as (points, 2), closed."""
    L = np.linalg.cholesky(M)
    theta = np.linspace(0.0, 2.0 * math.pi, points)
    theta[-1] = 0.0                              # closed: the last point is the first
    circle = np.stack([np.cos(theta), np.sin(theta)])
    return np.asarray(center, float) + (math.sqrt(level) * (L @ circle)).T


def ellipse_projection(P: ArrayLike, level: float, axes: tuple[int, int],
                       center: ArrayLike, points: int = ELLIPSE_POINTS) -> np.ndarray:
    """The boundary of the projection of {δ : δᵀPδ ≤ level} on ``axes``, about ``center``.

    Parameters
    ----------
    P : array (m, m)
        Symmetric positive definite.
    level : float
        c > 0.
    axes : (int, int)
        The two coordinates of δ projected on.
    center : array (2,)
        Where the projection is centred (the resting point's coordinates ``axes``).
    points : int
        Points of the curve.

    Returns
    -------
    ndarray (points, 2)
        center + d with dᵀS⁻¹d = level (:func:`projection_matrix`); closed.
    """
    if not level > 0:
        raise ValueError(f"level must be positive, got {level}")
    return _ellipse(np.asarray(center, float), projection_matrix(P, axes), float(level),
                    points)


def ellipse_slice(P: ArrayLike, level: float, axes: tuple[int, int], center: ArrayLike,
                  offset: ArrayLike, points: int = ELLIPSE_POINTS) -> np.ndarray | None:
    """The boundary of the slice {d : δ(d)ᵀPδ(d) ≤ level} with δ(d) = ``offset`` except
    d on ``axes``, about ``center``; None when the slice is empty or a point.

    With δ = (d, r) (d on ``axes``, r the fixed rest of ``offset``) the form is
    dᵀAd + 2dᵀBr + rᵀCr; the slice is the ellipse about d₀ = −A⁻¹Br with
    (d − d₀)ᵀA(d − d₀) ≤ level − rᵀ(C − BᵀA⁻¹B)r.
    """
    P = np.asarray(P, float)
    P = 0.5 * (P + P.T)
    i, j = axes
    rest = [k for k in range(P.shape[0]) if k not in (i, j)]
    r = np.asarray(offset, float)[rest]
    A = P[np.ix_((i, j), (i, j))]
    B = P[np.ix_((i, j), rest)]
    C = P[np.ix_(rest, rest)]
    d0 = -np.linalg.solve(A, B @ r)
    left = float(level) - float(r @ (C - B.T @ np.linalg.solve(A, B)) @ r)
    if not left > 0:
        return None
    return _ellipse(np.asarray(center, float) + d0, np.linalg.inv(A), left, points)


def _free_w(point: RestingPoint, n: int) -> np.ndarray | None:
    """w_e on the integrator coordinates of the point's state (q, q̇, w), those where w is
    defined, when P is over that state (None otherwise)."""
    P = point.local_stability.P
    w = [v for v in point.w if v is not None]
    return None if P is None or len(P) != 2 * n + len(w) else np.asarray(w, float)


def region_curves(point: RestingPoint, axes: tuple[int, int], n: int
                  ) -> tuple[np.ndarray, np.ndarray | None] | None:
    """The region of attraction of ``point`` on the joints ``axes``: (projection, slice at
    q̇ = 0, w = 0 with the other joints at the point's q), or None when no region is proved
    (or the record has no P or level). The slice is None where it is empty or where the
    point's P is not over its state (q, q̇, w on the axes where w is defined)."""
    roa, P = point.region_of_attraction, point.local_stability.P
    if roa is None or roa.status.value != "PROVED" or P is None or roa.level is None \
            or not roa.level > 0:
        return None
    q = np.asarray(point.q, float)
    center = q[list(axes)]
    projection = ellipse_projection(P, roa.level, axes, center)
    cut = None
    w_e = _free_w(point, n)
    if w_e is not None:
        offset = np.concatenate([np.zeros(2 * n), -w_e])  # q̇(0) = 0, w(0) = 0 against z_e
        cut = ellipse_slice(P, roa.level, axes, center, offset)
    return projection, cut


# --- words of the legend ---------------------------------------------------------------------
def resting_label(k: int, point: RestingPoint) -> str:
    """"#0 equilibrium (intended), ‖x̃‖ = 0 m": the legend's name of resting point ``k``."""
    kind = {RestKind.EQUILIBRIUM: "equilibrium",
            RestKind.RESTING_WITH_DRIFT: "resting with drift"}.get(point.kind, str(point.kind))
    what = f"#{k} {kind}" + (" (intended)" if point.intended else "")
    return f"{what}, ‖x̃‖ = {fmt_number(point.x_error_m, 3, 'm')}"


def outcome_label(code: int, points: Sequence[RestingPoint]) -> str:
    """What a basin outcome code means, for the legend."""
    if code >= 0:
        return (f"settled at {resting_label(code, points[code])}" if code < len(points)
                else f"settled at resting point #{code}")
    return {BasinOutcome.NOT_SETTLED: "not settled at a resting point by the end of the run",
            BasinOutcome.FAILED: "run failed",
            BasinOutcome.START_OUTSIDE: "start outside Ω (not simulated)"}.get(
        code, f"outcome {code}")


def _style(code: int) -> tuple[str, str]:
    if code >= 0:
        return _POINT_STYLES[code % len(_POINT_STYLES)]
    return _OUTCOME_STYLES.get(code, ("#FFFFFF", "."))


def reach_x_d(result: ClosedLoopResult) -> float | None:
    """The share of the basin map's simulated starts that came to rest at the intended
    point (x_d); None without a basin map or an intended point."""
    basin, k = result.basin, next((k for k, e in enumerate(result.equilibria) if e.intended),
                                  None)
    if basin is None or k is None:
        return None
    counts = basin_counts(basin)
    simulated = sum(m for c, m in counts.items() if c != BasinOutcome.START_OUTSIDE)
    return counts.get(k, 0) / simulated if simulated else 0.0


def basin_counts(basin: BasinMap) -> dict[int, int]:
    """How many starts had each outcome code, codes in drawing order (resting points by
    index, then not settled, failed, outside Ω)."""
    flat = [int(o) for row in basin.outcome for o in row]
    codes = sorted(set(flat), key=lambda c: (c < 0, c if c >= 0 else -c))
    return {c: flat.count(c) for c in codes}


# --- the figure ------------------------------------------------------------------------------
def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around grid values (midpoints, half a step beyond the ends)."""
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def _view(workspace: WorkspaceData, axes: tuple[int, int], basin: BasinMap,
          shown: list[np.ndarray]) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1): Ω's box on ``axes`` widened by ENLARGE per side and grown to the
    basin's cells and those of the ``shown`` points (curves, resting points) that lie within
    one box width of it."""
    i, j = axes
    lo, hi = workspace.lower[[i, j]], workspace.upper[[i, j]]
    w = np.where(hi > lo, hi - lo, 1.0)
    ex, ey = (_edges(np.asarray(v, float)) for v in basin.values)
    pts = np.vstack([[[ex.min(), ey.min()], [ex.max(), ey.max()]],
                     *(np.reshape(p, (-1, 2)) for p in shown)])
    pts = pts[np.all((pts >= lo - w) & (pts <= hi + w), axis=1)]   # farther: not shown
    a = np.minimum(lo - ENLARGE * w, pts.min(axis=0, initial=np.inf))
    b = np.maximum(hi + ENLARGE * w, pts.max(axis=0, initial=-np.inf))
    pad = 0.03 * (b - a)
    return (float(a[0] - pad[0]), float(b[0] + pad[0]), float(a[1] - pad[1]),
            float(b[1] + pad[1]))


def _omega_boundary(ax: Axes, workspace: WorkspaceData, axes: tuple[int, int],
                    extent: tuple[float, float, float, float], base: np.ndarray) -> list:
    i, j = axes
    lo, hi = workspace.lower, workspace.upper
    ax.add_patch(Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], fill=False,
                           edgecolor="black", linewidth=1.3, zorder=4))
    handles = [Line2D([], [], color="black", linewidth=1.3, label="Ω's joint box")]
    if workspace.feasible is None:
        return handles
    A, B = np.meshgrid(np.linspace(extent[0], extent[1], GRID),
                       np.linspace(extent[2], extent[3], GRID))
    Z = np.repeat(base[None, :], A.size, axis=0)
    Z[:, i], Z[:, j] = A.ravel(), B.ravel()
    inside = np.asarray(workspace.feasible(Z), bool).reshape(A.shape)
    box = (A >= lo[i]) & (A <= hi[i]) & (B >= lo[j]) & (B <= hi[j])
    if (inside != box).any() and inside.any():     # constraints cut the box
        ax.contour(A, B, inside.astype(float), levels=[0.5], colors="#333333",
                   linestyles="--", linewidths=1.2, zorder=4)
        handles.append(Line2D([], [], color="#333333", linestyle="--", linewidth=1.2,
                              label="boundary of Ω (constraints)"))
    return handles


def plot_basin(ax: Axes, result: ClosedLoopResult, workspace: WorkspaceData) -> list:
    """Draw the basin map of ``result`` on ``ax`` (joints ``result.basin.axes``) with Ω's
    boundary, the resting points, q(0) and the regions of attraction; returns the legend
    entries as (handle, label) pairs, a handle a tuple where a marker sits on its fill (the
    caller places the legend).

    Raises
    ------
    ValueError
        If ``result`` has no basin map.
    """
    basin = result.basin
    if basin is None:
        raise ValueError("the closed-loop result has no basin map")
    i, j = axes = tuple(int(a) for a in basin.axes)
    n = workspace.n
    points = list(result.equilibria)
    xs, ys = (np.asarray(v, float) for v in basin.values)
    outcome = np.asarray(basin.outcome, int)              # [index of values[0], of values[1]]
    counts = basin_counts(basin)
    codes = list(counts)
    lookup = {c: k for k, c in enumerate(codes)}
    cells = np.vectorize(lookup.__getitem__)(outcome).T   # rows: values[1]
    cmap = ListedColormap([_style(c)[0] for c in codes])

    regions = [(k, region_curves(p, axes, n)) for k, p in enumerate(points)]
    regions = [(k, c) for k, c in regions if c is not None]
    rest_q = np.array([[p.q[i], p.q[j]] for p in points], float).reshape(-1, 2)
    curves = [c for _, (proj, cut) in regions for c in (proj, cut) if c is not None]
    extent = _view(workspace, axes, basin, [rest_q, *curves])

    ax.pcolormesh(_edges(xs), _edges(ys), cells, cmap=cmap, vmin=-0.5,
                  vmax=len(codes) - 0.5, shading="flat", rasterized=True, zorder=1)
    # markers on every step-th start: at most MARKER_CELLS per axis, and at least
    # MARKER_GAP points apart on the page (the axes are about AXES_INCHES, equal aspect)
    x0, x1, y0, y1 = extent
    per_rad = 72.0 * min(AXES_INCHES[0] / (x1 - x0), AXES_INCHES[1] / (y1 - y0))
    cell = per_rad * min(np.ptp(xs) / max(xs.size - 1, 1), np.ptp(ys) / max(ys.size - 1, 1))
    step = max(1, math.ceil(max(xs.size, ys.size) / MARKER_CELLS),
               math.ceil(MARKER_GAP / cell) if cell > 0 else 1)
    size = float(np.clip(0.5 * step * cell, 2.0, 7.0))
    handles: list = []
    for c in codes:
        colour, marker = _style(c)
        patch = Patch(facecolor=colour, edgecolor="#555555", linewidth=0.6)
        edge = "white" if c == BasinOutcome.FAILED else "black"
        mark = Line2D([], [], marker=marker or "none", linestyle="none", markersize=6,
                      markerfacecolor="none", markeredgecolor=edge, markeredgewidth=1.0)
        if marker:
            II, JJ = np.nonzero(outcome[::step, ::step] == c)
            ax.plot(xs[::step][II], ys[::step][JJ], linestyle="none", marker=marker,
                    markersize=size, markerfacecolor="none", markeredgecolor=edge,
                    markeredgewidth=0.8, zorder=2)
        label = f"{outcome_label(c, points)} ({counts[c]} of {outcome.size} starts)"
        handles.append(((patch, mark) if marker else patch, mpl_text(label)))

    base = (np.asarray(points[0].q, float) if points and points[0].intended
            else workspace.q_e if workspace.q_e is not None
            else 0.5 * (workspace.lower + workspace.upper))
    boundary = _omega_boundary(ax, workspace, axes, extent, np.asarray(base, float))

    for k, (proj, cut) in regions:
        style = _REGION_LINES[0 if points[k].intended else 1]
        ax.plot(proj[:, 0], proj[:, 1], zorder=5, gid=f"roa-projection-{k}", **style)
        half = float(np.ptp(proj, axis=0).max()) / 2
        tiny = ("" if half * per_rad >= TINY_POINTS else
                f"; semi-axes ≤ {fmt_number(half, 2, 'rad')}, too small to draw")
        handles.append((Line2D([], [], **style), mpl_text(
            f"region of attraction of #{k}, projected (proved{tiny})")))
        if cut is not None:
            ax.plot(cut[:, 0], cut[:, 1], zorder=5, gid=f"roa-slice-{k}", **_SLICE_LINE)
            handles.append((Line2D([], [], **_SLICE_LINE), mpl_text(
                f"its slice at q̇ = 0, w = 0 (starts proved to converge to #{k})")))

    for k, p in enumerate(points):
        q = (p.q[i], p.q[j])
        seen = x0 <= q[0] <= x1 and y0 <= q[1] <= y1
        star = {"marker": "*", "linestyle": "none", "markeredgewidth": 0.9,
                "markerfacecolor": "black" if p.intended else "white",
                "markeredgecolor": "white" if p.intended else "black"}
        if seen:
            ax.plot(*q, markersize=13, zorder=7, gid=f"resting-{k}", **star)
            ax.annotate(f"#{k}", q, xytext=(6, 5), textcoords="offset points", fontsize=8,
                        zorder=8, bbox={"boxstyle": "round,pad=0.15", "fc": "white",
                                        "ec": "none", "alpha": 0.8})
        star["markeredgecolor"] = "black"
        handles.append((Line2D([], [], markersize=10, **star),
                        mpl_text(resting_label(k, p) + ("" if seen else
                                                        " (outside the view)"))))
    if workspace.q0 is not None:
        q0 = (workspace.q0[i], workspace.q0[j])
        ax.plot(*q0, marker="s", markersize=8, markerfacecolor="white",
                markeredgecolor="black", markeredgewidth=1.5, linestyle="none", zorder=7)
        handles.append((Line2D([], [], marker="s", markersize=7, markerfacecolor="white",
                               markeredgecolor="black", linestyle="none"),
                        "q(0) of the configuration"))
    handles += [(h, h.get_label()) for h in boundary]

    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"{_joint(i)} [rad]")
    ax.set_ylabel(f"{_joint(j)} [rad]")
    ax.grid(False)
    if n > 2:
        rest = [k for k in range(n) if k not in axes]
        ax.set_title("slice at " + ", ".join(f"{_joint(k)} = {fmt_number(base[k], 4)} rad"
                                             for k in rest), fontsize=8)
    return handles


def basin_figure(result: ClosedLoopResult, workspace: WorkspaceData) -> Figure:
    """The basin map of ``result`` over Ω (see :func:`plot_basin`), the legend below.

    Parameters
    ----------
    result : ClosedLoopResult
        With a basin map (``result.basin``).
    workspace : WorkspaceData
        Ω's box (``lower``, ``upper`` [rad]), its membership test ``feasible`` and q(0).

    Returns
    -------
    Figure
    """
    fig = new_figure(7.2, 7.0)
    ax = fig.add_subplot()
    pairs = plot_basin(ax, result, workspace)
    fig.legend(handles=[h for h, _ in pairs], labels=[t for _, t in pairs],
               loc="outside lower center", ncol=2, frameon=False, fontsize=7.5,
               handler_map={tuple: HandlerTuple(ndivide=1)})   # marker over its fill
    return fig


def basin_caption(result: ClosedLoopResult) -> str:
    """What the basin figure shows, in words (its numbers from ``result``)."""
    basin = result.basin
    if basin is None:
        return ""
    i, j = basin.axes
    nx, ny = basin.grid
    n = len(result.joint_box[0])
    others = " (the other joints at the intended point's angles)" if n > 2 else ""
    regions = [k for k, p in enumerate(result.equilibria)
               if p.region_of_attraction is not None
               and p.region_of_attraction.status.value == "PROVED"]
    share = reach_x_d(result)
    reach = ("no start comes to rest at x_d, where the loop has no resting point"
             if share is None else f"{100 * share:.3g} % of the simulated starts reach x_d")
    text = (f"Basin map (simulated, not proved): {nx} × {ny} starts q(0) over Ω's box in "
            f"{_joint(i)} and {_joint(j)}{others}, with q̇(0) = 0 and w(0) = 0, each run for "
            f"{fmt_number(basin.t_final, 4, 's')} on the nominal loop (actuator saturation "
            f"on; no friction, disturbance or noise). A cell's colour and marker say where "
            f"its start came to rest: at which resting point (joint angles modulo 2π; at #0 "
            f"also within {fmt_number(basin.tolerance, 3, 'm')} of x_d), at none by the end "
            f"of the run, a failed run, or a start outside Ω, not simulated; {reach} and "
            f"{100 * basin.fraction_left_workspace:.3g} % leave Ω on the way. Stars: the "
            f"resting points, numbered as in the table; square: q(0) of the configuration.")
    if regions:
        names = ", ".join(f"#{k}" for k in regions)
        text += (f" Solid curve: the projection on ({_joint(i)}, {_joint(j)}) of the region "
                 f"of attraction of {names}, the ellipsoid (z − z_e)ᵀP(z − z_e) ≤ level in "
                 f"the state z = (q, q̇, w), proved in ball arithmetic; it holds every q of "
                 f"the region at some q̇ and w, so a start inside it need not lie in the "
                 f"region. Dotted curve: the region's slice at q̇ = 0, w = 0, the starts of "
                 f"this map that it contains.")
    else:
        text += " No region of attraction is proved, so none is drawn."
    return text
