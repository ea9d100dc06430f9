"""The plotting functions: they take an Axes or return a Figure, label axes with units, draw
legends, never go through pyplot, and keep what matters when they thin a series."""

from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib.figure import Figure

from rnpid_verify.reports.build import _Figures
from rnpid_verify.reports.figure_style import new_figure, report_rc, svg_bytes, svg_size_px
from rnpid_verify.reports.map_figures import map_figures
from rnpid_verify.reports.simulation_figures import (
    envelope,
    group_simulations,
    plot_applied_torque,
    simulation_figure,
)
from rnpid_verify.reports.workspace_figure import WitnessGroup, WorkspaceData, workspace_figure

from .builders import synthetic_map_2d, synthetic_map_slice, synthetic_simulation


def _labels(fig: Figure) -> list[tuple[str, str]]:
    return [(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes if ax.get_label() !=
            "<colorbar>"]


def _no_pyplot_figures():
    import matplotlib.pyplot as plt

    return plt.get_fignums() == []


def test_simulation_figure_has_units_legend_and_limits():
    runs = [synthetic_simulation("rnpid_simplified"), synthetic_simulation("npid_unbounded")]
    (group,) = group_simulations(runs)
    assert group.paper_figure == "Figs. 4–5"
    with report_rc():
        fig = simulation_figure(group, [85.0, 85.0], [1.2, 0.9], [15.0, 15.0])
        svg = svg_bytes(fig)
    labels = _labels(fig)
    assert ("t [s]", "τ₁ [N·m]") in labels
    assert all("[" in x and "[" in y for x, y in labels)
    assert fig.legends and "Sch.-A" in " ".join(t.get_text() for t in fig.legends[0].texts)
    torque = fig.axes[0]
    assert {85.0, -85.0} <= {float(line.get_ydata()[0]) for line in torque.lines
                             if len(set(line.get_ydata())) == 1}
    assert svg.startswith(b"<?xml") and min(svg_size_px(svg)) > 100
    assert _no_pyplot_figures()


def test_sch_a_solid_and_sch_b_dotted_as_in_the_paper():
    fig = Figure()
    ax = fig.add_subplot()
    plot_applied_torque(ax, [synthetic_simulation("rnpid_simplified"),
                             synthetic_simulation("npid_unbounded")], 0, 85.0)
    styles = [line.get_linestyle() for line in ax.lines[:2]]
    assert styles == ["-", ":"]


def test_envelope_keeps_peaks():
    t = np.linspace(0, 1, 100_001)
    y = np.sin(40 * t)
    y[54_321] = 7.0
    tt, yy = envelope(t, y, 900)
    assert tt.size <= 905
    assert yy.max() == 7.0 and np.isclose(yy.min(), y.min())
    assert tt[0] == 0 and tt[-1] == 1


def _envelope_by_bucket(t, y, max_points):
    """The envelope's definition, one bucket at a time: its first point, its first finite
    smallest and largest, and the last point of the series."""
    k = t.size
    if k <= max_points:
        return t, y
    edges = np.linspace(0, k, max(1, max_points // 3) + 1).astype(int)
    idx = [0, k - 1]
    for a, b in zip(edges[:-1], edges[1:]):
        if b > a:
            seg = np.where(np.isfinite(y[a:b]), y[a:b], np.nan)
            idx.append(a)
            if np.isfinite(seg).any():
                idx += [a + int(np.nanargmin(seg)), a + int(np.nanargmax(seg))]
    idx = np.unique(idx)
    return t[idx], y[idx]


@pytest.mark.parametrize("k, max_points", [(5, 7), (3001, 3000), (20_001, 900), (12_345, 301),
                                           (100_000, 3001)])
def test_envelope_is_the_bucket_by_bucket_definition(k, max_points):
    """Ties, NaN gaps (one longer than a bucket) and infinities included."""
    rng = np.random.default_rng(k)
    t = np.linspace(0, 1, k)
    y = np.round(rng.normal(size=k), 1)
    y[rng.integers(0, k, k // 10)] = np.nan
    y[min(100, k - 1):min(400, k)] = np.nan
    y[rng.integers(0, k, 3)] = np.inf
    want, got = _envelope_by_bucket(t, y, max_points), envelope(t, y, max_points)
    assert np.array_equal(want[0], got[0])
    assert np.array_equal(want[1], got[1], equal_nan=True)


@pytest.mark.parametrize("maker, n_figs", [(synthetic_map_2d, 2), (synthetic_map_slice, 1)])
def test_map_figures(maker, n_figs):
    mp = maker()
    with report_rc():
        made = map_figures(mp)
        for _, _, fig in made:
            svg_bytes(fig)
    assert len(made) == n_figs
    fig = made[0][2]
    assert any("[" in x for x, _ in _labels(fig))
    assert _no_pyplot_figures()


@pytest.mark.parametrize("n", [1, 2, 3])
def test_workspace_figure_any_dimension(n):
    lower, upper = -np.ones(n), np.ones(n)
    det = (lambda *q: np.asarray(q[0]) - 0.3) if n else None
    data = WorkspaceData(lower, upper, q_e=np.full(n, 0.5), q0=np.zeros(n),
                         other_equilibria=(), witnesses=(WitnessGroup("W1", (0.9,) * n,
                                                                      ("p",)),),
                         condition_witnesses=(("(33)", (-0.5,) * n),), det_Jhat=det,
                         det_J=det, constraints=(lambda *q: np.asarray(q[0]) + 0.8,),
                         feasible=lambda Z: np.asarray(Z)[:, 0] >= -0.8)
    with report_rc():
        fig = workspace_figure(data)
        svg_bytes(fig)
    assert len(fig.axes) == {1: 1, 2: 1, 3: 3}[n]
    assert all(x.endswith("[rad]") for x, _ in _labels(fig))
    assert _no_pyplot_figures()


def _line_figure(k: int) -> Figure:
    fig = new_figure(3, 2)
    ax = fig.add_subplot()
    ax.plot(np.arange(10), np.arange(10) ** (1 + k / 4), label=f"curve {k}")
    ax.set_xlabel("t [s]")
    ax.legend()
    return fig


def _broken_figure() -> Figure:
    raise RuntimeError("no data for this figure")


def _figures(workers: int) -> _Figures:
    figs = _Figures(raster=True)
    context = {"first": figs.add("a", lambda: _line_figure(0), "A", "a"),
               "maps": [figs.add("b", _broken_figure, "B", "b"),
                        figs.add("c", lambda: _line_figure(2), "C", "c")],
               "nested": {"bad": figs.add("d", _broken_figure, "D", "d"), "other": [1, None]}}
    with report_rc():
        figs.draw(workers)
    figs.context = figs.resolve(context)
    return figs


def test_figures_drawn_in_forked_processes_are_those_drawn_here():
    """The report's figures drawn two at a time in forked children: the same SVG and PNG
    bytes as drawn one after the other here, numbered in the order they were asked for; a
    figure that fails leaves its list (or becomes None) with a warning naming it."""
    here, forked = _figures(1), _figures(2)
    assert forked.files == here.files and set(here.files) == {"a.svg", "c.svg"}
    assert forked.pdf_uris == here.pdf_uris and len(here.pdf_uris) == 2
    ctx = forked.context
    assert [ctx["first"]["number"], ctx["maps"][0]["number"]] == [1, 2]
    assert [f["id"] for f in ctx["maps"]] == ["fig-c"]
    assert ctx["nested"] == {"bad": None, "other": [1, None]}
    assert forked.warnings == here.warnings == [
        "figure b could not be drawn: RuntimeError: no data for this figure",
        "figure d could not be drawn: RuntimeError: no data for this figure"]


def _wide_legend_figure() -> Figure:
    """Constrained layout with a legend below that is wider than the figure (as the basin
    map's): what a crop measured with the wrong renderer would cut off."""
    fig = new_figure(3.0, 2.5)
    ax = fig.add_subplot()
    for k in range(4):
        ax.plot([0, 1], [k, k + 1], label=f"a long legend entry number {k} of this figure")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x [m]")
    fig.legend(loc="outside lower center", ncol=2, frameon=False)
    return fig


def test_svg_and_png_crop_as_each_format_alone_with_one_layout(monkeypatch):
    """Laid out once, each file is still cropped to its own tight box: the same sizes as
    saving each format alone (where the legend reaches beyond the figure), with three
    drawings of the figure instead of four."""
    from PIL import Image

    from rnpid_verify.reports.figure_style import png_bytes, svg_and_png

    with report_rc():
        alone_svg = svg_bytes(_wide_legend_figure())
        alone_png = Image.open(io.BytesIO(png_bytes(_wide_legend_figure(), dpi=150))).size
        draws = []
        original = Figure.draw
        monkeypatch.setattr(Figure, "draw", lambda self, r: (draws.append(1),
                                                             original(self, r))[1])
        svg, png = svg_and_png(_wide_legend_figure(), 150)
    assert len(draws) == 3
    assert svg_size_px(svg) == svg_size_px(alone_svg)
    assert svg_size_px(svg)[0] > 3.0 * 96           # the legend is wider than the figure
    size = Image.open(io.BytesIO(png)).size
    assert all(abs(a - b) <= 1 for a, b in zip(size, alone_png)), (size, alone_png)
