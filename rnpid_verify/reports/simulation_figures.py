"""Figures of the closed-loop runs in the manner of the paper's Figs. 4-9, and the arm drawn
in task space.

One figure block per paper figure: the runs of one scenario, every scheme on one set of axes
per panel (Sch.-A solid, Sch.-B dotted, as in the paper; every other scheme its own dash
pattern and marker, so that the lines stay apart in grey print). The panels are

* commanded τ_cmd (thin) and applied τ_app (full line) torque per joint with ±τ̄ (17);
* the task-space error x̃_j = x_j − x_d,j per axis;
* the integrator state w_j of (21) per axis (windup inside the integrator shows here);
* its shaped value s_I,j(w) with the bound ±m_I ε_I and the level |s_I(w₀)| of (27) that the
  integral must reach at the equilibrium;
* the end-effector path x₁-x₂ and ‖x̃(t)‖ (log scale).

Units: time [s], torque [N·m], task positions and errors [m]. The integrator of (21),
w = ∫ (Ĵ(q) q̇ + α s(x̃)) dt, integrates task-space velocities (Ĵ q̇ [m/s], α [1/s] times
s(x̃) [m]), so w and s_I(w) are in metres (:data:`W_UNIT`).

The functions are pure: they take data and return a :class:`~matplotlib.figure.Figure` (made
with :func:`.figure_style.new_figure`) or draw on a given ``Axes``; no pyplot, no files.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from numpy.typing import ArrayLike

from .figure_style import CONFIGURATION_STYLES, LineStyle, new_figure, scheme_style
from .formatting import fmt_vector, mpl_text

if TYPE_CHECKING:       # for the annotation only: reports do not build models
    from ..derivations.model import ArmModel

__all__ = ["SimulationGroup", "group_simulations", "scheme_label", "coinciding_runs",
           "plot_torque", "plot_applied_torque", "plot_task_error", "plot_task_path",
           "plot_error_norm", "plot_joint_paths", "plot_integrator_state",
           "plot_integrator_output", "simulation_figure", "arm_figure", "envelope",
           "W_UNIT", "MAX_POINTS", "COINCIDENCE_RTOL"]

MAX_POINTS = 900    # points per plotted line (min/max per bucket keep peaks and spikes)
W_UNIT = "m"        # unit of w of (21) and of s_I(w): ∫ (Ĵ q̇ + α s(x̃)) dt, Ĵ q̇ in m/s
COINCIDENCE_RTOL = 1e-6   # x(t) of two runs closer than this (relative) would draw as one line
SYMLOG_RATIO = 30.0       # w panels go symlog when the runs' peaks |w| differ this much
TORQUE_OFFSCALE = 3.0     # τ_cmd beyond this many τ̄ is left off the torque panel's scale ...
TORQUE_VIEW = 2.0         # ... which then shows ±this many τ̄
ARM_PAD = 0.12            # arm picture: free border, a fraction of the larger span
RASTER_POINTS = 3000      # point clouds larger than this are rasterised (small SVG)

# Drawing order: reference lines under the runs, the configured law over the other runs.
_REF_Z, _RUN_Z, _CONFIGURED_Z, _MARK_Z = 1.5, 2.0, 3.0, 6.0
_COMMANDED_WIDTH = 0.7    # [pt] τ_cmd lines, under the full τ_app lines of the same style
# Markers for coinciding runs whose scheme style has none (Sch.-A, Sch.-B): unused elsewhere.
_COINCIDENT_MARKERS = ("P", "X")

_LIMIT = {"color": "#777777", "linestyle": (0, (6, 2, 1, 2)), "linewidth": 1.0}
_BOUND = {"color": "#777777", "linestyle": (0, (3, 2)), "linewidth": 1.0}
_REQUIRED = {"color": "#A50026", "linestyle": (0, (9, 3)), "linewidth": 1.4}
_CLOUD = "#BDBDBD"
_SHORTFALL = {"facecolor": "none", "edgecolor": "#E0A0A0", "hatch": "////", "linewidth": 0.0}

_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")

# variant names of rnpid_verify.sim.paper (kept as strings: reports do not run simulations)
_FIG9 = "fig9_orientation_offset_10deg"
_GRAVITY = "extra_gravity_estimate_51"
_PAPER_FIGS = {(1, "nominal"): "Figs. 4–5", (1, "perturbed"): "Fig. 6",
               (2, "nominal"): "Fig. 7", (2, "perturbed"): "Fig. 8"}
_SCENARIO_TEXT = {"nominal": "without τ_d, noise or friction",
                  "perturbed": "with τ_d, measurement noise and LuGre friction"}


def scheme_label(scheme: str) -> str:
    """The reader's name of a controller scheme (``SCHEME_LABELS`` of
    :mod:`rnpid_verify.sim.controllers`), or the name itself when it is unknown.

    The labels are imported on first use: reports draw results they are given and need not
    load the simulation package (and CasADi) to do so.
    """
    try:
        from ..sim.controllers import SCHEME_LABELS
    except ImportError:     # labels are cosmetic: a missing sim package must not stop a report
        return scheme
    return SCHEME_LABELS.get(scheme, scheme)


@dataclass(frozen=True)
class SimulationGroup:
    """The runs drawn on one set of axes: one paper case, variant and scenario.

    ``key`` names the figure (``sim1``, ...), ``title`` says what the runs are and
    ``paper_figure`` which figure of the paper they reproduce ("" for none).
    """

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
    """Runs grouped by (paper case, variant, scenario), in the order they were given.

    Parameters
    ----------
    simulations : sequence of SimResult
        The runs of a bundle.

    Returns
    -------
    list of SimulationGroup
        One group per paper figure block.
    """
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
    so saturation plateaus, peaks and noise bands look as in the full series.

    Parameters
    ----------
    t : array (k,)
        Times [s].
    y : array (k,)
        Values (any unit).
    max_points : int
        About how many points to keep.

    Returns
    -------
    (t, y) : arrays
        The kept points, in time order (the first and last point always among them).
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    k = t.size
    if k <= max_points:
        return t, y
    buckets = max(1, max_points // 3)
    edges = np.linspace(0, k, buckets + 1).astype(int)
    starts = np.unique(edges[:-1][edges[1:] > edges[:-1]])   # the non-empty buckets
    bucket = np.repeat(np.arange(starts.size), np.diff(np.r_[starts, k]))
    finite = np.isfinite(y)
    picks = [np.array([0, k - 1]), starts]
    for fill, reduce in ((np.inf, np.minimum), (-np.inf, np.maximum)):
        # the first finite extreme of each bucket (where it has a finite point)
        v = np.where(finite, y, fill)
        extreme = reduce.reduceat(v, starts)
        at = np.flatnonzero(finite & (v == extreme[bucket]))
        _, first = np.unique(bucket[at], return_index=True)
        picks.append(at[first])
    idx = np.unique(np.concatenate(picks))
    return t[idx], y[idx]


# --- which runs coincide, and how each run is drawn -------------------------------------------

def _same_trajectory(a, b, rtol: float) -> bool:
    """x(t) of runs a and b agree to rtol (relative to max |x|) on a's time grid, and both
    runs cover the same time span."""
    if a.t.size == 0 or b.t.size == 0 or a.x.shape[1:] != b.x.shape[1:]:
        return False
    span = max(float(np.max(np.abs(a.t))), float(np.max(np.abs(b.t))), 1e-300)
    if abs(a.t[0] - b.t[0]) > rtol * span or abs(a.t[-1] - b.t[-1]) > rtol * span:
        return False
    if a.t.shape == b.t.shape and np.array_equal(a.t, b.t):
        xb = b.x
    else:
        xb = np.column_stack([np.interp(a.t, b.t, b.x[:, j]) for j in range(b.x.shape[1])])
    scale = max(float(np.nanmax(np.abs(a.x))), float(np.nanmax(np.abs(b.x))), 1e-300)
    return bool(np.all(np.abs(a.x - xb) <= rtol * scale))


def _coinciding_indices(runs: Sequence, rtol: float) -> list[list[int]]:
    groups: list[list[int]] = []
    taken: set[int] = set()
    for i, a in enumerate(runs):
        if i in taken:
            continue
        group = [i] + [j for j in range(i + 1, len(runs))
                       if j not in taken and _same_trajectory(a, runs[j], rtol)]
        if len(group) > 1:
            groups.append(group)
            taken.update(group)
    return groups


def coinciding_runs(runs: Sequence, rtol: float = COINCIDENCE_RTOL) -> list[list[str]]:
    """Groups of runs whose task-space paths x(t) coincide (their lines would overlap).

    Two runs coincide when they cover the same time span and max_t |x_a(t) − x_b(t)| ≤
    rtol · max_t |x(t)| on the first run's output times (the second interpolated onto them).

    Parameters
    ----------
    runs : sequence of SimResult
        The runs of one figure.
    rtol : float
        Relative tolerance (dimensionless).

    Returns
    -------
    list of list of str
        The scheme labels (:func:`scheme_label`) of each group of two or more coinciding
        runs, in the order of ``runs``; empty when all lines differ.
    """
    return [[scheme_label(runs[i].scheme) for i in group]
            for group in _coinciding_indices(list(runs), rtol)]


@dataclass(frozen=True)
class _Drawn:
    """One run as it is drawn: its style, marker phase (0-1) and zorder."""

    run: object
    style: LineStyle
    phase: float
    zorder: float


def _plan(runs: Sequence, configured: str | None) -> list[_Drawn]:
    """The runs in drawing order (the configured scheme last), each with its style.

    Runs of a coinciding group whose style has no marker get one, and every run its own
    marker phase, so that lines lying on top of each other still show all their markers.
    """
    runs = [r for r in runs if r.t.size]
    styles = [scheme_style(r.scheme, k) for k, r in enumerate(runs)]
    for group in _coinciding_indices(runs, COINCIDENCE_RTOL):
        spare = iter(_COINCIDENT_MARKERS)
        for i in group:
            if not styles[i].marker:
                styles[i] = replace(styles[i], marker=next(spare, "+"))
    order = sorted(range(len(runs)), key=lambda i: runs[i].scheme == configured)
    return [_Drawn(runs[i], styles[i], p / len(order),
                   _CONFIGURED_Z if runs[i].scheme == configured else _RUN_Z)
            for p, i in enumerate(order)]


def _label(r) -> str:
    text = scheme_label(r.scheme)
    if not r.success:
        text += f" ({r.status.name})"
    return mpl_text(text)


def _lines(ax: Axes, plan: Sequence[_Drawn], series) -> None:
    """Each run's series(run) against t, thinned by :func:`envelope`."""
    for d in plan:
        tt, yy = envelope(d.run.t, series(d.run))
        ax.plot(tt, yy, label=_label(d.run), zorder=d.zorder, **d.style.kwargs(tt.size, d.phase))


def _hlines(ax: Axes, level: float, style: dict, label: str) -> None:
    """The two horizontal lines ±level."""
    for s in (1, -1):
        ax.axhline(s * level, zorder=_REF_Z, label=label, **style)


def _finite(v) -> bool:
    return v is not None and bool(np.isfinite(v))


def _sub(i: int) -> str:
    return str(i + 1).translate(_SUB)


# --- panels --------------------------------------------------------------------------------

def _where_saturated(r, joint: int) -> np.ndarray:
    """τ_cmd,i where it differs from τ_app,i (and at the neighbouring samples, so that the
    line leaves the limit where saturation starts); NaN elsewhere, where the full τ_app line
    already shows it."""
    cmd, app = r.tau_cmd[:, joint], r.tau_app[:, joint]
    differ = np.abs(cmd - app) > 1e-9 * np.maximum(1.0, np.abs(app))
    keep = differ.copy()
    keep[1:] |= differ[:-1]
    keep[:-1] |= differ[1:]
    return np.where(keep, cmd, np.nan)


def plot_torque(ax: Axes, runs, joint: int, tau_max: float | None, *,
                configured: str | None = None) -> None:
    """Commanded τ_cmd,i(t) (thin line) and applied τ_app,i(t) (full line, after the
    saturation (17)) of every run, with the limits ±τ̄_i [N·m].

    Where the actuator does not saturate the two coincide and only the full line is drawn.
    When |τ_cmd| exceeds TORQUE_OFFSCALE·τ̄, the axis shows ±TORQUE_VIEW·τ̄ and the title
    gives the peak.

    Parameters
    ----------
    ax : Axes
        Where to draw.
    runs : sequence of SimResult
        The runs of one scenario.
    joint : int
        Joint index i (0-based).
    tau_max : float or None
        τ̄_i [N·m]; None or inf draws no limit.
    configured : str, optional
        The scheme of the configuration, drawn last and on top.
    """
    plan = _plan(runs, configured)
    for d in plan:
        tt, yy = envelope(d.run.t, _where_saturated(d.run, joint))
        if not np.isfinite(yy).any():
            continue
        kw = d.style.kwargs(tt.size, d.phase)
        kw.update(marker="", linewidth=_COMMANDED_WIDTH)
        ax.plot(tt, yy, label="_commanded " + _label(d.run), zorder=d.zorder - 0.05, **kw)
    _lines(ax, plan, lambda r: r.tau_app[:, joint])
    title = f"torque, joint {joint + 1}"
    if _finite(tau_max):
        _hlines(ax, tau_max, _LIMIT, "±τ̄")
        peak = max((float(np.nanmax(np.abs(d.run.tau_cmd[:, joint]))) for d in plan),
                   default=0.0)
        if peak > TORQUE_OFFSCALE * tau_max:
            ax.set_ylim(-TORQUE_VIEW * tau_max, TORQUE_VIEW * tau_max)
            title += f" (|τ_cmd| to {peak:.3g} N·m)"
    ax.set_ylabel(f"τ{_sub(joint)} [N·m]")
    ax.set_xlabel("t [s]")
    ax.set_title(title)


def plot_applied_torque(ax: Axes, runs, joint: int, tau_max: float | None, *,
                        configured: str | None = None) -> None:
    """Applied torque τ_app,i(t) only (after the saturation (17)) with ±τ̄_i [N·m], as in
    the paper's Fig. 4. Parameters as :func:`plot_torque`."""
    _lines(ax, _plan(runs, configured), lambda r: r.tau_app[:, joint])
    if _finite(tau_max):
        _hlines(ax, tau_max, _LIMIT, "±τ̄")
    ax.set_ylabel(f"τ{_sub(joint)} applied [N·m]")
    ax.set_xlabel("t [s]")
    ax.set_title(f"applied torque, joint {joint + 1}")


def plot_task_error(ax: Axes, runs, axis: int, x_d: Sequence[float], *,
                    configured: str | None = None) -> None:
    """x̃_j(t) = x_j(t) − x_d,j [m] (true position, not the noisy measurement).

    Parameters
    ----------
    ax : Axes
        Where to draw.
    runs : sequence of SimResult
        The runs of one scenario.
    axis : int
        Task axis j (0-based).
    x_d : sequence of float
        The set point x_d [m].
    configured : str, optional
        The scheme of the configuration, drawn last and on top.
    """
    _lines(ax, _plan(runs, configured), lambda r: r.x[:, axis] - x_d[axis])
    ax.axhline(0.0, color="black", linewidth=0.6, zorder=_REF_Z)
    j = _sub(axis)
    ax.set_ylabel(f"x̃{j} = x{j} − x_d{j} [m]")
    ax.set_xlabel("t [s]")
    ax.set_title(f"task-space error, axis {axis + 1}")


def plot_integrator_state(ax: Axes, runs, axis: int, *, configured: str | None = None
                          ) -> None:
    """The integrator state w_j(t) of (21) [m], before the shaping s_I.

    A saturating s_I keeps s_I(w) bounded while w itself may keep growing (windup inside
    the integrator); this panel shows it. When the runs' peaks |w_j| differ by more than
    SYMLOG_RATIO the axis is symlog, linear up to the smallest peak.

    Parameters
    ----------
    ax : Axes
        Where to draw.
    runs : sequence of SimResult
        The runs of one scenario.
    axis : int
        Task axis j (0-based).
    configured : str, optional
        The scheme of the configuration, drawn last and on top.
    """
    plan = _plan(runs, configured)
    _lines(ax, plan, lambda r: r.w[:, axis])
    ax.axhline(0.0, color="black", linewidth=0.6, zorder=_REF_Z)
    peaks = [float(np.nanmax(np.abs(d.run.w[:, axis]))) for d in plan]
    peaks = [p for p in peaks if np.isfinite(p) and p > 0]
    if len(peaks) >= 2 and max(peaks) > SYMLOG_RATIO * min(peaks):
        ax.set_yscale("symlog", linthresh=min(peaks))
    ax.set_ylabel(f"w{_sub(axis)} [{W_UNIT}]")
    ax.set_xlabel("t [s]")
    ax.set_title(f"integrator state w, axis {axis + 1}")


def plot_integrator_output(ax: Axes, runs, axis: int, bound: float | None, *,
                           required: float | None = None, configured: str | None = None
                           ) -> None:
    """s_I,j(w_j(t)) of (20)-(21) [m] with the bound ±m_I,j ε_I,j and the level of (27).

    The equilibrium needs s_I(w₀) = −K_I⁻¹ Ĵ⁻ᵀ(q_e) g(q_e) (27); condition (28) asks
    |s_I,j(w₀)| ≤ m_I,j ε_I,j. When the required level exceeds the bound the gap between the
    two is hatched and the title says so: the shaped integral cannot reach it.

    Parameters
    ----------
    ax : Axes
        Where to draw.
    runs : sequence of SimResult
        The runs of one scenario.
    axis : int
        Task axis j (0-based).
    bound : float or None
        m_I,j ε_I,j [m], the bound of the shaped integrator of Sch.-A; None: not drawn.
    required : float, optional
        |s_I,j(w₀)| of (27) [m]; ± this level is drawn dashed.
    configured : str, optional
        The scheme of the configuration, drawn last and on top.
    """
    _lines(ax, _plan(runs, configured), lambda r: r.s_I_w[:, axis])
    title = f"s_I(w), axis {axis + 1}"
    if _finite(bound):
        _hlines(ax, bound, _BOUND, "±m_I ε_I")
    if _finite(required):
        required = abs(float(required))
        _hlines(ax, required, _REQUIRED, "required s_I(w₀)")
        if _finite(bound) and required > abs(bound):
            for s in (1, -1):
                ax.axhspan(s * abs(bound), s * required, zorder=1.0, **_SHORTFALL)
            title += ": required > bound"
    ax.set_ylabel(f"s_I,{axis + 1}(w) [{W_UNIT}]")
    ax.set_xlabel("t [s]")
    ax.set_title(title)


def plot_task_path(ax: Axes, runs, x_d: Sequence[float], *, configured: str | None = None
                   ) -> None:
    """The end-effector path x₁-x₂ [m] with x(0) and x_d (equal aspect).

    Parameters
    ----------
    ax : Axes
        Where to draw.
    runs : sequence of SimResult
        The runs of one scenario.
    x_d : sequence of float
        The set point x_d [m].
    configured : str, optional
        The scheme of the configuration, drawn last and on top.
    """
    plan = _plan(runs, configured)
    for d in plan:
        step = max(1, d.run.t.size // MAX_POINTS)
        xx = d.run.x[::step]
        ax.plot(xx[:, 0], xx[:, 1], label=_label(d.run), zorder=d.zorder,
                **d.style.kwargs(xx.shape[0], d.phase))
    if plan:
        x0 = plan[0].run.x[0, :2]
        ax.plot(*x0, marker="s", markersize=7, markerfacecolor="white",
                markeredgecolor="black", linestyle="none", zorder=_MARK_Z)
        ax.annotate("x(0)", x0, xytext=(5, 4), textcoords="offset points", fontsize=8)
    ax.plot(x_d[0], x_d[1], marker="*", markersize=12, color="black", linestyle="none",
            zorder=_MARK_Z)
    ax.annotate("x_d", (x_d[0], x_d[1]), xytext=(6, -10), textcoords="offset points",
                fontsize=8)
    ax.margins(0.15)                # room for the labels inside the axes
    ax.set_xlabel("x₁ [m]")
    ax.set_ylabel("x₂ [m]")
    ax.set_title("end-effector path")
    ax.set_aspect("equal", adjustable="datalim")


def plot_joint_paths(ax: Axes, runs, *, configured: str | None = None) -> list:
    """q₁-q₂ paths [rad] of the runs (drawn over the workspace picture: the constants of
    Theorem 1 are suprema over Ω, so a path that leaves Ω is outside what they cover).

    Parameters
    ----------
    ax : Axes
        Where to draw (its axes are q₁, q₂ [rad]).
    runs : sequence of SimResult
        The runs to draw; runs with fewer than two joints are skipped.
    configured : str, optional
        The scheme of the configuration, drawn last and on top.

    Returns
    -------
    list of Line2D
        The legend handles (one per run, then the q(t_final) marker).
    """
    handles = []
    plan = _plan([r for r in runs if r.q.ndim == 2 and r.q.shape[1] >= 2], configured)
    for d in plan:
        r = d.run
        step = max(1, r.t.size // MAX_POINTS)
        qq = r.q[::step]
        style = d.style.kwargs(qq.shape[0], d.phase)
        (line,) = ax.plot(qq[:, 0], qq[:, 1], label=_label(r), zorder=d.zorder + 3, **style)
        ax.plot(r.q[-1, 0], r.q[-1, 1], marker="o", markersize=5, color=style["color"],
                markeredgecolor="black", linestyle="none", zorder=9)
        handles.append(line)
    if handles:
        handles.append(Line2D([], [], marker="o", markersize=5, color="#777777",
                              markeredgecolor="black", linestyle="none",
                              label="q(t_final) of a run"))
    return handles


def plot_error_norm(ax: Axes, runs, x_d: Sequence[float], *, configured: str | None = None
                    ) -> None:
    """‖x̃(t)‖ [m] on a log scale (convergence, steady-state error, growth).

    Parameters
    ----------
    ax : Axes
        Where to draw.
    runs : sequence of SimResult
        The runs of one scenario.
    x_d : sequence of float
        The set point x_d [m].
    configured : str, optional
        The scheme of the configuration, drawn last and on top.
    """
    xd = np.asarray(x_d, float)
    positive = False
    for d in _plan(runs, configured):
        e = np.linalg.norm(d.run.x - xd, axis=1)
        tt, ee = envelope(d.run.t, e)
        positive |= bool(np.any(ee > 0))
        ax.plot(tt, np.where(ee > 0, ee, np.nan), label=_label(d.run), zorder=d.zorder,
                **d.style.kwargs(tt.size, d.phase))
    if positive:
        ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("‖x̃‖ [m]")
    ax.set_title("task-space error norm")


# --- figures -------------------------------------------------------------------------------

def _per_axis(values: Sequence[float] | None, i: int) -> float | None:
    if values is None or i >= len(values) or values[i] is None:
        return None
    return float(values[i])


def simulation_figure(group: SimulationGroup, tau_max: Sequence[float],
                      x_d: Sequence[float], s_I_bound: Sequence[float] | None, *,
                      s_I_required: Sequence[float] | None = None,
                      configured: str | None = None) -> Figure:
    """One figure block for a group of runs (one paper figure).

    Rows, one panel per joint or task axis: commanded and applied torque with ±τ̄; task
    error x̃_j; integrator state w_j; s_I,j(w) with ±m_I ε_I and ± the required |s_I(w₀)|
    of (27); last row the end-effector path and ‖x̃‖. The legend is above the panels.
    Runs whose x(t) coincide (:func:`coinciding_runs`) stay visible through their own dash
    patterns and staggered markers.

    Parameters
    ----------
    group : SimulationGroup
        The runs (one scenario).
    tau_max : sequence of float
        τ̄_i per joint [N·m].
    x_d : sequence of float
        The set point x_d [m].
    s_I_bound : sequence of float or None
        m_I,j ε_I,j per axis [m] (the bound of s_I of Sch.-A); None draws no bound.
    s_I_required : sequence of float, optional
        |s_I,j(w₀)| of (27) per axis [m], the level the integral must reach at q_e.
    configured : str, optional
        The scheme of the configuration (e.g. ``"rnpid_simplified"``), drawn on top.

    Returns
    -------
    Figure
    """
    runs = group.runs
    n = next((r.q.shape[1] for r in runs if r.q.ndim == 2 and r.q.shape[1]), len(x_d))
    cols = max(2, n)
    rows = 5
    fig = new_figure(7.3, 1.9 * rows + 0.7)
    gs = fig.add_gridspec(rows, cols)
    shortfall = False
    for i in range(n):
        plot_torque(fig.add_subplot(gs[0, i]), runs, i, _per_axis(tau_max, i),
                    configured=configured)
        plot_task_error(fig.add_subplot(gs[1, i]), runs, i, x_d, configured=configured)
        plot_integrator_state(fig.add_subplot(gs[2, i]), runs, i, configured=configured)
        bound, required = _per_axis(s_I_bound, i), _per_axis(s_I_required, i)
        plot_integrator_output(fig.add_subplot(gs[3, i]), runs, i, bound, required=required,
                               configured=configured)
        shortfall |= _finite(bound) and _finite(required) and abs(required) > abs(bound)
    if n >= 2:
        plot_task_path(fig.add_subplot(gs[4, 0]), runs, x_d, configured=configured)
        plot_error_norm(fig.add_subplot(gs[4, 1:]), runs, x_d, configured=configured)
    else:
        plot_error_norm(fig.add_subplot(gs[4, :]), runs, x_d, configured=configured)
    fig.legend(handles=_legend_handles(runs, configured, s_I_bound, s_I_required, shortfall),
               loc="outside upper center", ncol=3, frameon=False)
    return fig


def _legend_handles(runs, configured, s_I_bound, s_I_required, shortfall: bool) -> list:
    """One handle per run (in the order given), then the reference lines."""
    drawn = {id(d.run): d for d in _plan(runs, configured)}
    handles = [Line2D([], [], label=_label(r), **drawn[id(r)].style.kwargs(12))
               for r in runs if id(r) in drawn]
    handles.append(Line2D([], [], color="#555555", linewidth=_COMMANDED_WIDTH,
                          label="thin: τ_cmd commanded, beyond ±τ̄"))
    handles.append(Line2D([], [], label="±τ̄ (actuator limit)", **_LIMIT))
    if s_I_bound is not None:
        handles.append(Line2D([], [], label="±m_I ε_I (s_I bound)", **_BOUND))
    if s_I_required is not None:
        handles.append(Line2D([], [], label="±required s_I(w₀) of (27)", **_REQUIRED))
    if shortfall:
        handles.append(Patch(label="required s_I(w₀) beyond the bound", **_SHORTFALL))
    return handles


def _unit(v) -> np.ndarray:
    """v / ‖v‖ (the x₁ direction for a zero vector)."""
    v = np.asarray(v, float)
    norm = float(np.linalg.norm(v))
    return v / norm if norm > 0 else np.array([1.0, 0.0])


def _annotate_beyond(ax: Axes, text: str, point, direction: np.ndarray) -> None:
    """A label next to point, offset by 9 pt along direction (away from the arm)."""
    dx, dy = direction
    ha = "left" if dx > 0.3 else ("right" if dx < -0.3 else "center")
    va = "bottom" if dy > 0.3 else ("top" if dy < -0.3 else "center")
    ax.annotate(text, tuple(point), xytext=(9 * dx, 9 * dy), textcoords="offset points",
                ha=ha, va=va, fontsize=8, zorder=_MARK_Z + 1)


def _equal_view(ax: Axes, points: np.ndarray, pad: float) -> None:
    """Limits around points (k, 2) [m], widened by pad times the larger span on every side,
    at equal aspect (the axes box, not the limits, takes the aspect: labels placed inside
    the padding stay inside the axes)."""
    lo, hi = np.nanmin(points, axis=0), np.nanmax(points, axis=0)
    margin = pad * max(float(np.max(hi - lo)), 1e-3)
    ax.set_xlim(lo[0] - margin, hi[0] + margin)
    ax.set_ylim(lo[1] - margin, hi[1] + margin)
    ax.set_aspect("equal", adjustable="box")


def arm_figure(model: ArmModel, q0: ArrayLike | None, q_e: ArrayLike,
               mirror: ArrayLike | None = None, workspace_q: ArrayLike | None = None,
               x_d: ArrayLike | None = None) -> Figure:
    """The arm drawn in task space at q(0), at q_e and at the mirror configuration.

    Links are thick segments and joints circles (``model.link_points``: base, joints, tip
    [m]), one polyline per configuration, each with its own line style; the task-space
    image x(Ω) of sampled workspace configurations is a light point cloud; x_d is a star.

    Parameters
    ----------
    model : ArmModel
        The true arm (``link_points(q)`` (n+1, 2) [m], ``forward(q)`` x(q) [m], ``n``).
    q0 : array (n,) or None
        The initial configuration q(0) [rad]; None: not drawn.
    q_e : array (n,)
        The equilibrium configuration of x_d [rad].
    mirror : array (n,), optional
        The other inverse-kinematics solution of x_d (other elbow branch) [rad].
    workspace_q : array (N, n), optional
        Joint configurations inside the workspace Ω [rad]; their images x(q) are drawn.
    x_d : array (2,), optional
        The set point [m].

    Returns
    -------
    Figure
    """
    fig = new_figure(4.8, 4.8)
    ax = fig.add_subplot()
    handles, points = [], []
    if workspace_q is not None and np.size(workspace_q):
        Q = np.asarray(workspace_q, float).reshape(-1, model.n)
        X = np.asarray(model.forward(Q.T), float).reshape(-1, Q.shape[0])
        ax.scatter(X[0], X[1], s=3, color=_CLOUD, alpha=0.6, linewidths=0, zorder=1,
                   rasterized=Q.shape[0] > RASTER_POINTS, label="image of Ω")
        points.append(X[:2].T)
        handles.append(Line2D([], [], color=_CLOUD, marker="o", markersize=6,
                              linestyle="none", label="image of Ω: x(q), q ∈ Ω"))
    poses = (("q0", q0, "q(0)"), ("q_e", q_e, "q_e"),
             ("mirror", mirror, "mirror (other elbow branch)"))
    tips = {}
    for z, (key, q, name) in enumerate(poses):
        if q is None:
            continue
        P = np.asarray(model.link_points(np.asarray(q, float)), float)
        st = CONFIGURATION_STYLES[key]
        (line,) = ax.plot(P[:, 0], P[:, 1], color=st.color, linestyle=st.linestyle,
                          linewidth=st.linewidth, marker=st.marker, markersize=7,
                          markerfacecolor="white", markeredgecolor=st.color,
                          markeredgewidth=1.5, solid_capstyle="round",
                          zorder=5 - z,                 # q(0) on top
                          label=mpl_text(f"{name} = {fmt_vector(q, 4)} rad"))
        handles.append(line)
        tips[key] = (P[-1], _unit(P[-1] - P[-2]))      # the tip and its last link's way
        points.append(P)
    base = np.asarray(model.link_points(np.asarray(q_e, float)), float)[0]
    handles += ax.plot(*base, marker="s", markersize=8, color="black", linestyle="none",
                       zorder=_MARK_Z, label="base")
    if "q0" in tips:
        _annotate_beyond(ax, "x(0)", *tips["q0"])
    if x_d is not None:
        x_d = np.asarray(x_d, float)
        points.append(x_d[None, :2])
        handles += ax.plot(x_d[0], x_d[1], marker="*", markersize=13, color="#E69F00",
                           markeredgecolor="black", linestyle="none", zorder=_MARK_Z,
                           label="x_d")
        # beyond the tips that reach x_d (q_e, mirror), away from their last links
        ways = [d for key, (_, d) in tips.items() if key != "q0"]
        _annotate_beyond(ax, "x_d", x_d[:2], _unit(np.sum(ways, axis=0)) if ways
                         else np.array([1.0, 0.0]))
    _equal_view(ax, np.vstack(points), ARM_PAD)
    ax.set_xlabel("x₁ [m]")
    ax.set_ylabel("x₂ [m]")
    ax.set_title("arm in task space")
    fig.legend(handles=handles, loc="outside upper center", ncol=2, frameon=False)
    return fig
