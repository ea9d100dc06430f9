"""Large maps in bounded memory: compact statuses, the grid evaluated in tiles with the same
result as in one piece (the refinement budget of (33) spent once per map), the CSV written
in chunks, and the memory estimate of the maps stage against what a run measures."""

from __future__ import annotations

import ctypes
import dataclasses
import io
import multiprocessing
import os
import resource
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from rnpid_verify.design import MapAxis, MapSpec, feasibility_map, map_to_csv
from rnpid_verify.design.export import iter_map_csv, write_map_csv, write_map_npz
from rnpid_verify.design.map_result import MapResult, StatusCode, decode_statuses
from rnpid_verify.design.maps import (
    BBAnswer,
    default_map_specs,
    default_maps,
    map_memory_bytes,
    map_ranges,
)
from rnpid_verify.scaleout import SerialExecutor

ROOT = Path(__file__).resolve().parents[2]


class MadeUpPhi(SerialExecutor):
    """Runs every task here, except φ(t) of (33): a made-up decreasing value instead of a
    branch and bound, so a test can spend a refinement budget of several runs in no time.
    The tiling tests compare which t two evaluations choose and what follows; the bounds
    need not be true."""

    def __init__(self, workers: int = 2):
        self._workers = workers

    @property
    def workers(self) -> int:
        return self._workers

    def map(self, fn, tasks, *, progress=None):
        out = []
        for config, kind, payload in tasks:
            if kind == "phi":
                t = payload[2]
                out.append(BBAnswer(2.0 - 40.0 * t, 2.5 - 40.0 * t, None))
            else:
                out.append(fn(config, kind, payload))
        return out


def _fresh(ctx, values: dict):
    """The context without the state a map leaves in it (the refinement of (33)), sharing
    the per-value results in ``values``."""
    return dataclasses.replace(ctx, cache={"values": values})


def _phi_points(ctx) -> list[float]:
    (aff,) = [v for k, v in ctx.cache.items() if isinstance(k, tuple) and k[0] == "affine33"]
    return sorted(aff.points)


def assert_same_map(a: MapResult, b: MapResult) -> None:
    assert a.rows == b.rows
    for row in a.rows:
        np.testing.assert_array_equal(a.status_codes[row], b.status_codes[row])
        np.testing.assert_array_equal(a.margins[row], b.margins[row])
    np.testing.assert_array_equal(a.binding_codes, b.binding_codes)
    np.testing.assert_array_equal(a.certified, b.certified)
    if a.p_max is None:
        assert b.p_max is None
    else:
        np.testing.assert_array_equal(a.p_max, b.p_max)
    assert a.notes == b.notes


# --- storage -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small(certified_context):
    spec = MapSpec("small", MapAxis.log("K_p", 5.0, 200.0, 9), MapAxis.log("K_v", 0.5, 50.0, 7))
    return feasibility_map(certified_context, spec, exact_budget=0)


def test_statuses_are_bytes_and_read_as_names(small):
    for row in small.rows:
        codes = small.status_codes[row]
        assert codes.dtype == np.int8 and codes.shape == small.certified.shape
        names = small.statuses[row]
        assert set(np.unique(names)) <= {"HOLDS", "FAILS", "INCONCLUSIVE"}
        np.testing.assert_array_equal(names == "HOLDS", codes == StatusCode.HOLDS)
        np.testing.assert_array_equal(names == "FAILS", codes == StatusCode.FAILS)
    assert small.binding_codes.dtype == np.int8
    np.testing.assert_array_equal(small.binding, np.array(small.rows)[small.binding_codes])
    assert "33" in small.statuses and "nothing" not in small.statuses
    assert list(small.statuses) == list(small.rows)
    # the worst status of several points is their minimum
    assert StatusCode.FAILS < StatusCode.INCONCLUSIVE < StatusCode.HOLDS == 1


def test_a_map_built_from_names_equals_one_built_from_codes(small):
    by_name = MapResult(small.name, small.x_param, small.x, small.y_param, small.y,
                        {r: small.statuses[r].astype(object) for r in small.rows},
                        small.margins, small.binding.astype(object), small.certified)
    by_code = MapResult(small.name, small.x_param, small.x, small.y_param, small.y,
                        small.status_codes, small.margins, small.binding_codes,
                        small.certified)
    for row in small.rows:
        np.testing.assert_array_equal(by_name.status_codes[row], by_code.status_codes[row])
    np.testing.assert_array_equal(by_name.binding_codes, by_code.binding_codes)
    np.testing.assert_array_equal(decode_statuses(np.array([-1, 0, 1])),
                                  ["FAILS", "INCONCLUSIVE", "HOLDS"])


@pytest.mark.parametrize("statuses, binding, match", [
    ({"33": ["HOLDS", "FAILED"]}, ["33", "33"], "unknown status"),
    ({"33": [1, 2]}, ["33", "33"], "status codes"),
    ({"33": ["HOLDS", "FAILS"]}, ["33", "34"], "binding names rows"),
    ({"33": ["HOLDS", "FAILS"]}, [0, 1], "binding codes"),
])
def test_bad_statuses_or_binding_raise(statuses, binding, match):
    with pytest.raises(ValueError, match=match):
        MapResult("m", "K_p", np.array([1.0, 2.0]), None, None, statuses,
                  {"33": np.zeros(2)}, binding, np.zeros(2, bool))


# --- tiles ---------------------------------------------------------------------------------------
def _specs(ctx) -> dict[str, MapSpec]:
    r = map_ranges(ctx)
    return {"gains": MapSpec("gains", MapAxis.log("K_p", *r["K_p"], 24),
                             MapAxis.log("K_v", *r["K_v"], 23)),
            "tuning": default_map_specs(ctx, resolution=17)[1],
            "slice": MapSpec("slice", MapAxis.log("K_v", 0.3, 300.0, 41))}


@pytest.mark.parametrize("name", ["gains", "tuning", "slice"])
def test_tiles_give_the_map_of_one_piece(certified_context, name):
    """Tiles of one grid row (one point for a slice) against the whole grid at once, with a
    refinement budget of (33) spent one run of φ per round: the same statuses, margins,
    binding, p_max and notes, and the same values of t chosen."""
    spec = _specs(certified_context)[name]
    values: dict = {}
    maps, chosen = [], []
    for tile_points in (10**6, 1):
        ctx = _fresh(certified_context, values)
        maps.append(feasibility_map(ctx, spec, executor=MadeUpPhi(workers=1), exact_budget=3,
                                    tile_points=tile_points))
        chosen.append(_phi_points(ctx))
    assert_same_map(*maps)
    assert chosen[0] == chosen[1]
    if name == "gains":  # two rounds, each after a pass over every tile
        assert len(chosen[0]) == 3 and "2 branch-and-bound run(s) of φ" in maps[0].notes


def test_the_refinement_budget_is_per_map_not_per_tile(certified_context):
    """23 tiles of one grid row and a budget of one run: one value of t in all."""
    spec = _specs(certified_context)["gains"]
    ctx = _fresh(certified_context, {})
    mp = feasibility_map(ctx, spec, executor=MadeUpPhi(workers=4), exact_budget=1,
                         tile_points=1)
    assert len(_phi_points(ctx)) == 2 and "1 branch-and-bound run(s) of φ" in mp.notes


def test_tiles_of_any_size_give_the_same_map(certified_context):
    spec = MapSpec("small", MapAxis.log("K_p", 5.0, 200.0, 9), MapAxis.log("K_v", 0.5, 50.0, 7))
    values: dict = {}
    maps = [feasibility_map(_fresh(certified_context, values), spec, exact_budget=0,
                            tile_points=tile_points) for tile_points in (63, 9, 20, 1000)]
    for other in maps[1:]:
        assert_same_map(maps[0], other)
    with pytest.raises(ValueError, match="tile_points"):
        feasibility_map(certified_context, spec, tile_points=0)


# --- export --------------------------------------------------------------------------------------
def test_csv_chunks_join_to_the_whole(small):
    whole = map_to_csv(small)
    pieces = list(iter_map_csv(small, chunk_points=10))
    assert len(pieces) == 1 + small.y.size   # the header, then one grid row of 9 points each
    assert "".join(pieces) == whole
    buf = io.BytesIO()
    write_map_csv(small, buf, chunk_points=25)
    assert buf.getvalue().decode("utf-8") == whole
    assert whole.count("\n") == 1 + small.certified.size


def _synthetic(n: int) -> MapResult:
    x, y = np.geomspace(1.0, 100.0, n), np.geomspace(1.0, 100.0, n)
    X, Y = np.meshgrid(x, y)
    margins = {"33": np.log(Y / 2.0), "34": np.log(X / 5.0)}
    codes = {r: np.sign(m).astype(np.int8) for r, m in margins.items()}
    return MapResult("synthetic", "K_p", x, "K_v", y, codes, margins,
                     (codes["33"] > 0).astype(np.int8), (X > 5.0) & (Y > 2.0),
                     np.where(X > 5.0, np.log(X), np.nan))


def test_the_writers_hold_a_chunk_not_the_map():
    """300 × 300 points: as text the map is about 8 MB and as Python strings well over
    50 MB; written in chunks of 2000 points the writers stay under 4 MB (the NPZ holds the
    map's own arrays)."""
    mp = _synthetic(300)
    text_size = len(map_to_csv(mp))
    assert text_size > 6e6
    sink = open(os.devnull, "wb")
    tracemalloc.start()
    try:
        write_map_csv(mp, sink, chunk_points=2000)
        csv_peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        write_map_npz(mp, sink)
        npz_peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        sink.close()
    assert csv_peak < 4e6, csv_peak
    assert npz_peak < 4e6, npz_peak


# --- the memory estimate -------------------------------------------------------------------------
def test_the_estimate_counts_what_a_map_stores(certified_config, certified_context):
    """The stored arrays of the default maps are part of the estimate; it grows with the
    number of points, and a larger tile costs more."""
    maps = default_maps(certified_context, resolution=30, exact_budget=0)
    stored = sum(sum(a.nbytes for a in (*mp.status_codes.values(), *mp.margins.values(),
                                        mp.binding_codes, mp.certified, mp.p_max))
                 for mp in maps)
    estimate = map_memory_bytes(certified_config, 30)
    assert stored < estimate
    sizes = [map_memory_bytes(certified_config, n) for n in (100, 400, 1000, 2000)]
    # above the fixed allowance it grows with the points: 2000² − 100² is 26.6 times
    # 400² − 100²
    assert sizes == sorted(sizes)
    assert sizes[-1] - sizes[0] > 20 * (sizes[1] - sizes[0])
    # the maps of 2000 × 2000 points fit the budget they were designed for, ~1.5 GB
    assert sizes[-1] < 1.0e9
    assert map_memory_bytes(certified_config, 400, tile_points=250_000) > sizes[1]
    assert map_memory_bytes(certified_config) == sizes[0]  # maps.resolution = 100


def _restart_peak() -> bool:
    """Restart the peak RSS at the present one (Linux), so ru_maxrss measures from here.

    Free heap pages go back to the system first (glibc's malloc_trim): a process that ran
    other tests before would otherwise serve the maps' arrays from pages already resident,
    and its RSS would not grow by what they take."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _peak_in_child(ctx, resolution: int, queue) -> None:
    """In a forked child: the peak RSS increase of the default maps (cheap tests only)."""
    restarted = _restart_peak()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    default_maps(ctx, resolution=resolution, exact_budget=0)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    queue.put((after - before, restarted))


@pytest.mark.skipif(sys.platform != "linux", reason="ru_maxrss in kB and fork: Linux")
def test_a_forked_maps_stage_stays_within_the_estimate(certified_config, certified_context):
    """The default maps at 300 points per axis (the cheap tests of (33); the branch and bound
    is the slow test's) in a child process: its peak RSS increase stays below the
    estimate."""
    mp_ctx = multiprocessing.get_context("fork")
    queue = mp_ctx.Queue()
    child = mp_ctx.Process(target=_peak_in_child, args=(certified_context, 300, queue))
    child.start()
    increase, restarted = queue.get(timeout=120)
    child.join(60)
    assert child.exitcode == 0
    estimate = map_memory_bytes(certified_config, 300)
    assert increase < estimate, (increase, estimate)
    if restarted:  # measured from the fork on: the maps' own arrays at least
        assert increase > 2 * 300**2 * 60, increase


_STAGE = textwrap.dedent("""
    import os, resource, sys, tempfile, tomllib
    from pathlib import Path
    from rnpid_verify.config import parse_config
    from rnpid_verify.design import MapContext
    from rnpid_verify.design.export import write_map_csv, write_map_npz
    from rnpid_verify.design.maps import default_maps
    from rnpid_verify.reports.figure_style import report_rc, svg_bytes
    from rnpid_verify.reports.map_figures import map_figures

    def peak():
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

    cfg = parse_config(tomllib.loads(Path(sys.argv[1]).read_text()))
    ctx = MapContext.build(cfg)
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass
    before = peak()
    maps = default_maps(ctx, resolution=int(sys.argv[2]))
    for mp in maps:  # a real file: a ZIP writer needs to seek (os.devnull tells 0)
        with tempfile.TemporaryFile() as sink:
            write_map_npz(mp, sink)
            write_map_csv(mp, sink)
    with report_rc():
        for mp in maps:
            for _, _, fig in map_figures(mp):
                svg_bytes(fig)
    print(before, peak())
""")


def _run_stage(resolution: int) -> tuple[int, int]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    out = subprocess.run([sys.executable, "-c", _STAGE,
                          str(ROOT / "examples" / "certified_two_link.toml"), str(resolution)],
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=1800,
                         check=True)
    before, after = map(int, out.stdout.split())
    return before, after


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="ru_maxrss in kB: Linux")
def test_the_maps_stage_stays_within_the_estimate(certified_config):
    """A fresh process: the default maps at 400 points per axis with the default refinement
    budget, written as NPZ and CSV and drawn; the peak RSS increase stays below the
    estimate."""
    before, after = _run_stage(400)
    assert after - before < map_memory_bytes(certified_config, 400), (before, after)


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="ru_maxrss in kB: Linux")
def test_two_maps_of_2000_by_2000_points_stay_under_1_5_GB(certified_config):
    """The largest resolution the schema allows: the whole process, model and constants
    included, peaks under 1.5 GB, and the maps stage within its estimate."""
    before, after = _run_stage(2000)
    assert after < 1.5e9, after
    assert after - before < map_memory_bytes(certified_config, 2000), (before, after)
