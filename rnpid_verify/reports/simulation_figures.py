"""Figures of the closed-loop runs in the manner of the paper's Figs. 4-9: applied torque
against ±τ̄, task-space error and path, and the shaped integrator output s_I(w), every scheme
of one scenario on one set of axes (Sch.-A solid, Sch.-B dotted, as in the paper)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .figure_style import new_figure, scheme_style
from .formatting import mpl_text

__all__ = ["SimulationGroup", "group_simulations", "scheme_label", "plot_applied_torque",
           "plot_task_error", "plot_task_path", "plot_error_norm", "plot_joint_paths",
           "plot_integrator_output", "simulation_figure", "envelope"]

MAX_POINTS = 900    # points per plotted line (min/max per bucket keep peaks and spikes)

_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")

# variant names of rnpid_verify.sim.paper (kept as strings: reports do not run simulations)
_FIG9 = "fig9_orientation_offset_10deg"
_GRAVITY = "extra_gravity_estimate_51"
_PAPER_FIGS = {(1, "nominal"): "Figs. 4–5", (1, "perturbed"): "Fig. 6",
               (2, "nominal"): "Fig. 7", (2, "perturbed"): "Fig. 8"}
_SCENARIO_TEXT = {"nominal": "without τ_d, noise or friction",
                  "perturbed": "with τ_d, measurement noise and LuGre friction"}


def scheme_label(scheme: str) -> str:
    try:
        from ..sim.controllers import SCHEME_LABELS
    except Exception:  # noqa: BLE001 - labels are cosmetic; a broken sim package must not
        SCHEME_LABELS = {}  # stop the report
    return SCHEME_LABELS.get(scheme, scheme)


@dataclass(frozen=True)
class SimulationGroup:
    """The runs drawn on one set of axes: one paper case, variant and scenario."""

    key: str
    title: str
    paper_figure: str
    runs: tuple


def _group_title(case, variant: str, scenario: str) -> tuple[str, str]:
    scen = _SCENARIO_TEXT.get(scenario, f"scenario {scenario!s}")
    if variant == _FIG9:
        fig = "Fig. 9"
        what = f"10° task-frame orientation error (Fig. 3(b)), {scen}"
    elif variant == _GRAVITY:
        fig = ""
        what = f"extra run: law (51) with the gravity estimate, {scen}"
    elif variant == "paper":
        fig = _PAPER_FIGS.get((case, scenario), "")
        what = scen
    else:
        fig, what = "", f"variant {variant}, {scen}"
    head = f"Case {case}" if case else "This configuration"
    return f"{head}, {what}", fig


def group_simulations(simulations: Sequence) -> list[SimulationGroup]:
    """Runs grouped by (paper case, variant, scenario), in the order they were given."""
    groups: dict[tuple, list] = {}
    for r in simulations:
        key = (getattr(r, "paper_case", None), getattr(r, "variant", "paper"), r.scenario)
        groups.setdefault(key, []).append(r)
    out = []
    for k, ((case, variant, scenario), runs) in enumerate(groups.items()):
        title, fig = _group_title(case, variant, scenario)
        out.append(SimulationGroup(f"sim{k + 1}", title, fig, tuple(runs)))
    return out


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS
             ) -> tuple[np.ndarray, np.ndarray]:
    """At most ~max_points of (t, y): the first, smallest and largest point of each bucket,
    so saturation plateaus, peaks and noise bands look as in the full series."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    k = t.size
    if k <= max_points:
        return t, y
    buckets = max(1, max_points // 3)
    edges = np.linspace(0, k, buckets + 1).astype(int)
    idx = [0]
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        seg = y[a:b]
        finite = np.isfinite(seg)
        picks = [a]
        if finite.any():
            picks += [a + int(np.nanargmin(np.where(finite, seg, np.nan))),
                      a + int(np.nanargmax(np.where(finite, seg, np.nan)))]
        idx.extend(picks)
    idx.append(k - 1)
    idx = np.unique(idx)
    return t[idx], y[idx]


def _label(r) -> str:
    text = scheme_label(r.scheme)
    if not r.success:
        text += f" ({r.status.name})"
    return mpl_text(text)


def _lines(ax: Axes, runs, series) -> None:
    for k, r in enumerate(runs):
        if r.t.size == 0:
            continue
        tt, yy = envelope(r.t, series(r))
        ax.plot(tt, yy, label=_label(r), **scheme_style(r.scheme, k).kwargs(tt.size))


def plot_applied_torque(ax: Axes, runs, joint: int, tau_max: float | None) -> None:
    """τ_i(t) actually applied (after saturation (17)) with the limits ±τ̄_i."""
    _lines(ax, runs, lambda r: r.tau_app[:, joint])
    if tau_max is not None and np.isfinite(tau_max):
        for s in (1, -1):
            ax.axhline(s * tau_max, color="#777777", linestyle=(0, (6, 2, 1, 2)),
                       linewidth=1.0)
    j = str(joint + 1).translate(_SUB)
    ax.set_ylabel(f"τ{j} applied [N·m]")
    ax.set_xlabel("t [s]")
    ax.set_title(f"applied torque, joint {joint + 1}")


def plot_task_error(ax: Axes, runs, axis: int, x_d: Sequence[float]) -> None:
    """x̃_j(t) = x_j(t) − x_d,j (true position, not the noisy measurement)."""
    _lines(ax, runs, lambda r: r.x[:, axis] - x_d[axis])
    ax.axhline(0.0, color="black", linewidth=0.6)
    j = str(axis + 1).translate(_SUB)
    ax.set_ylabel(f"x̃{j} = x{j} − x_d{j} [m]")
    ax.set_xlabel("t [s]")
    ax.set_title(f"task-space error, axis {axis + 1}")


def plot_integrator_output(ax: Axes, runs, axis: int, bound: float | None) -> None:
    """s_I,i(w_i(t)) of (20)-(21) with the Sch.-A bound ±ρ_I,i ε_I,i (π_i of (54))."""
    _lines(ax, runs, lambda r: r.s_I_w[:, axis])
    if bound is not None and np.isfinite(bound):
        for s in (1, -1):
            ax.axhline(s * bound, color="#777777", linestyle=(0, (3, 2)), linewidth=1.0)
    j = str(axis + 1).translate(_SUB)
    ax.set_ylabel(f"s_I{j}(w) [task force / K_I]")
    ax.set_xlabel("t [s]")
    ax.set_title(f"integrator output s_I(w), axis {axis + 1}")


def plot_task_path(ax: Axes, runs, x_d: Sequence[float]) -> None:
    """The end-effector path x₁-x₂ with x(0) and x_d."""
    for k, r in enumerate(runs):
        if r.t.size == 0:
            continue
        step = max(1, r.t.size // MAX_POINTS)
        xx = r.x[::step]
        ax.plot(xx[:, 0], xx[:, 1], label=_label(r),
                **scheme_style(r.scheme, k).kwargs(xx.shape[0]))
    first = next((r for r in runs if r.t.size), None)
    if first is not None:
        ax.plot(*first.x[0, :2], marker="s", markersize=7, markerfacecolor="white",
                markeredgecolor="black", linestyle="none")
        ax.annotate("x(0)", first.x[0, :2], xytext=(5, 4), textcoords="offset points",
                    fontsize=8)
    ax.plot(x_d[0], x_d[1], marker="*", markersize=12, color="black", linestyle="none")
    ax.annotate("x_d", (x_d[0], x_d[1]), xytext=(6, -10), textcoords="offset points",
                fontsize=8)
    ax.set_xlabel("x₁ [m]")
    ax.set_ylabel("x₂ [m]")
    ax.set_title("end-effector path")
    ax.set_aspect("equal", adjustable="datalim")


def plot_joint_paths(ax: Axes, runs) -> list:
    """q₁-q₂ paths of the runs (drawn over the workspace picture: the constants of Theorem 1
    are suprema over Ω, so a path that leaves Ω is outside what they cover). Returns the
    legend handles."""
    handles = []
    for k, r in enumerate(runs):
        if r.t.size == 0 or r.q.ndim != 2 or r.q.shape[1] < 2:
            continue
        step = max(1, r.t.size // MAX_POINTS)
        qq = r.q[::step]
        style = scheme_style(r.scheme, k).kwargs(qq.shape[0])
        (line,) = ax.plot(qq[:, 0], qq[:, 1], label=_label(r), zorder=5, **style)
        ax.plot(r.q[-1, 0], r.q[-1, 1], marker="o", markersize=5, color=style["color"],
                markeredgecolor="black", linestyle="none", zorder=9)
        handles.append(line)
    if handles:
        handles.append(Line2D([], [], marker="o", markersize=5, color="#777777",
                              markeredgecolor="black", linestyle="none",
                              label="q(t_final) of a run"))
    return handles


def plot_error_norm(ax: Axes, runs, x_d: Sequence[float]) -> None:
    """‖x̃(t)‖ on a log scale (convergence, steady-state error, growth)."""
    xd = np.asarray(x_d, float)
    positive = False
    for k, r in enumerate(runs):
        if r.t.size == 0:
            continue
        e = np.linalg.norm(r.x - xd, axis=1)
        tt, ee = envelope(r.t, e)
        positive |= bool(np.any(ee > 0))
        ax.plot(tt, np.where(ee > 0, ee, np.nan), label=_label(r),
                **scheme_style(r.scheme, k).kwargs(tt.size))
    if positive:
        ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("‖x̃‖ [m]")
    ax.set_title("task-space error norm")


def simulation_figure(group: SimulationGroup, tau_max: Sequence[float],
                      x_d: Sequence[float], s_I_bound: Sequence[float] | None) -> Figure:
    """One figure for a group: torque, error and s_I(w) per axis, path and ‖x̃‖."""
    runs = group.runs
    n = next((r.q.shape[1] for r in runs if r.q.ndim == 2 and r.q.shape[1]), len(x_d))
    cols = max(2, n)
    fig = new_figure(7.3, 2.05 * 4 + 0.5)
    gs = fig.add_gridspec(4, cols)
    for i in range(n):
        plot_applied_torque(fig.add_subplot(gs[0, i]), runs, i, tau_max[i])
        plot_task_error(fig.add_subplot(gs[1, i]), runs, i, x_d)
        plot_integrator_output(fig.add_subplot(gs[2, i]), runs, i,
                               None if s_I_bound is None else s_I_bound[i])
    if n >= 2:
        plot_task_path(fig.add_subplot(gs[3, 0]), runs, x_d)
        plot_error_norm(fig.add_subplot(gs[3, 1:]), runs, x_d)
    else:
        plot_error_norm(fig.add_subplot(gs[3, :]), runs, x_d)
    handles = [Line2D([], [], label=_label(r), **scheme_style(r.scheme, k).kwargs(12))
               for k, r in enumerate(runs)]
    handles.append(Line2D([], [], color="#777777", linestyle=(0, (6, 2, 1, 2)),
                          label="±τ̄ (actuator limit)"))
    handles.append(Line2D([], [], color="#777777", linestyle=(0, (3, 2)),
                          label="±π = ±ρ_I ε_I (s_I bound)"))
    fig.legend(handles=handles, loc="outside upper center", ncol=3, frameon=False)
    return fig
