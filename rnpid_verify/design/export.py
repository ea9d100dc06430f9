"""A map's data as open formats: NPZ and CSV (written to a file object the caller opened, or
returned whole for a small map) and a JSON-ready summary.

A 2000 × 2000 map is 4 million points: the writers never hold the map as text. The NPZ
keeps the map's own compact arrays (int8 status codes and binding indices, float margins),
and the CSV is produced a block of grid rows at a time.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Iterator
from typing import BinaryIO

import numpy as np

from ..certificate import jsonable
from .map_result import MapResult, StatusCode

__all__ = ["map_to_npz", "write_map_npz", "map_to_csv", "iter_map_csv", "write_map_csv",
           "map_summary", "CSV_CHUNK_POINTS"]

# Grid points per CSV chunk: its cells as Python strings take about 20 MB (measured 54 MB
# for 50 000 points of six rows), so the writer's memory stays flat while the per-chunk
# overhead is negligible.
CSV_CHUNK_POINTS = 20_000
# CSV cells of the status codes, by code + 1.
_STATUS_CELLS = np.array([c.name for c in sorted(StatusCode)], dtype=object)
_BOOL_CELLS = np.array(["false", "true"], dtype=object)


def write_map_npz(result: MapResult, fh: BinaryIO) -> None:
    """Write the map as a compressed NPZ (no pickled objects) to the binary file ``fh``.

    Arrays: ``x``, ``y``, ``certified``, ``p_max``, ``status_<id>`` (int8: −1 FAILS,
    0 INCONCLUSIVE, 1 HOLDS), ``margin_<id>``, ``binding`` (int8 index into the row ids,
    ``labels[:, 0]``), ``labels`` (row id and equation label per row), ``meta`` (a JSON
    string: names, units, design point, notes, the status codes)."""
    rows = list(result.rows)
    arrays = {"x": np.asarray(result.x, float), "certified": result.certified,
              "binding": result.binding_codes}
    if result.y is not None:
        arrays["y"] = np.asarray(result.y, float)
    if result.p_max is not None:
        arrays["p_max"] = np.asarray(result.p_max, float)
    for row in rows:
        arrays[f"status_{row}"] = result.status_codes[row]
        arrays[f"margin_{row}"] = np.asarray(result.margins[row], float)
    arrays["labels"] = np.array([[row, result.labels.get(row, row)] for row in rows],
                                dtype="<U64")
    arrays["meta"] = np.array(json.dumps(_meta(result), ensure_ascii=False, allow_nan=False))
    np.savez_compressed(fh, **arrays)


def map_to_npz(result: MapResult) -> bytes:
    """The NPZ of :func:`write_map_npz` as bytes (for small maps)."""
    buf = io.BytesIO()
    write_map_npz(result, buf)
    return buf.getvalue()


def _quote(s: str) -> str:
    return f'"{s}"' if ("," in s or '"' in s) else s


def _number_cells(values: np.ndarray) -> list[str]:
    """Shortest round-trip form of each float (``repr``), empty for NaN and ±inf."""
    cells = list(map(repr, np.asarray(values, float).tolist()))
    for i in np.flatnonzero(~np.isfinite(values)).tolist():
        cells[i] = ""
    return cells


def iter_map_csv(result: MapResult, chunk_points: int = CSV_CHUNK_POINTS) -> Iterator[str]:
    """The CSV of the map in pieces: the header line, then blocks of about ``chunk_points``
    grid points, one line per point (the axis values, ``certified``, ``binding``,
    ``p_max`` and the status and margin of every row; empty cells for NaN). The pieces
    joined are :func:`map_to_csv`."""
    rows = list(result.rows)
    two_d = result.y is not None
    header = [result.x_param] + ([result.y_param] if two_d else []) + ["certified",
                                                                      "binding"]
    if result.p_max is not None:
        header.append("p_max")
    for row in rows:
        header += [f"status {row}", f"margin {row}"]  # row ids; meta/NPZ "labels" name them
    yield ",".join(_quote(h) for h in header) + "\n"
    binding_cells = np.array([_quote(row) for row in rows], dtype=object)
    x = np.asarray(result.x, float)
    shape = result.certified.shape
    # blocks of whole grid rows (of points for a slice): slicing never copies the whole map
    per_line = shape[1] if two_d else 1
    step = max(1, int(chunk_points) // per_line)
    for start in range(0, shape[0], step):
        block = slice(start, start + step)
        if two_d:
            ys = np.asarray(result.y, float)[block]
            cols = [_number_cells(np.tile(x, len(ys))), _number_cells(np.repeat(ys, len(x)))]
        else:
            cols = [_number_cells(x[block])]
        cols.append(_BOOL_CELLS[result.certified[block].ravel().astype(np.intp)].tolist())
        cols.append(binding_cells[result.binding_codes[block].ravel().astype(np.intp)]
                    .tolist())
        if result.p_max is not None:
            cols.append(_number_cells(np.asarray(result.p_max[block], float).ravel()))
        for row in rows:
            codes = result.status_codes[row][block].ravel().astype(np.intp)
            cols.append(_STATUS_CELLS[codes + 1].tolist())
            cols.append(_number_cells(np.asarray(result.margins[row][block], float).ravel()))
        yield "\n".join(map(",".join, zip(*cols))) + "\n"


def write_map_csv(result: MapResult, fh: BinaryIO, chunk_points: int = CSV_CHUNK_POINTS
                  ) -> None:
    """Write the CSV of :func:`iter_map_csv` to the binary file ``fh`` (UTF-8), a chunk at a
    time."""
    for piece in iter_map_csv(result, chunk_points):
        fh.write(piece.encode("utf-8"))


def map_to_csv(result: MapResult) -> str:
    """The CSV of :func:`iter_map_csv` as one string (for small maps)."""
    return "".join(iter_map_csv(result))


def _meta(result: MapResult) -> dict:
    return jsonable({"name": result.name, "x_param": result.x_param,
                     "y_param": result.y_param, "design_point": list(result.design_point),
                     "config_p": result.config_p, "units": result.units,
                     "rows": list(result.rows), "labels": result.labels,
                     "notes": result.notes,
                     "status_codes": {c.name: int(c) for c in StatusCode}})


def _finite_range(a: np.ndarray) -> tuple[float | None, float | None, int]:
    """(min, max, count) of the finite entries of ``a``, without copying it."""
    ok = np.isfinite(a)
    n = int(np.count_nonzero(ok))
    if n == 0:
        return None, None, 0
    return (float(np.min(a, where=ok, initial=np.inf)),
            float(np.max(a, where=ok, initial=-np.inf)), n)


def map_summary(result: MapResult) -> dict:
    """A JSON-ready summary: axes, counts of each status per condition, the certified
    fraction, the range of p_max, and the values at the grid point nearest the design
    point."""
    shape = result.certified.shape
    rows = result.rows
    counts = {row: {c.name: int(np.count_nonzero(codes == c))
                    for c in (StatusCode.HOLDS, StatusCode.FAILS, StatusCode.INCONCLUSIVE)}
              for row, codes in result.status_codes.items()}
    binding = {rows[k]: int(np.count_nonzero(result.binding_codes == k))
               for k in range(len(rows))}
    out = _meta(result)
    out.update({
        "x": {"min": float(result.x[0]), "max": float(result.x[-1]), "n": int(len(result.x))},
        "y": None if result.y is None else {"min": float(result.y[0]),
                                            "max": float(result.y[-1]),
                                            "n": int(len(result.y))},
        "points": int(np.prod(shape)), "certified_points": int(result.certified.sum()),
        "certified_fraction": float(result.certified.mean()) if result.certified.size else 0.0,
        "status_counts": counts,
        "binding_counts": {row: n for row, n in sorted(binding.items()) if n},
    })
    if result.p_max is not None:
        lo, hi, defined = _finite_range(result.p_max)
        out["p_max"] = {"min": lo, "max": hi, "defined_points": defined}
    dx, dy = result.design_point
    if dx is not None and math.isfinite(dx):
        ix = int(np.argmin(np.abs(np.log(result.x) - math.log(dx)))) if dx > 0 else 0
        idx: tuple = (ix,)
        near = {result.x_param: float(result.x[ix])}
        if result.y is not None and dy is not None and math.isfinite(dy) and dy > 0:
            iy = int(np.argmin(np.abs(np.log(result.y) - math.log(dy))))
            idx = (iy, ix)
            near[result.y_param] = float(result.y[iy])
        if len(idx) == len(shape):
            out["nearest_design_point"] = {
                "values": near, "certified": bool(result.certified[idx]),
                "binding": rows[int(result.binding_codes[idx])],
                "statuses": {row: StatusCode(int(codes[idx])).name
                             for row, codes in result.status_codes.items()},
                "p_max": None if result.p_max is None else float(result.p_max[idx])}
    return jsonable(out)
