"""The feasibility-map figures: continuous margins with their zero contours, p_max with the
design p, Section 2.3's tuning band, slices, markers, and a sentence instead of a flat map.

Maps are built here with stable row ids ("28", "33", "34", "52"), the labels of
:func:`rnpid_verify.design.axes.label` and the units of the conditions' records; one test draws
real maps of ``examples/certified_two_link.toml`` (cheap tests only, ``exact_budget=0``).
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import QuadMesh
from matplotlib.contour import ContourSet
from matplotlib.figure import Figure

from rnpid_verify import theorem1 as t1
from rnpid_verify.design.axes import UNITS, label
from rnpid_verify.design.map_result import MapResult, StatusCode
from rnpid_verify.reports.figure_style import report_rc, svg_bytes
from rnpid_verify.reports.map_figures import (
    downsample_map,
    map_figures,
    map_sentence,
    param_label,
)

ROWS = ("28", "33", "34", "52")


def _binding(statuses: dict, margins: dict) -> np.ndarray:
    """The failing row, else the smallest margin (as the maps module decides)."""
    rows = list(statuses)
    out = np.empty(next(iter(statuses.values())).shape, dtype="<U32")
    for idx in np.ndindex(out.shape):
        failing = [r for r in rows if statuses[r][idx] != "HOLDS"]
        out[idx] = failing[0] if failing else min(rows, key=lambda r: margins[r][idx])
    return out


def make_map(margins: dict, *, x_param="K_p", x=None, y_param="K_v", y=None,
             p_max=None, design=(10.0, 10.0), config_p=0.05, undecided=0.0) -> MapResult:
    """A MapResult with ids as keys; a status is HOLDS where the margin is positive, FAILS
    where negative, INCONCLUSIVE where |margin| < ``undecided``."""
    x = np.geomspace(1.0, 100.0, 21) if x is None else np.asarray(x, float)
    y = None if y_param is None else (np.geomspace(1.0, 100.0, 17) if y is None
                                      else np.asarray(y, float))
    margins = {r: np.asarray(m, float) for r, m in margins.items()}
    statuses = {}
    for r, m in margins.items():
        st = np.where(m > 0, "HOLDS", "FAILS").astype("<U12")
        st[np.abs(m) < undecided] = "INCONCLUSIVE"
        statuses[r] = st
    certified = np.all([s == "HOLDS" for s in statuses.values()], axis=0)
    units = {x_param: UNITS[x_param]} | ({y_param: UNITS[y_param]} if y_param else {})
    units |= {r: t1.spec(r).unit for r in margins}
    if p_max is not None:
        units["p_max"] = UNITS["p"]
    return MapResult(name="test map", x_param=x_param, x=x, y_param=y_param, y=y,
                     statuses=statuses, margins=margins, binding=_binding(statuses, margins),
                     certified=certified, p_max=p_max,
                     design_point=design if y_param else (design[0], None),
                     config_p=config_p, units=units, labels={r: label(r) for r in margins})


def grid(mp):
    return np.meshgrid(mp.x, mp.y)


def gains_map(config_p=0.05, design=(10.0, 10.0)) -> MapResult:
    """A (K_p, K_v) map: (34) changes sign along K_p, (33) along K_v, p_max grows with K_p."""
    x, y = np.geomspace(1.0, 100.0, 21), np.geomspace(1.0, 100.0, 17)
    X, Y = np.meshgrid(x, y)
    margins = {"28": np.full(X.shape, 0.7), "33": 40.0 * np.log(Y / 2.0),
               "34": 5.0 * np.log(X / 5.0), "52": np.full(X.shape, 24.7)}
    p_max = np.where((X > 5.0) & (Y > 2.0), 0.02 * np.log(X), np.nan)
    return make_map(margins, x=x, y=y, p_max=p_max, config_p=config_p, design=design,
                    undecided=0.5)


def tuning_map(intersect: bool) -> MapResult:
    """A (K_I, ε_I) map: (28) holds for K_I·ε_I above 10, (52) below 50 (intersecting) or
    below 5 (disjoint)."""
    x, y = np.geomspace(0.5, 100.0, 25), np.geomspace(0.05, 20.0, 23)
    X, Y = np.meshgrid(x, y)
    top = 50.0 if intersect else 5.0
    margins = {"28": np.log(X * Y / 10.0), "33": np.full(X.shape, 1483.0),
               "34": np.full(X.shape, 3.5), "52": 30.0 * (1.0 - X * Y / top)}
    return make_map(margins, x_param="K_I", x=x, y_param="eps_I", y=y, design=(10.0, 2.0))


def slice_map() -> MapResult:
    x = np.geomspace(1.0, 1000.0, 40)
    margins = {"28": np.full(x.shape, 0.7), "33": 10.0 * x, "34": np.log(x / 30.0),
               "52": np.full(x.shape, 24.7)}
    return make_map(margins, x=x, y_param=None, design=(100.0, None),
                    p_max=np.where(x > 30.0, 0.02 * np.log(x / 25.0), np.nan))


def draw(mp, markers=None):
    with report_rc():
        made = map_figures(mp, markers=markers)
        for _, _, fig in made:
            svg = svg_bytes(fig)
            assert svg.startswith(b"<?xml") and b"<svg" in svg
    return made


def legend_texts(fig: Figure) -> list[str]:
    return [t.get_text() for leg in fig.legends for t in leg.texts]


def zero_contours(ax) -> list[ContourSet]:
    return [c for c in ax.collections if isinstance(c, ContourSet) and not c.filled
            and list(c.levels) == [0.0] and any(len(p.vertices) for p in c.get_paths())]


def _no_pyplot_figures() -> bool:
    import matplotlib.pyplot as plt

    return plt.get_fignums() == []


MAPS = {"gains": gains_map, "tuning": lambda: tuning_map(True), "slice": slice_map}


@pytest.mark.parametrize("name", list(MAPS))
def test_every_axes_has_labels_with_units(name):
    made = draw(MAPS[name]())
    assert made
    for _, caption, fig in made:
        assert caption
        for ax in fig.axes:
            if ax.get_label() == "<colorbar>":
                assert ax.get_ylabel() or ax.get_xlabel()
            else:
                assert "[" in ax.get_xlabel() and "[" in ax.get_ylabel(), (name, ax.get_title())
    assert _no_pyplot_figures()


def test_axis_labels_are_short_and_geometric_grids_log():
    mp = gains_map()
    assert param_label(mp, "K_p") == "$K_p$ [N]"
    assert param_label(mp, "K_v") == "$K_v$ [N·m·s/rad]"
    assert param_label(tuning_map(True), "eps_I") == r"$\varepsilon_I$ [m]"
    (_, _, fig) = next(f for f in draw(mp) if f[0] == "margins")
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"


def test_which_figures_each_map_gets():
    assert [s for s, _, _ in draw(gains_map())] == ["p_max", "margins"]
    assert [s for s, _, _ in draw(tuning_map(True))] == ["tuning_band", "margins"]
    assert [s for s, _, _ in draw(slice_map())] == ["slice"]


def test_margin_panels_only_for_conditions_that_vary():
    (_, caption, fig) = next(f for f in draw(gains_map()) if f[0] == "margins")
    titles = [ax.get_title() for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert titles == ["margin of (33)", "margin of (34)"]
    assert "constant over the map: (28) holds" in caption and "(52) holds" in caption


def test_zero_contour_where_a_margin_changes_sign():
    (_, _, fig) = next(f for f in draw(gains_map()) if f[0] == "margins")
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert all(zero_contours(ax) for ax in panels)
    # (34) = 5 log(K_p/5): the boundary is the vertical line K_p = 5
    (cs,) = zero_contours(panels[1])
    xs = np.concatenate([p.vertices[:, 0] for p in cs.get_paths() if len(p.vertices)])
    assert np.allclose(xs, 5.0, rtol=0.05)


def test_no_zero_contour_when_a_margin_keeps_its_sign():
    x, y = np.geomspace(1.0, 100.0, 11), np.geomspace(1.0, 100.0, 9)
    X, Y = np.meshgrid(x, y)
    mp = make_map({"33": np.log(X / 3.0), "34_damping": 1.0 + X * Y}, x=x, y=y)
    (_, _, fig) = draw(mp)[0]
    panels = {ax.get_title(): ax for ax in fig.axes if ax.get_label() != "<colorbar>"}
    assert zero_contours(panels["margin of (33)"])
    assert not zero_contours(panels["margin of (34): K_v − αηI > 0"])


def test_colour_bars_are_labelled_with_the_condition_and_its_unit():
    (_, _, fig) = next(f for f in draw(gains_map()) if f[0] == "margins")
    bars = [ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert bars == ["(33) [λ_min, units of K_p ρ]", "(34) [N·m·s/rad]"]


def test_undecided_points_are_masked_and_hatched():
    (_, _, fig) = next(f for f in draw(gains_map()) if f[0] == "margins")
    ax = next(ax for ax in fig.axes if ax.get_title() == "margin of (34)")
    (mesh,) = [c for c in ax.collections if isinstance(c, QuadMesh)]
    assert np.ma.getmaskarray(mesh.get_array()).any()
    assert any(isinstance(c, ContourSet) and c.filled and c.hatches[0] == "///"
               for c in ax.collections)
    assert "undecided (INCONCLUSIVE)" in legend_texts(fig)


def test_pcolormesh_is_rasterized():
    meshes = [c for mp in (gains_map(), tuning_map(False)) for _, _, fig in draw(mp)
              for ax in fig.axes for c in ax.collections if isinstance(c, QuadMesh)]
    assert meshes and all(m.get_rasterized() for m in meshes)


MARKERS = [{"label": "synthesis candidate", "x": 20.0, "y": 10.0, "kind": "synthesis"},
           {"label": "remedy: raise K_v", "x": 10.0, "y": 30.0, "kind": "remedy"},
           {"label": "remedy: raise K_p", "x": 30.0, "y": 10.0, "kind": "remedy"}]


@pytest.mark.parametrize("suffix", ["p_max", "margins"])
def test_design_synthesis_and_remedy_markers(suffix):
    (_, _, fig) = next(f for f in draw(gains_map(), MARKERS) if f[0] == suffix)
    texts = legend_texts(fig)
    for name in ("design point (configuration)", "synthesis candidate", "remedy: raise K_v",
                 "remedy: raise K_p"):
        assert name in texts
    ax = fig.axes[0]
    points = [ln for ln in ax.lines if ln.get_linestyle() == "None"]
    shapes = [ln.get_marker() for ln in points]
    assert shapes[-1] == "*" and "D" in shapes and "^" in shapes and "v" in shapes
    assert points[-1].get_zorder() == max(ln.get_zorder() for ln in points)
    assert (points[-1].get_xdata()[0], points[-1].get_ydata()[0]) == (10.0, 10.0)
    # the hollow diamond and triangles do not hide what lies under them
    assert all(ln.get_markerfacecolor() == "none" for ln in points if ln.get_marker() != "*")


def test_marker_outside_the_map_keeps_the_grid_limits():
    markers = [{"label": "remedy far away", "x": 1e4, "y": 10.0, "kind": "remedy"}]
    (_, _, fig) = next(f for f in draw(gains_map(), markers) if f[0] == "p_max")
    assert "remedy far away (outside the map)" in legend_texts(fig)
    assert fig.axes[0].get_xlim()[1] < 200.0


def test_a_bad_marker_raises():
    with pytest.raises(ValueError, match="kind must be one of"):
        map_figures(gains_map(), markers=[{"label": "x", "x": 1.0, "y": 1.0,
                                           "kind": "wish"}])
    with pytest.raises(ValueError, match="marker 0"):
        map_figures(gains_map(), markers=[{"label": "x", "y": 1.0, "kind": "remedy"}])


def test_p_max_figure_and_caption():
    mp = gains_map(config_p=0.05)
    (_, caption, fig) = next(f for f in draw(mp) if f[0] == "p_max")
    ax = fig.axes[0]
    bar = next(a for a in fig.axes if a.get_label() == "<colorbar>")
    assert bar.get_ylabel() == "largest certifiable p [m/rad]"
    design_p = [c for c in ax.collections if isinstance(c, ContourSet) and not c.filled
                and np.allclose(c.levels, [0.05])]
    assert design_p and any(len(p.vertices) for p in design_p[0].get_paths())
    assert "design p" in [t.get_text() for t in ax.texts]
    texts = legend_texts(fig)
    assert "p_max = design p = 0.05 m/rad" in texts and "no certifiable p" in texts
    assert not any("above every" in t or "outside" in t for t in texts)
    # the design point (10, 10) is a grid point: p_max = 0.02 ln 10
    assert f"p_max at the design point: {0.02 * np.log(10.0):.3g} m/rad" in caption


def test_p_max_caption_when_no_p_works_at_the_design_point():
    (_, caption, _) = next(f for f in draw(gains_map(design=(2.0, 10.0))) if f[0] == "p_max")
    assert "no p works at the design point" in caption
    assert "p_max at the design point" not in caption


@pytest.mark.parametrize("config_p, expected", [(1.0, "above every p_max of the map"),
                                                (1e-4, "below every p_max of the map")])
def test_design_p_outside_the_colour_range_is_said_as_it_is(config_p, expected):
    (_, _, fig) = next(f for f in draw(gains_map(config_p=config_p)) if f[0] == "p_max")
    texts = legend_texts(fig)
    assert any(expected in t for t in texts)
    other = ({"above", "below"} - {expected.split()[0]}).pop()
    assert not any(other in t for t in texts)


@pytest.mark.parametrize("intersect", [True, False])
def test_tuning_band_caption_says_whether_28_and_52_intersect(intersect):
    mp = tuning_map(intersect)
    both = (mp.statuses["28"] == "HOLDS") & (mp.statuses["52"] == "HOLDS")
    assert both.any() == intersect
    (suffix, caption, fig) = draw(mp)[0]
    assert suffix == "tuning_band"
    assert "(28)" in caption and "(52)" in caption
    assert ("do not intersect" in caption) == (not intersect)
    assert (f"intersect at {int(both.sum())} of" in caption) == intersect
    texts = legend_texts(fig)
    assert "(28) holds" in texts and "(52) holds" in texts
    assert ("both hold: the tuning band of paper §2.3" in texts) == intersect
    hatches = {c.hatches[0] for c in fig.axes[0].collections
               if isinstance(c, ContourSet) and c.filled and c.hatches[0]}
    assert {"///", "\\\\\\"} <= hatches


def test_slice_lines_zero_line_and_p_max():
    mp = slice_map()
    (_, caption, fig) = draw(mp)[0]
    ax = fig.axes[0]
    lines = [ln for ln in ax.lines if ln.get_label().startswith("(")]
    assert [ln.get_label() for ln in lines] == ["(28) [units of s_I]",
                                                "(33) [λ_min, units of K_p ρ]",
                                                "(34) [N·m·s/rad]", "(52) [N·m]"]
    assert len({str(ln.get_linestyle()) for ln in lines}) == len(lines)
    assert len({ln.get_marker() for ln in lines}) == len(lines)
    assert any(np.all(np.asarray(ln.get_ydata()) == 0.0) for ln in ax.lines)
    assert ax.get_yscale() == "symlog" and ax.get_xscale() == "log"
    assert fig.axes[1].get_ylabel() == "largest certifiable p [m/rad]"
    assert "certified" in legend_texts(fig)
    assert f"p_max at the design point: {0.02 * np.log(100.0 / 25.0):.3g}" in caption


def test_flat_failing_map_gives_a_sentence_and_no_figure():
    x, y = np.geomspace(1.0, 100.0, 9), np.geomspace(1.0, 100.0, 7)
    X, Y = np.meshgrid(x, y)
    mp = make_map({"28": np.full(X.shape, 0.7), "34": -1.0 - 0.01 * X * Y}, x=x, y=y)
    assert set(np.unique(mp.binding)) == {"34"} and not mp.certified.any()
    assert map_figures(mp) == []
    sentence = map_sentence(mp)
    assert sentence.startswith("Every point of the map fails (34)")
    assert "K_p from 1 to 100 N" in sentence


def test_flat_certified_map_gives_a_sentence_and_no_figure():
    x = np.linspace(1.0, 2.0, 5)
    mp = make_map({"33": 1.0 + x, "34": 3.0 + x}, x=x, y_param=None, design=(1.5, None))
    assert mp.certified.all()
    assert map_figures(mp) == []
    assert map_sentence(mp).startswith("Every point of the map (K_p from 1 to 2 N) is "
                                       "certified; the tightest condition is (33)")


def test_a_map_with_an_outcome_that_changes_has_no_sentence():
    assert map_sentence(gains_map()) is None
    assert map_sentence(tuning_map(False)) is None


# --- real maps --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def real_maps():
    from rnpid_verify.config import parse_config
    from rnpid_verify.design import MapAxis, MapContext, MapSpec, feasibility_map
    from tests.conftest import load_example_dict

    ctx = MapContext.build(parse_config(load_example_dict("certified_two_link.toml")))
    specs = [MapSpec("p_max", MapAxis.log("K_p", 1.0, 1000.0, 12),
                     MapAxis.log("K_v", 1.0, 1000.0, 12)),
             MapSpec("band", MapAxis.log("K_I", 0.3, 300.0, 15),
                     MapAxis.log("eps_I", 0.05, 50.0, 15))]
    return [feasibility_map(ctx, s, exact_budget=0) for s in specs]


def test_real_maps_of_the_certified_example(real_maps):
    gains, band = real_maps
    made = {s: (c, f) for s, c, f in draw(gains)}
    assert {"p_max", "margins"} <= set(made)
    caption = made["p_max"][0]
    assert "p_max at the design point:" in caption  # the certified design tolerates a p
    assert not any("above every" in t for t in legend_texts(made["p_max"][1]))
    (suffix, caption, _) = draw(band)[0]
    assert suffix == "tuning_band" and "intersect at" in caption


# --- large maps: drawn in blocks ------------------------------------------------------------
def big_map(nx: int, ny: int) -> MapResult:
    """A (K_p, K_v) map of nx × ny points built from codes (no per-point loop): (33) holds
    above K_v = 2, (34) right of K_p = 5, undecided near each boundary; p_max where both
    hold."""
    x, y = np.geomspace(1.0, 100.0, nx), np.geomspace(1.0, 100.0, ny)
    X, Y = np.meshgrid(x, y)
    margins = {"28": np.full(X.shape, 0.7), "33": 40.0 * np.log(Y / 2.0),
               "34": 5.0 * np.log(X / 5.0)}
    codes = {r: np.where(m > 0.05, StatusCode.HOLDS,
                         np.where(m < -0.05, StatusCode.FAILS, StatusCode.INCONCLUSIVE)
                         ).astype(np.int8) for r, m in margins.items()}
    certified = np.all([c == StatusCode.HOLDS for c in codes.values()], axis=0)
    binding = np.where(codes["34"] != StatusCode.HOLDS, 2,
                       np.where(codes["33"] != StatusCode.HOLDS, 1, 0)).astype(np.int8)
    units = {"K_p": UNITS["K_p"], "K_v": UNITS["K_v"], "p_max": UNITS["p"]}
    units |= {r: t1.spec(r).unit for r in margins}
    return MapResult(name="big map", x_param="K_p", x=x, y_param="K_v", y=y, statuses=codes,
                     margins=margins, binding=binding, certified=certified,
                     p_max=np.where(certified, 0.02 * np.log(X), np.nan),
                     design_point=(10.0, 10.0), config_p=0.05, units=units,
                     labels={r: label(r) for r in margins})


def test_a_large_map_is_drawn_in_blocks_of_its_worst_points():
    mp = big_map(1000, 900)
    codes = dict(mp.status_codes)
    codes["28"] = codes["28"].copy()
    codes["28"][450, 500] = StatusCode.FAILS          # one failing point in a holding block
    codes["28"][10, 10] = StatusCode.INCONCLUSIVE     # one undecided point
    margins = dict(mp.margins, **{"28": mp.margins["28"].copy()})
    margins["28"][450, 500] = -3.0
    mp = with_statuses(mp, codes, margins)
    shown = downsample_map(mp)
    assert shown.certified.shape == (300, 334)         # blocks of 3 × 3 points
    assert len(shown.x) == 334 and len(shown.y) == 300
    assert shown.x[0] > mp.x[0] and abs(shown.x[-1] / mp.x[-1] - 1) < 0.01
    r = np.diff(np.log(shown.x))
    assert np.allclose(r, r[0])                         # still a geometric axis
    st = shown.status_codes["28"]
    assert st[150, 166] == StatusCode.FAILS and shown.margins["28"][150, 166] == -3.0
    assert st[3, 3] == StatusCode.INCONCLUSIVE
    assert np.count_nonzero(st != StatusCode.HOLDS) == 2
    # a block is certified only when all its points are, and has p_max only then
    full = mp.certified[:900, :999].reshape(300, 3, 333, 3).all(axis=(1, 3))
    np.testing.assert_array_equal(shown.certified[:, :333], full)
    assert np.all(np.isnan(shown.p_max[~shown.certified]))
    assert downsample_map(gains_map()) is not None and downsample_map(slice_map()).y is None


def with_statuses(mp: MapResult, codes: dict, margins: dict) -> MapResult:
    """``mp`` with other statuses and margins (certified and p_max follow them)."""
    certified = np.all([c == StatusCode.HOLDS for c in codes.values()], axis=0)
    return MapResult(name=mp.name, x_param=mp.x_param, x=mp.x, y_param=mp.y_param, y=mp.y,
                     statuses=codes, margins=margins, binding=mp.binding_codes,
                     certified=certified, p_max=np.where(certified, mp.p_max, np.nan),
                     design_point=mp.design_point, config_p=mp.config_p, units=mp.units,
                     labels=mp.labels)


def test_a_large_map_figure_draws_at_most_400_cells_per_axis():
    mp = big_map(1201, 700)
    made = {s: (c, f) for s, c, f in draw(mp)}
    assert set(made) == {"p_max", "margins"}
    for suffix, (caption, fig) in made.items():
        assert "Drawn as 301 × 350 blocks of up to 4 × 2 grid points (of 1201 × 700)" \
            in caption, suffix
        meshes = [c for ax in fig.axes for c in ax.collections if isinstance(c, QuadMesh)
                  and ax.get_label() != "<colorbar>"]
        assert all(m.get_array().size <= 400 * 400 and m.get_rasterized() for m in meshes)
        ax = fig.axes[0]
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    # the words count grid points, not blocks
    assert f"certified at {int(mp.certified.sum())} of {mp.certified.size} grid points" \
        in made["margins"][0]
    assert "Drawn as" not in next(c for s, c, _ in draw(gains_map()) if s == "margins")


@pytest.mark.slow
def test_a_2000_by_2000_map_draws_in_bounded_memory():
    """The schema's largest map: every figure of it, as SVG, with less than 200 MB traced
    beyond the map itself (whose margins alone take 96 MB)."""
    import tracemalloc

    mp = big_map(2000, 2000)
    tracemalloc.start()
    try:
        made = draw(mp)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert {s for s, _, _ in made} == {"p_max", "margins"}
    assert peak < 200e6, peak
