"""The simulation figures of the report (the paper's Figs. 4-9 and the arm in task space):
units on every axis, lines of distinct schemes apart in grey print even where their data
coincide, the configured law on top, commanded against applied torque, the integrator state
w and the level s_I(w₀) of (27) against the bound m_I ε_I, and the arm drawn from the model's
own link points."""

from __future__ import annotations

from dataclasses import replace
from itertools import combinations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure

from rnpid_verify.config import parse_config
from rnpid_verify.derivations.model import build_model
from rnpid_verify.reports.figure_style import report_rc, scheme_style, svg_bytes, svg_size_px
from rnpid_verify.reports.simulation_figures import (
    SYMLOG_RATIO,
    W_UNIT,
    arm_figure,
    coinciding_runs,
    group_simulations,
    plot_integrator_output,
    plot_integrator_state,
    plot_torque,
    scheme_label,
    simulation_figure,
)
from rnpid_verify.sim.controllers import SCHEMES

from ..conftest import load_example_dict
from .builders import synthetic_simulation

TAU_MAX = [85.0, 85.0]       # τ̄ of Section 4 [N·m]
X_D = [1.2, 0.9]             # x_d of Section 4 [m]
BOUND = [15.0, 15.0]         # m_I ε_I = 3 · 5 of Case 1 [m]
# |s_I(w₀)| of (27) at q_e = (1.2827, 0.5719) for Case 1 (K_I = 1): axis 1 below the bound
# here on purpose (a made-up level), axis 2 the real 106.3, far above it.
REQUIRED = [12.0, 106.29]
LABELS = {scheme_label(s): s for s in SCHEMES}


def _dash(line) -> tuple:
    # Line2D has no public getter for its dash tuple: get_linestyle() says "--" for any.
    return line._unscaled_dash_pattern


def _run_lines(ax, commanded: bool = False) -> list:
    """(scheme, line) of the run lines of an axes (applied, or the commanded τ_cmd ones)."""
    out = []
    for line in ax.get_lines():
        label = line.get_label()
        if commanded and label.startswith("_commanded "):
            label = label.removeprefix("_commanded ")
        elif commanded:
            continue
        if label in LABELS:
            out.append((LABELS[label], line))
    return out


def _shifted(run, dx: float):
    """The same run with x(t) moved by dx [m] on every axis."""
    return replace(run, x=np.asarray(run.x) + dx)


@pytest.fixture(scope="module")
def all_schemes():
    """One synthetic run per scheme: the data of all of them coincide."""
    return [synthetic_simulation(s) for s in SCHEMES]


def _figure(runs, **kw) -> Figure:
    (group,) = group_simulations(runs)
    with report_rc():
        fig = simulation_figure(group, TAU_MAX, X_D, BOUND, **kw)
        svg = svg_bytes(fig)
    assert svg.startswith(b"<?xml") and min(svg_size_px(svg)) > 100
    return fig


def _panels(fig: Figure, title: str) -> list:
    return [ax for ax in fig.axes if ax.get_title().startswith(title)]


def test_old_call_still_works_and_every_axis_has_a_unit(all_schemes):
    (group,) = group_simulations(all_schemes)
    with report_rc():
        fig = simulation_figure(group, TAU_MAX, X_D, BOUND)       # the call of build.py
        svg_bytes(fig)
    labels = [(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes]
    assert len(fig.axes) == 4 * 2 + 2
    assert all(x and y and "[" in x and "[" in y for x, y in labels), labels
    assert ("t [s]", "τ₁ [N·m]") in labels and ("t [s]", f"w₂ [{W_UNIT}]") in labels
    assert ("t [s]", "‖x̃‖ [m]") in labels and ("x₁ [m]", "x₂ [m]") in labels
    legend = " ".join(t.get_text() for t in fig.legends[0].texts)
    assert "Sch.-A" in legend and "±τ̄" in legend and "required" not in legend


def test_distinct_schemes_differ_in_dash_and_marker_even_when_their_data_coincide(all_schemes):
    fig = _figure(all_schemes, s_I_required=REQUIRED)
    for ax in fig.axes:
        for commanded in (False, True):
            lines = _run_lines(ax, commanded)
            if commanded and not lines:
                continue
            assert {s for s, _ in lines} == set(SCHEMES), ax.get_title()
            dashes = [_dash(line) for _, line in lines]
            assert len(set(dashes)) == len(SCHEMES), (ax.get_title(), dashes)
    # the data coincide, so every line carries markers, each set at its own phase
    ax = _panels(fig, "task-space error, axis 1")[0]
    lines = _run_lines(ax)
    assert all(line.get_marker() not in ("", "None", None) for _, line in lines)
    assert len({(line.get_marker(), _dash(line)) for _, line in lines}) == len(SCHEMES)
    assert len({str(line.get_markevery()) for _, line in lines}) == len(SCHEMES)


def test_scheme_styles_paper_schemes_solid_and_dotted_others_marked():
    styles = {s: scheme_style(s) for s in SCHEMES}
    assert styles["rnpid_simplified"].linestyle == "-"
    assert styles["npid_unbounded"].linestyle == ":"
    assert len({str(st.linestyle) for st in styles.values()}) == len(SCHEMES)
    assert all(st.marker for s, st in styles.items()
               if s not in ("rnpid_simplified", "npid_unbounded"))


@pytest.mark.parametrize("configured", ["npid_back_calculation", "rnpid_simplified"])
def test_configured_law_is_drawn_last_and_on_top(all_schemes, configured):
    runs = [_shifted(r, 0.01 * k) for k, r in enumerate(all_schemes)]
    fig = _figure(runs, configured=configured, s_I_required=REQUIRED)
    checked = 0
    for ax in fig.axes:
        lines = _run_lines(ax) + _run_lines(ax, commanded=True)
        if not lines:
            continue
        mine = [line.get_zorder() for s, line in lines if s == configured]
        others = [line.get_zorder() for s, line in lines if s != configured]
        assert mine and min(mine) > max(others), ax.get_title()
        assert _run_lines(ax)[-1][0] == configured      # the last run line drawn
        checked += 1
    assert checked == len(fig.axes)


def test_coinciding_runs_groups_identical_paths_only():
    a = synthetic_simulation("npid_unbounded")
    b = synthetic_simulation("npid_back_calculation")
    c = _shifted(synthetic_simulation("npid_conditional_integration"), 1e-3)
    d = synthetic_simulation("rnpid_simplified", t_final=10.0)     # same shape, other span
    assert coinciding_runs([a, b, c, d]) == [[scheme_label("npid_unbounded"),
                                             scheme_label("npid_back_calculation")]]
    assert coinciding_runs([a, c]) == []
    assert coinciding_runs([a, c], rtol=1e-2) == [[scheme_label("npid_unbounded"),
                                                   scheme_label("npid_conditional_integration")]]
    assert coinciding_runs([a]) == [] and coinciding_runs([]) == []


def test_coinciding_runs_compare_on_a_common_time_grid():
    fine = synthetic_simulation("npid_unbounded", k=4001)
    coarse = synthetic_simulation("npid_back_calculation", k=2001)   # every other point
    assert coinciding_runs([fine, coarse], rtol=1e-4) == [[scheme_label("npid_unbounded"),
                                                           scheme_label("npid_back_calculation")]]
    assert coinciding_runs([fine, _shifted(coarse, 1e-2)], rtol=1e-4) == []


def test_torque_panel_shows_commanded_beyond_the_limits_and_applied_within():
    runs = [synthetic_simulation("rnpid_simplified"), synthetic_simulation("npid_unbounded")]
    fig = Figure()
    ax = fig.add_subplot()
    plot_torque(ax, runs, 0, 85.0)
    applied, commanded = _run_lines(ax), _run_lines(ax, commanded=True)
    assert len(applied) == len(commanded) == 2
    assert all(np.nanmax(np.abs(line.get_ydata())) <= 85.0 for _, line in applied)
    # synthetic τ_cmd starts at 120 N·m: the thin line shows the excess, nothing else
    assert all(np.nanmax(line.get_ydata()) > 85.0 for _, line in commanded)
    assert all(np.isnan(line.get_ydata()).any() for _, line in commanded)
    assert all(c.get_linewidth() < a.get_linewidth()
               for (_, a), (_, c) in zip(applied, commanded))
    limits = {float(line.get_ydata()[0]) for line in ax.get_lines()
              if line.get_label() == "±τ̄"}
    assert limits == {85.0, -85.0}
    assert ax.get_ylabel() == "τ₁ [N·m]" and ax.get_xlabel() == "t [s]"


def test_torque_panel_keeps_the_limits_in_view_when_the_command_is_huge():
    run = synthetic_simulation("npid_unbounded")
    run = replace(run, tau_cmd=np.asarray(run.tau_cmd) * 50.0)      # 6000 N·m at t = 0
    fig = Figure()
    ax = fig.add_subplot()
    plot_torque(ax, [run], 0, 85.0)
    assert ax.get_ylim() == pytest.approx((-170.0, 170.0))
    assert "6e+03 N·m" in ax.get_title()


def test_integrator_state_symlog_only_when_the_peaks_differ_by_orders():
    a = synthetic_simulation("rnpid_simplified")
    near = replace(synthetic_simulation("npid_unbounded"), w=np.asarray(a.w) * 3.0)
    far = replace(synthetic_simulation("npid_unbounded"), w=np.asarray(a.w) * 10 * SYMLOG_RATIO)
    scales = []
    for runs in ([a, near], [a, far]):
        fig = Figure()
        ax = fig.add_subplot()
        plot_integrator_state(ax, runs, 0)
        scales.append(ax.get_yscale())
        assert ax.get_ylabel() == f"w₁ [{W_UNIT}]"
        assert np.max(np.abs(_run_lines(ax)[1][1].get_ydata())) == pytest.approx(
            np.max(np.abs(runs[1].w[:, 0])))
    assert scales == ["linear", "symlog"]


def test_s_I_panels_draw_the_required_level_and_flag_a_shortfall(all_schemes):
    fig = _figure(all_schemes[:2], s_I_required=REQUIRED)
    panels = _panels(fig, "s_I(w)")
    assert len(panels) == 2
    for ax, required, bound in zip(panels, REQUIRED, BOUND):
        levels = {round(float(line.get_ydata()[0]), 6) for line in ax.get_lines()
                  if line.get_label() == "required s_I(w₀)"}
        assert levels == {required, -required}
        bounds = {float(line.get_ydata()[0]) for line in ax.get_lines()
                  if line.get_label() == "±m_I ε_I"}
        assert bounds == {bound, -bound}
        lo, hi = ax.get_ylim()
        assert lo <= -required and hi >= required
        short = required > bound
        assert ("required > bound" in ax.get_title()) == short
        assert (len([p for p in ax.patches if p.get_hatch()]) == 2) == short
        assert ax.get_ylabel().startswith("s_I,") and ax.get_ylabel().endswith(f"[{W_UNIT}]")
    legend = " ".join(t.get_text() for t in fig.legends[0].texts)
    assert "required s_I(w₀)" in legend and "beyond the bound" in legend


def test_s_I_panel_without_required_level_draws_only_the_bound():
    fig = Figure()
    ax = fig.add_subplot()
    plot_integrator_output(ax, [synthetic_simulation()], 0, 15.0)
    assert not [line for line in ax.get_lines() if line.get_label() == "required s_I(w₀)"]
    assert not ax.patches and ax.get_title() == "s_I(w), axis 1"


@pytest.fixture(scope="module")
def case1():
    """The arm of Section 4, Case 1, with q(0), q_e, its mirror and samples of Ω."""
    config = parse_config(load_example_dict("paper_case1.toml"))
    model = build_model(config)
    q0 = np.asarray(config.task.q0, float)
    sols = model.inverse_kinematics(np.asarray(config.task.x_d, float))
    q_e = next(q for q in sols if q[0] - q[1] >= 0.1)       # the one inside Ω
    mirror = next(q for q in sols if q[0] - q[1] < 0.1)
    lo, hi = np.array([0.2, -0.3]), np.array([1.6, 0.9])     # Ω of paper_case1.toml
    Q = lo + (hi - lo) * np.random.default_rng(1).random((500, 2))
    return model, q0, q_e, mirror, Q[Q[:, 0] - Q[:, 1] >= 0.1], np.asarray(config.task.x_d)


def _polylines(ax) -> list[np.ndarray]:
    return [np.asarray(line.get_xydata()) for line in ax.get_lines() if len(line.get_xdata()) > 1]


@pytest.mark.parametrize("with_mirror", [True, False])
def test_arm_figure_draws_the_model_link_points(case1, with_mirror):
    model, q0, q_e, mirror, Q, x_d = case1
    with report_rc():
        fig = arm_figure(model, q0, q_e, mirror=mirror if with_mirror else None,
                         workspace_q=Q, x_d=x_d)
        svg_bytes(fig)
    (ax,) = fig.axes
    configs = [q0, q_e] + ([mirror] if with_mirror else [])
    drawn = _polylines(ax)
    assert len(drawn) == len(configs)
    for q in configs:
        P = model.link_points(q)
        assert P.shape == (model.n + 1, 2)
        assert sum(d.shape == P.shape and np.allclose(d, P) for d in drawn) == 1
    styles = {(line.get_linestyle(), str(_dash(line)), line.get_color())
              for line in ax.get_lines() if len(line.get_xdata()) > 1}
    assert len(styles) == len(configs)
    assert np.allclose(model.link_points(q_e)[-1], x_d)      # q_e puts the tip on x_d
    (cloud,) = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert np.allclose(cloud.get_offsets(), model.forward(Q.T)[:2].T)
    legend = [t.get_text() for t in fig.legends[0].texts]
    assert any(t.startswith("image of Ω") for t in legend) and "x_d" in legend
    assert sum(t.startswith("mirror") for t in legend) == int(with_mirror)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x₁ [m]", "x₂ [m]")
    assert ax.get_aspect() == 1.0


def test_arm_figure_without_q0(case1):
    model, _, q_e, mirror, _, x_d = case1
    fig = arm_figure(model, None, q_e, mirror, None, x_d)          # positional, as build.py
    (ax,) = fig.axes
    assert len(_polylines(ax)) == 2 and not ax.collections
    assert [t.get_text() for t in ax.texts] == ["x_d"]


def test_arm_figure_labels_do_not_collide(case1):
    model, q0, q_e, mirror, Q, x_d = case1
    with report_rc():
        fig = arm_figure(model, q0, q_e, mirror=mirror, workspace_q=Q, x_d=x_d)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
    renderer = canvas.get_renderer()
    (ax,) = fig.axes
    boxes = [t.get_window_extent(renderer) for t in ax.texts]
    assert [t.get_text() for t in ax.texts] == ["x(0)", "x_d"]
    title = ax.title.get_window_extent(renderer)
    legend = fig.legends[0].get_window_extent(renderer)
    axes_box = ax.get_window_extent(renderer)
    for a, b in combinations(boxes + [title, legend], 2):
        assert not a.overlaps(b)
    assert all(axes_box.contains(b.x0, b.y0) and axes_box.contains(b.x1, b.y1) for b in boxes)


def test_no_pyplot_figures(all_schemes, case1):
    import matplotlib.pyplot as plt

    _figure(all_schemes, configured="rnpid_simplified", s_I_required=REQUIRED)
    model, q0, q_e, mirror, Q, x_d = case1
    arm_figure(model, q0, q_e, mirror=mirror, workspace_q=Q, x_d=x_d)
    assert plt.get_fignums() == []
