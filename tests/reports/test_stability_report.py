"""The report's "Closed loop beyond Theorem 1" section, from a closed-loop result built by
hand on the paper example (Case 1): two resting points (the intended equilibrium at q_e,
local stability PROVED with a region of attraction; a rest with drift at the mirror
configuration, INCONCLUSIVE) and a 5 × 5 basin map. The section's table and fractions equal
the record's numbers, page 1 carries :func:`explain.closed_loop_summary` of the certificate's
``closed_loop``, the basin figure is in the HTML and the PDF, the ellipse drawn is the
closed-form projection of the ellipsoid, and without the stage the section says it did not
run. The rendering reuses the session's paper run (tests/reports/conftest.py)."""

from __future__ import annotations

import copy
import dataclasses
import io
import math
import re

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from rnpid_verify import explain
from rnpid_verify.reports import build_report
from rnpid_verify.reports.figure_style import report_rc, svg_bytes
from rnpid_verify.reports.render_html import math_html
from rnpid_verify.reports.stability_figures import (
    basin_caption,
    basin_counts,
    basin_figure,
    ellipse_projection,
    ellipse_slice,
    projection_matrix,
    region_curves,
)
from rnpid_verify.reports.workspace_figure import workspace_data
from rnpid_verify.run_folder import write_stability
from rnpid_verify.stability.basin import BasinOutcome, basin_csv
from rnpid_verify.stability.result import (
    BasinMap,
    ClosedLoopResult,
    LocalStability,
    RegionOfAttraction,
    RestingPoint,
    RestKind,
    StabilityStatus,
)

N = 2                      # joints of the paper's arm
AXES = (0, 1)
ROA_HALF_WIDTH = 0.25      # [rad] the largest semi-axis of the region's projection on q


def _lyapunov_matrix(dim: int, seed: int = 3) -> np.ndarray:
    """P with AᵀP + PA = −I for a stable A (a stand-in for the stage's P)."""
    rng = np.random.default_rng(seed)
    A = -1.2 * np.eye(dim) + 0.35 * rng.standard_normal((dim, dim))
    assert np.linalg.eigvals(A).real.max() < 0
    P = solve_continuous_lyapunov(A.T, -np.eye(dim))
    return 0.5 * (P + P.T)


def _mirror(paper_run) -> tuple[float, ...]:
    eq = paper_run.verification.assumption("unique_equilibrium")
    return tuple(float(v) for v in next(s["q"] for s in eq.data["solutions"]
                                        if s["role"] == "mirror"))


@pytest.fixture(scope="module")
def closed_loop(paper_run) -> ClosedLoopResult:
    config = paper_run.config
    q_e = tuple(float(v) for v in paper_run.verification.equilibrium.center)
    P = _lyapunov_matrix(3 * N)
    S = np.linalg.inv(P)[:N, :N]
    level = ROA_HALF_WIDTH ** 2 / float(np.diag(S).max())
    intended = RestingPoint(
        kind=RestKind.EQUILIBRIUM, q=q_e, w=(0.031, -0.047), s_I=(0.93, -1.41),
        drifting_axes=(), x_error=(0.0, 0.0), x_error_m=0.0, intended=True,
        in_workspace=True, enclosure_radius=2.5e-12,
        local_stability=LocalStability(
            StabilityStatus.PROVED, "q, qd, w", spectral_abscissa=(-0.4137, -0.4121),
            slowest_time_constant_s=2.4175, P=tuple(tuple(float(v) for v in r) for r in P),
            detail="P ≻ 0 and AᵀP + PA ≺ 0 proved for every A in the enclosure."),
        region_of_attraction=RegionOfAttraction(
            StabilityStatus.PROVED, level=level,
            semi_axes={"joint_rad": [math.sqrt(level * S[i, i]) for i in range(N)]},
            contains_q0=False, boxes=5120, method="branch and bound", cap=4 * level,
            refuted_level=6.5 * level, detail="V̇ < 0 proved on the sublevel set."))
    drift = RestingPoint(
        kind=RestKind.RESTING_WITH_DRIFT, q=_mirror(paper_run), w=(None, 0.52),
        s_I=(12.0, 0.81), drifting_axes=(0,), x_error=(0.3071, -0.0412), x_error_m=0.30985,
        intended=False, in_workspace=False, enclosure_radius=7.1e-11,
        local_stability=LocalStability(StabilityStatus.INCONCLUSIVE, "q, qd, w_N",
                                       detail="the eigenvalues could not be isolated"))
    lo = np.asarray(config.workspace.q_lower, float)
    hi = np.asarray(config.workspace.q_upper, float)
    xs, ys = (tuple(float(v) for v in np.linspace(lo[k], hi[k], 5)) for k in AXES)
    NS, FA, OUT = (int(c) for c in (BasinOutcome.NOT_SETTLED, BasinOutcome.FAILED,
                                    BasinOutcome.START_OUTSIDE))
    outcome = ((0, 0, 1, NS, FA), (0, 0, 0, 1, 1), (0, 0, 0, 0, OUT), (0, 1, 0, 0, 0),
               (NS, 0, 0, 0, 0))
    final = tuple(tuple(1e-5 if o == 0 else 0.31 if o == 1 else math.nan for o in row)
                  for row in outcome)
    left = tuple(tuple(o in (1, NS) for o in row) for row in outcome)
    inside = tuple(tuple(0.6 if v else 1.0 for v in row) for row in left)
    basin = BasinMap(axes=AXES, values=(xs, ys), outcome=outcome, final_error=final,
                     left_workspace=left, time_in_workspace=inside, t_final=20.0,
                     tolerance=1e-3, intended=0)
    return ClosedLoopResult(law=config.controller.law,
                            joint_box=((-math.pi,) * N, (math.pi,) * N),
                            equilibria=(intended, drift), equilibria_complete=True,
                            search_boxes=18234, search_detail="every box decided",
                            basin=basin, seconds={"resting": 1.25, "basin": 9.5})


@pytest.fixture(scope="module")
def stability_bundle(bare_bundle, closed_loop):
    """The paper example's bare bundle (no simulations or maps) with the stage's result in
    the bundle and its record in the certificate, as the pipeline puts them."""
    record = closed_loop.to_json()
    record["summary"] = explain.closed_loop_summary(record)
    cert = dataclasses.replace(bare_bundle.certificate, closed_loop=record)
    return dataclasses.replace(bare_bundle, certificate=cert, stability=closed_loop)


@pytest.fixture(scope="module")
def stability_report(stability_bundle):
    return build_report(stability_bundle, pdf=True)


def _section(html: str) -> str:
    return html.split('<section id="closed-loop">', 1)[1].split("</section>", 1)[0]


def _cells(row_html: str) -> list[str]:
    cells = re.findall(r"<td[^>]*>(.*?)</td>", row_html, flags=re.S)
    return [re.sub(r"\s+", " ", re.sub(r"<[^>]+>", "", c)).replace("&nbsp;", " ").strip()
            for c in cells]


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?",
                                         text.replace("−", "-"))]


# --- the table --------------------------------------------------------------------------------
def test_table_values_equal_the_records(stability_report, closed_loop):
    table = _section(stability_report.html).split('id="resting-points-table"', 1)[1]
    table = table.split("</table>", 1)[0]
    rows = [_cells(r) for r in re.findall(r'<tr class="resting-point">(.*?)</tr>', table,
                                          flags=re.S)]
    assert len(rows) == len(closed_loop.equilibria)
    yes_no = {True: "yes", False: "no", None: "—"}
    for k, (row, e) in enumerate(zip(rows, closed_loop.equilibria)):
        index, kind, q, err, in_omega, intended, local, absc, tau, roa, q0 = row
        assert index == f"#{k}"
        assert kind.replace(" ", "_") == e.kind.value
        assert _numbers(q) == pytest.approx(e.q, rel=1e-4, abs=1e-9)
        assert _numbers(err) == pytest.approx([e.x_error_m], rel=1e-3, abs=1e-12)
        assert in_omega == yes_no[e.in_workspace] and intended == yes_no[e.intended]
        loc = e.local_stability
        assert local.split()[-1] == loc.status.value
        if loc.spectral_abscissa is None:
            assert absc == "—" and tau == "—"
        else:
            assert _numbers(absc) == pytest.approx(loc.spectral_abscissa, rel=1e-3)
            assert _numbers(tau) == pytest.approx([loc.slowest_time_constant_s], rel=1e-3)
        r = e.region_of_attraction
        if r is None:
            assert roa == "not attempted" and q0 == "—"
        else:
            status, level = roa.split()[-2:]
            assert status == r.status.value
            assert _numbers(level) == pytest.approx([r.level], rel=1e-3)
            assert q0 == yes_no[r.contains_q0]


def test_basin_fractions_equal_the_record(stability_report, closed_loop):
    section = _section(stability_report.html)
    basin = closed_loop.basin
    table = section.split('id="basin-table"', 1)[1].split("</table>", 1)[0]
    rows = [_cells(r) for r in re.findall(r"<tr><td.*?</tr>", table, flags=re.S)]
    counts = basin_counts(basin)
    assert [int(r[0]) for r in rows] == list(counts)
    assert [int(r[2]) for r in rows] == list(counts.values())
    assert sum(counts.values()) == basin.grid[0] * basin.grid[1] == 25
    flat = [o for row in basin.outcome for o in row]
    assert counts[0] == flat.count(0) and counts[int(BasinOutcome.START_OUTSIDE)] == 1
    simulated = [o for o in flat if o != BasinOutcome.START_OUTSIDE]
    shares = {int(r[0]): r[3] for r in rows}
    assert shares.pop(int(BasinOutcome.START_OUTSIDE)) == "not simulated"
    for code, share in shares.items():
        assert _numbers(share) == pytest.approx([100 * simulated.count(code) / len(simulated)],
                                                rel=1e-2)
    assert basin.fraction_converged == simulated.count(0) / len(simulated)
    assert (f"<strong>{100 * basin.fraction_converged:.3g} %</strong> of the simulated starts "
            f"reach") in section
    assert f"{100 * basin.fraction_left_workspace:.3g} % leave Ω" in section
    assert f'href="{basin.file}"' in section


def test_section_says_it_is_independent_of_theorem_1(stability_report):
    section = _section(stability_report.html)
    assert "independent of Theorem 1 and does not change its verdict" in section
    assert "Proved (ball arithmetic)" in section and "Simulated (evidence, not proof)" in section
    text = re.sub(r"<[^>]+>", " ", section)
    assert not re.search(r"\b[A-Z][A-Za-z]+\([a-z_]+=", text)        # no dataclass repr
    assert "StabilityStatus." not in text and "RestKind." not in text and " …" not in text


# --- page 1 -----------------------------------------------------------------------------------
def test_page_one_line_is_closed_loop_summary(stability_report, stability_bundle):
    sentence = explain.closed_loop_summary(stability_bundle.certificate.closed_loop)
    answer = stability_report.html.split('<section class="answer" id="answer">', 1)[1]
    answer = answer.split("</section>", 1)[0]
    assert str(math_html(sentence)) in answer
    assert str(math_html(sentence)) in _section(stability_report.html)


def _intended(record: dict) -> dict:
    return next(e for e in record["equilibria"] if e["intended"])


def test_summary_agrees_with_the_statuses(closed_loop):
    """The sentence follows the intended point's local status, its region of attraction and
    q(0) in it, the count of other points and completeness; the other points' own statuses
    do not enter."""
    base = closed_loop.to_json()
    assert explain.closed_loop_summary(base).startswith("Closed loop (independent of "
                                                        "Theorem 1): ")

    def variant(change) -> str:
        record = copy.deepcopy(base)
        change(record)
        return explain.closed_loop_summary(record)

    by_status = {}
    for status in StabilityStatus:
        by_status[status] = variant(
            lambda r, s=status: _intended(r)["local_stability"].update(status=s.value))
    assert len(set(by_status.values())) == len(StabilityStatus)
    assert by_status[_intended(base)["local_stability"]["status"]] == \
        explain.closed_loop_summary(base)

    roa = _intended(base)["region_of_attraction"]
    with_q0 = variant(lambda r: _intended(r)["region_of_attraction"].update(contains_q0=True))
    not_proved = variant(lambda r: _intended(r)["region_of_attraction"].update(
        status=StabilityStatus.INCONCLUSIVE.value))
    assert len({explain.closed_loop_summary(base), with_q0, not_proved}) == 3
    assert roa["contains_q0"] is False
    assert not_proved == variant(lambda r: _intended(r).update(region_of_attraction=None))

    others = [e for e in base["equilibria"] if not e["intended"]]
    assert [e["local_stability"]["status"] for e in others] == ["INCONCLUSIVE"]

    def other(status):
        def change(r):
            for e in r["equilibria"]:
                if not e["intended"]:
                    e["local_stability"]["status"] = status.value
        return variant(change)

    # only a proved local stability of another point enters (a competing attractor)
    assert {other(s) for s in StabilityStatus if s is not StabilityStatus.PROVED} == \
        {explain.closed_loop_summary(base)}
    assert other(StabilityStatus.PROVED) != explain.closed_loop_summary(base)
    assert f"; {len(others)} other " in explain.closed_loop_summary(base)
    assert variant(lambda r: r.update(equilibria_complete=False)) != \
        explain.closed_loop_summary(base)
    assert variant(lambda r: r.update(equilibria=[_intended(r)])) != \
        explain.closed_loop_summary(base)
    share = f"{100 * base['basin']['fraction_converged']:.3g} %"
    assert share in explain.closed_loop_summary(base)
    assert share not in variant(lambda r: r.update(basin=None))
    # no equilibrium at x_d (the paper's Case 1): the sentence says so, and gives no share
    # of starts reaching x_d
    lost = variant(lambda r: r.update(equilibria=others))
    assert lost not in {explain.closed_loop_summary(base), *by_status.values()}
    assert share not in lost
    assert variant(lambda r: r.update(equilibria=others, equilibria_complete=False)) != lost


# --- the figure -------------------------------------------------------------------------------
def test_basin_figure_is_in_the_html(stability_report, closed_loop):
    assert "basin.svg" in stability_report.figures
    section = _section(stability_report.html)
    assert 'id="fig-basin"' in section
    assert str(math_html(basin_caption(closed_loop))) in section
    assert stability_report.warnings == () or all(
        "basin" not in w for w in stability_report.warnings)


def test_basin_figure_is_in_the_pdf(stability_report, artifacts):
    pypdf = pytest.importorskip("pypdf")
    if stability_report.pdf is None:
        pytest.skip(stability_report.pdf_message)
    (artifacts / "closed_loop_report.pdf").write_bytes(stability_report.pdf)
    pdf = pypdf.PdfReader(io.BytesIO(stability_report.pdf))
    texts = [re.sub(r"\s+", " ", p.extract_text() or "") for p in pdf.pages]
    start = next(k for k, t in enumerate(texts) if "11 Closed loop beyond Theorem 1" in t)
    end = next(k for k, t in enumerate(texts) if k > start and "Appendix: full texts" in t)
    assert "Closed loop (independent of Theorem 1):" in texts[0]
    # the figure is the one image the section's pages draw (a PNG copy, see reports/build.py
    # _Figures); WeasyPrint shares one resource dictionary, so look at what each page paints
    images = [img for page in pdf.pages[start:end] for img in _painted_images(page)]
    assert len(images) == 1
    assert min(images[0]["/Width"], images[0]["/Height"]) > 300


def _painted_images(page) -> list:
    names = set(re.findall(rb"/([^\s/\[\]()<>]+)\s+Do\b", page.get_contents().get_data()))
    xobjects = page["/Resources"].get("/XObject", {})
    return [x for x in (xobjects[f"/{n.decode()}"].get_object() for n in names
                        if f"/{n.decode()}" in xobjects) if x.get("/Subtype") == "/Image"]


def _random_spd(dim: int, rng) -> np.ndarray:
    B = rng.standard_normal((dim, dim))
    return B @ B.T + 0.2 * np.eye(dim)


@pytest.mark.parametrize("seed, axes", [(0, (0, 1)), (1, (1, 0)), (2, (0, 4))])
def test_ellipse_projection_equals_the_sampled_ellipsoid(seed, axes):
    """Points of the ellipsoid {δᵀPδ ≤ c} projected on two coordinates stay inside the
    closed-form ellipse {dᵀS⁻¹d ≤ c} and reach its boundary in every direction."""
    rng = np.random.default_rng(seed)
    P, c = _random_spd(6, rng), 0.37
    S = projection_matrix(P, axes)
    L = np.linalg.cholesky(P)
    u = rng.standard_normal((6, 200_000))
    u /= np.linalg.norm(u, axis=0)
    delta = math.sqrt(c) * np.linalg.solve(L.T, u)              # δᵀPδ = c exactly
    assert np.einsum("ik,ij,jk->k", delta, P, delta) == pytest.approx(c, rel=1e-9)
    d = delta[list(axes)]
    assert np.einsum("ik,ij,jk->k", d, np.linalg.inv(S), d).max() <= c * (1 + 1e-9)
    for phi in np.linspace(0.0, math.pi, 12, endpoint=False):
        v = np.array([math.cos(phi), math.sin(phi)])
        support = math.sqrt(c * v @ S @ v)
        assert 0.98 * support <= (v @ d).max() <= support * (1 + 1e-9)
    curve = ellipse_projection(P, c, axes, center=(0.0, 0.0))
    assert np.allclose(curve[0], curve[-1])
    quad = np.einsum("ki,ij,kj->k", curve, np.linalg.inv(S), curve)
    assert quad == pytest.approx(c, rel=1e-9)
    # every boundary point is the projection of a point of the ellipsoid's surface
    E = np.zeros((6, 2))
    E[axes[0], 0] = E[axes[1], 1] = 1.0
    lift = np.linalg.solve(P, E) @ np.linalg.solve(S, curve.T)
    assert np.allclose(lift[list(axes)], curve.T)
    assert np.einsum("ik,ij,jk->k", lift, P, lift) == pytest.approx(c, rel=1e-9)
    # and the extent along each axis is √(c·(P⁻¹)_ii), the record's semi-axes
    Pinv = np.linalg.inv(P)
    for k, a in enumerate(axes):
        assert np.abs(curve[:, k]).max() == pytest.approx(math.sqrt(c * Pinv[a, a]),
                                                          rel=1e-3)


def test_ellipse_slice_is_the_section_of_the_ellipsoid():
    rng = np.random.default_rng(5)
    P, c = _random_spd(6, rng), 2.0
    offset = np.array([0.0, 0.0, 0.1, -0.2, 0.3, 0.05])
    curve = ellipse_slice(P, c, (0, 1), (0.0, 0.0), offset)
    assert curve is not None
    points = np.repeat(offset[None, :], len(curve), axis=0)
    points[:, :2] = curve
    assert np.einsum("ki,ij,kj->k", points, P, points) == pytest.approx(c, rel=1e-9)
    assert ellipse_slice(P, 1e-6, (0, 1), (0.0, 0.0), offset) is None    # misses the plane


def test_the_drawn_curves_are_the_closed_forms(stability_bundle, closed_loop):
    point = closed_loop.intended
    roa = point.region_of_attraction
    with report_rc():
        fig = basin_figure(closed_loop, workspace_data(stability_bundle))
        svg_bytes(fig)
    ax = fig.axes[0]
    lines = {line.get_gid(): line for line in ax.lines if line.get_gid()}
    drawn = lines["roa-projection-0"].get_xydata()
    expected = ellipse_projection(point.local_stability.P, roa.level, AXES,
                                  np.asarray(point.q)[list(AXES)])
    assert np.allclose(drawn, expected)
    half = np.abs(drawn - np.asarray(point.q)[list(AXES)]).max(axis=0)
    assert half == pytest.approx(roa.semi_axes["joint_rad"], rel=1e-3)
    # the slice at q̇ = 0, w = 0: the starts (q, 0, 0) on its boundary have V = level
    cut = lines["roa-slice-0"].get_xydata()
    z = np.zeros((len(cut), 3 * N))
    z[:, :N] = cut - np.asarray(point.q)
    z[:, 2 * N:] = -np.asarray(point.w)
    P = np.asarray(point.local_stability.P)
    assert np.einsum("ki,ij,kj->k", z, P, z) == pytest.approx(roa.level, rel=1e-9)
    assert region_curves(closed_loop.equilibria[1], AXES, N) is None   # no region proved
    # the resting points are marked where the records put them
    for k, e in enumerate(closed_loop.equilibria):
        if f"resting-{k}" in lines:
            assert lines[f"resting-{k}"].get_xydata()[0] == pytest.approx(
                np.asarray(e.q)[list(AXES)])
    assert "resting-0" in lines
    assert any(t.get_text().startswith("#0 equilibrium (intended)")
               for t in fig.legends[0].texts)


def test_a_loop_without_an_equilibrium_at_x_d(stability_bundle, closed_loop):
    """The paper's Case 1: x_d cannot be held; the section and the figure say where the
    starts go instead, and no region of attraction is drawn."""
    from rnpid_verify.reports.context import closed_loop_view

    drift = dataclasses.replace(closed_loop.equilibria[1], local_stability=dataclasses.replace(
        closed_loop.equilibria[1].local_stability, status=StabilityStatus.PROVED))
    outcome = tuple(tuple(0 if o in (0, 1) else o for o in row)
                    for row in closed_loop.basin.outcome)
    lost = dataclasses.replace(closed_loop, equilibria=(drift,),
                               basin=dataclasses.replace(closed_loop.basin, outcome=outcome))
    view = closed_loop_view(lost)
    assert view["basin"]["reach"] is None and view["basin"]["intended"] is None
    assert view["summary"] == explain.closed_loop_summary(lost.to_json())
    assert [r["local"]["text"] for r in view["rows"]] == [StabilityStatus.PROVED.value]
    with report_rc():
        fig = basin_figure(lost, workspace_data(stability_bundle))
        svg_bytes(fig)
    gids = {line.get_gid() for line in fig.axes[0].lines}
    assert not any(g and g.startswith("roa-") for g in gids)
    assert "no start comes to rest at x_d" in basin_caption(lost)


# --- the stage absent -------------------------------------------------------------------------
def test_without_the_stage_the_section_says_it_did_not_run(bare_report):
    section = _section(bare_report.html)
    assert "The closed-loop stage did not run" in section and "--no-stability" in section
    assert 'id="closed-loop-line"' not in bare_report.html
    assert "basin.svg" not in bare_report.figures


# --- the run folder ---------------------------------------------------------------------------
def test_run_folder_writes_basin_csv(paper_run, closed_loop, tmp_path):
    result = dataclasses.replace(paper_run, stability=closed_loop)
    written = write_stability(tmp_path, result)
    assert written == [tmp_path / closed_loop.basin.file]
    assert written[0].read_text(encoding="utf-8") == basin_csv(closed_loop.basin)
    assert sorted(p.name for p in tmp_path.iterdir()) == [closed_loop.basin.file]
    assert write_stability(tmp_path / "none", paper_run) == []
    no_basin = dataclasses.replace(closed_loop, basin=None)
    assert write_stability(tmp_path / "none",
                           dataclasses.replace(paper_run, stability=no_basin)) == []
    assert not (tmp_path / "none").exists()


def test_basin_csv_is_written_atomically(paper_run, closed_loop, tmp_path, monkeypatch):
    """A failure while the text is made leaves the earlier file whole and no stray file."""
    from rnpid_verify import run_folder

    result = dataclasses.replace(paper_run, stability=closed_loop)
    write_stability(tmp_path, result)
    before = (tmp_path / closed_loop.basin.file).read_bytes()

    def broken(basin):
        raise RuntimeError("interrupted")

    from rnpid_verify.stability import basin as basin_module

    monkeypatch.setattr(basin_module, "basin_csv", broken)
    with pytest.raises(RuntimeError):
        write_stability(tmp_path, result)
    assert (tmp_path / closed_loop.basin.file).read_bytes() == before

    def half(fh):
        fh.write(b"partial")
        raise OSError("disk full")

    with pytest.raises(OSError):
        run_folder.atomic_write(tmp_path / closed_loop.basin.file, half)
    assert (tmp_path / closed_loop.basin.file).read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [closed_loop.basin.file]


def test_data_files_link_the_basin_csv(stability_bundle, closed_loop):
    from rnpid_verify.reports.context import data_files

    assert closed_loop.basin.file in {path for path, _ in data_files(stability_bundle)}

