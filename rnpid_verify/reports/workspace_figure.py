"""The picture of Assumption 1: the workspace Ω in joint space, its constraints, the singular
sets det Ĵ(q) = 0 and det J(q) = 0 over a slightly larger box, q_e, q(0), and the witness
configurations of the constants and conditions."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from .figure_style import new_figure
from .formatting import constant_label, fmt_vector, mpl_text

__all__ = ["WorkspaceData", "WitnessGroup", "workspace_data", "plot_workspace_plane",
           "workspace_figure", "workspace_paths_figure", "witness_rows"]

ENLARGE = 0.15      # the contour box is Ω's box widened by this fraction of its width per side
GRID = 241          # grid points per axis of the contour box


@dataclass(frozen=True)
class WitnessGroup:
    """Constants whose witness configurations coincide (one marker, one label ``W1``...)."""

    label: str
    q: tuple[float, ...]
    names: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class WorkspaceData:
    """What the workspace picture draws, gathered from the bundle (no verification here)."""

    lower: np.ndarray
    upper: np.ndarray
    q_e: np.ndarray | None
    q0: np.ndarray | None
    other_equilibria: tuple[np.ndarray, ...]
    witnesses: tuple[WitnessGroup, ...]
    condition_witnesses: tuple[tuple[str, tuple[float, ...]], ...]
    det_Jhat: object = None                   # callable of q1..qn (NumPy), or None
    det_J: object = None
    constraints: tuple = ()                   # callables h(q1..qn), Ω keeps h ≥ 0
    feasible: object = None                   # callable (N, n) -> bool mask, or None
    notes: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return int(self.lower.size)

    def witness_label(self, name: str) -> str:
        for g in self.witnesses:
            if name in g.names:
                return g.label
        return ""


def _group_witnesses(constants: dict) -> tuple[WitnessGroup, ...]:
    groups: dict[tuple, list[str]] = {}
    points: dict[tuple, tuple[float, ...]] = {}
    for name, c in constants.items():
        w = getattr(c, "witness_q", None)
        if w is None:
            continue
        q = tuple(float(v) for v in w)
        key = tuple(round(v, 9) for v in q)
        groups.setdefault(key, []).append(name)
        points.setdefault(key, q)
    return tuple(WitnessGroup(f"W{k + 1}", points[key], tuple(names))
                 for k, (key, names) in enumerate(groups.items()))


def _lambdify(symbols, expr):
    import sympy as sp

    f = sp.lambdify(symbols, expr, "numpy")

    def evaluate(*q):
        with np.errstate(all="ignore"):
            out = np.asarray(f(*q), dtype=float)
        return np.broadcast_to(out, np.broadcast(*q).shape)

    return evaluate


def _half_space(a: np.ndarray, b: float):
    """h(q) = a·q − b (Ω keeps h ≥ 0), on grids of q."""
    return lambda *q: sum(ai * np.asarray(qi) for ai, qi in zip(a, q)) - b


def workspace_data(bundle) -> WorkspaceData:
    """Collect Ω, q_e, q(0), witnesses and the singular sets from a report bundle."""
    config, cert, ver = bundle.config, bundle.certificate, bundle.verification
    notes: list[str] = []
    region = getattr(ver, "region", None)
    box = getattr(region, "box", None)
    if box is not None:
        lower, upper = np.asarray(box.lower, float), np.asarray(box.upper, float)
    else:
        lower = np.asarray(config.workspace.q_lower, float)
        upper = np.asarray(config.workspace.q_upper, float)
    eq = getattr(ver, "equilibrium", None)
    q_e = getattr(eq, "center", None)
    if q_e is None and cert.provenance.get("equilibrium_q_e") is not None:
        q_e = cert.provenance["equilibrium_q_e"]
    others = tuple(np.asarray(o, float) for o in (getattr(eq, "others", ()) or ()))
    q0 = config.task.q0
    if q0 is None:
        q0 = next((a.witness_q for a in cert.assumptions
                   if "initial" in a.name and a.witness_q is not None), None)
    symbols = getattr(region, "symbols", None) or getattr(bundle.model, "q", None)
    quantities = getattr(ver, "quantities", None)
    det_Jhat = det_J = None
    if quantities is not None and symbols is not None:
        det_Jhat = _lambdify(symbols, quantities.det_Jhat)
        det_J = _lambdify(symbols, quantities.det_J)
    else:
        notes.append("the singular sets are not drawn: the verification objects were not "
                     "given to the report")
    if region is not None and symbols is not None:
        constraints = tuple(_lambdify(symbols, h) for h in region.constraints)
        feasible = region.feasible_mask
    else:
        hs = [(np.asarray(h.a, float), float(h.b)) for h in config.workspace.constraints]
        constraints = tuple(_half_space(a, b) for a, b in hs)

        def feasible(Z, hs=hs, lo=lower, hi=upper):
            Z = np.atleast_2d(Z)
            m = np.all((Z >= lo) & (Z <= hi), axis=1)
            for a, b in hs:
                m &= Z @ a >= b
            return m
    cond_w = tuple((c.equation, tuple(float(v) for v in c.witness_q))
                   for c in cert.conditions if c.witness_q is not None)
    return WorkspaceData(lower, upper, None if q_e is None else np.asarray(q_e, float),
                         None if q0 is None else np.asarray(q0, float), others,
                         _group_witnesses(cert.constants), cond_w, det_Jhat, det_J,
                         constraints, feasible, notes)


def plane_extent(data: WorkspaceData, i: int, j: int) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1): Ω's box on joints i, j widened by ENLARGE of its width per side."""
    lo, hi = data.lower, data.upper
    w = np.where(hi > lo, hi - lo, 1.0)
    return (lo[i] - ENLARGE * w[i], hi[i] + ENLARGE * w[i],
            lo[j] - ENLARGE * w[j], hi[j] + ENLARGE * w[j])


def _plane_grid(data: WorkspaceData, i: int, j: int, extent=None):
    lo, hi = data.lower, data.upper
    x0, x1, y0, y1 = extent if extent is not None else plane_extent(data, i, j)
    a = np.linspace(x0, x1, GRID)
    b = np.linspace(y0, y1, GRID)
    A, B = np.meshgrid(a, b)
    base = data.q_e if data.q_e is not None else lo + 0.5 * (hi - lo)
    Q = [np.full_like(A, base[k]) for k in range(data.n)]
    Q[i], Q[j] = A, B
    return A, B, Q


def _zero_contour(ax: Axes, A, B, values, **kw) -> bool:
    finite = values[np.isfinite(values)]
    if finite.size == 0 or not (finite.min() < 0 < finite.max()):
        return False
    ax.contour(A, B, values, levels=[0.0], **kw)
    return True


_OFFSETS = ((5, 5), (5, -11), (-17, 5), (-17, -11))


def plot_workspace_plane(ax: Axes, data: WorkspaceData, i: int = 0, j: int = 1,
                         extent: tuple[float, float, float, float] | None = None) -> list:
    """Draw Ω (projected on joints i, j; a slice through q_e for other joints) on ``ax``,
    over ``extent`` (default: Ω's box widened by 15 % per side); returns the legend handles
    (the caller places the legend)."""
    A, B, Q = _plane_grid(data, i, j, extent)
    handles: list = []
    pts = np.stack([q.ravel() for q in Q], axis=1)
    mask = np.asarray(data.feasible(pts), bool).reshape(A.shape).astype(float)
    if mask.any():
        ax.contourf(A, B, mask, levels=[0.5, 1.5], colors=["#D9D9D9"], zorder=0)
        handles.append(Patch(facecolor="#D9D9D9", edgecolor="none", label="Ω (workspace)"))
    lo, hi = data.lower, data.upper
    ax.add_patch(Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], fill=False,
                           edgecolor="black", linewidth=1.2, zorder=3))
    handles.append(Line2D([], [], color="black", linewidth=1.2, label="joint box"))
    drew = False
    for h in data.constraints:
        drew |= _zero_contour(ax, A, B, h(*Q), colors="#555555", linestyles="--",
                              linewidths=1.0, zorder=3)
    if drew:
        handles.append(Line2D([], [], color="#555555", linestyle="--", linewidth=1.0,
                              label="constraint boundary h(q) = 0"))
    if data.det_Jhat is not None and _zero_contour(ax, A, B, data.det_Jhat(*Q),
                                                   colors="#D55E00", linewidths=2.2, zorder=4):
        handles.append(Line2D([], [], color="#D55E00", linewidth=2.2,
                              label="singular set det Ĵ(q) = 0"))
    if data.det_J is not None and _zero_contour(ax, A, B, data.det_J(*Q), colors="#0072B2",
                                                linestyles=":", linewidths=2.0, zorder=4):
        handles.append(Line2D([], [], color="#0072B2", linestyle=":", linewidth=2.0,
                              label="singular set det J(q) = 0"))
    if data.q_e is not None:
        ax.plot(data.q_e[i], data.q_e[j], marker="*", markersize=14, color="black",
                markeredgecolor="white", linestyle="none", zorder=6)
        handles.append(Line2D([], [], marker="*", markersize=11, color="black",
                              linestyle="none", label="q_e (equilibrium of x_d)"))
    for o in data.other_equilibria:
        ax.plot(o[i], o[j], marker="*", markersize=12, markerfacecolor="white",
                color="black", linestyle="none", zorder=6)
    if data.other_equilibria:
        handles.append(Line2D([], [], marker="*", markersize=10, markerfacecolor="white",
                              color="black", linestyle="none",
                              label="other solution of x(q) = x_d"))
    if data.q0 is not None:
        ax.plot(data.q0[i], data.q0[j], marker="s", markersize=8, markerfacecolor="white",
                markeredgecolor="black", markeredgewidth=1.5, linestyle="none", zorder=6)
        handles.append(Line2D([], [], marker="s", markersize=7, markerfacecolor="white",
                              markeredgecolor="black", linestyle="none", label="q(0)"))
    for k, g in enumerate(data.witnesses):
        ax.plot(g.q[i], g.q[j], marker="X", markersize=7, color="#0072B2",
                markeredgecolor="white", linestyle="none", zorder=7)
        ax.annotate(g.label, (g.q[i], g.q[j]), xytext=_OFFSETS[k % 4],
                    textcoords="offset points", fontsize=7.5, color="#003A5C", zorder=8)
    if data.witnesses:
        handles.append(Line2D([], [], marker="X", markersize=7, color="#0072B2",
                              linestyle="none", label="Wk: witness of constants (table)"))
    for k, (eqn, q) in enumerate(data.condition_witnesses):
        ax.plot(q[i], q[j], marker="P", markersize=7, color="#009E73",
                markeredgecolor="black", markeredgewidth=0.5, linestyle="none", zorder=7)
        ax.annotate(mpl_text(eqn.split(":")[0]), (q[i], q[j]), xytext=_OFFSETS[(k + 1) % 4],
                    textcoords="offset points", fontsize=7.5, color="#00573F", zorder=8)
    if data.condition_witnesses:
        handles.append(Line2D([], [], marker="P", markersize=7, color="#009E73",
                              markeredgecolor="black", linestyle="none",
                              label="tightest point of a condition"))
    ax.set_xlim(A.min(), A.max())
    ax.set_ylim(B.min(), B.max())
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"q{i + 1} [rad]".translate(str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")))
    ax.set_ylabel(f"q{j + 1} [rad]".translate(str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")))
    if data.n > 2:
        rest = [k for k in range(data.n) if k not in (i, j)]
        base = data.q_e if data.q_e is not None else data.lower + 0.5 * (data.upper -
                                                                         data.lower)
        ax.set_title("slice at " + ", ".join(f"q{k + 1} = {base[k]:.4g}" for k in rest),
                     fontsize=8)
    return handles


def _plot_workspace_line(ax: Axes, data: WorkspaceData) -> None:
    lo, hi = float(data.lower[0]), float(data.upper[0])
    w = max(hi - lo, 1.0)
    q = np.linspace(lo - ENLARGE * w, hi + ENLARGE * w, 801)
    ax.axvspan(lo, hi, color="#D9D9D9", label="Ω (workspace)")
    if data.det_Jhat is not None:
        ax.plot(q, data.det_Jhat(q), color="#D55E00", linewidth=1.8, label="det Ĵ(q)")
    if data.det_J is not None:
        ax.plot(q, data.det_J(q), color="#0072B2", linestyle=":", linewidth=1.8,
                label="det J(q)")
    ax.axhline(0.0, color="black", linewidth=0.8)
    if data.q_e is not None:
        ax.plot(data.q_e[0], 0.0, marker="*", markersize=13, color="black", linestyle="none",
                label="q_e")
    if data.q0 is not None:
        ax.plot(data.q0[0], 0.0, marker="s", markersize=8, markerfacecolor="white",
                markeredgecolor="black", linestyle="none", label="q(0)")
    for k, g in enumerate(data.witnesses):
        ax.plot(g.q[0], 0.0, marker="X", markersize=7, color="#0072B2", linestyle="none",
                label="Wk: witness of constants" if k == 0 else None)
        ax.annotate(g.label, (g.q[0], 0.0), xytext=_OFFSETS[k % 4],
                    textcoords="offset points", fontsize=7.5)
    ax.set_xlabel("q₁ [rad]")
    ax.set_ylabel("determinant [m]")
    ax.legend(loc="best", frameon=False)


def workspace_paths_figure(data: WorkspaceData, runs, draw_paths) -> Figure:
    """The workspace picture (two joints) with the joint-space paths of simulation runs;
    ``draw_paths(ax, runs)`` draws them and returns their legend handles."""
    x0, x1, y0, y1 = plane_extent(data, 0, 1)
    pts = [r.q[:, :2] for r in runs if r.q.ndim == 2 and r.q.shape[0] and r.q.shape[1] >= 2]
    if pts:   # widen the view to the paths, at most to three times Ω's box per side
        P = np.concatenate(pts)
        P = P[np.all(np.isfinite(P), axis=1)]
        wx, wy = x1 - x0, y1 - y0
        if P.size:
            x0, x1 = max(min(x0, P[:, 0].min()), x0 - wx), min(max(x1, P[:, 0].max()), x1 + wx)
            y0, y1 = max(min(y0, P[:, 1].min()), y0 - wy), min(max(y1, P[:, 1].max()), y1 + wy)
            mx, my = 0.04 * (x1 - x0), 0.04 * (y1 - y0)
            x0, x1, y0, y1 = x0 - mx, x1 + mx, y0 - my, y1 + my
    fig = new_figure(7.2, 4.6)
    ax = fig.add_subplot()
    handles = plot_workspace_plane(ax, data, 0, 1, (x0, x1, y0, y1))
    handles = draw_paths(ax, runs) + handles
    fig.legend(handles=handles, loc="outside right upper", frameon=False)
    return fig


def workspace_figure(data: WorkspaceData) -> Figure:
    """Ω with its singular sets and points; one panel per joint pair (n ≤ 3)."""
    n = data.n
    if n == 1:
        fig = new_figure(7.0, 3.2)
        _plot_workspace_line(fig.add_subplot(), data)
        return fig
    pairs = [(0, 1)] if n == 2 else [(i, j) for i in range(n) for j in range(i + 1, n)]
    fig = new_figure(7.2, 4.4 * len(pairs))
    handles: list = []
    for k, (i, j) in enumerate(pairs):
        handles = plot_workspace_plane(fig.add_subplot(len(pairs), 1, k + 1), data, i, j)
    fig.legend(handles=handles, loc="outside right upper", frameon=False)
    return fig


def witness_rows(data: WorkspaceData) -> list[tuple[str, str, str]]:
    """(label, configuration, constants) rows explaining the Wk markers."""
    return [(g.label, fmt_vector(g.q, 6, "rad"),
             ", ".join(constant_label(nm)[0] for nm in g.names)) for g in data.witnesses]
