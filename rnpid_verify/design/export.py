"""A map's data as open formats: NPZ and CSV bytes/strings and a JSON-ready summary (no
file I/O here; the CLI writes them)."""

from __future__ import annotations

import io
import json
import math

import numpy as np

from ..certificate import Status, jsonable
from .map_result import MapResult

__all__ = ["map_to_npz", "map_to_csv", "map_summary"]

_STATUS_DTYPE = "<U12"

def map_to_npz(result: MapResult) -> bytes:
    """The map as a compressed NPZ (no pickled objects): ``x``, ``y``, ``certified``,
    ``binding``, ``p_max``, ``status_<id>``, ``margin_<id>``, ``labels`` (the equation
    label of each row id), ``meta`` (a JSON string: names, units, design point, notes)."""
    arrays = {"x": np.asarray(result.x, float), "certified": result.certified,
              "binding": np.asarray(result.binding, dtype="<U32")}
    if result.y is not None:
        arrays["y"] = np.asarray(result.y, float)
    if result.p_max is not None:
        arrays["p_max"] = np.asarray(result.p_max, float)
    labels = list(result.statuses)
    for lab in labels:
        arrays[f"status_{lab}"] = np.asarray(result.statuses[lab], dtype=_STATUS_DTYPE)
        arrays[f"margin_{lab}"] = np.asarray(result.margins[lab], float)
    arrays["labels"] = np.array([[lab, result.labels.get(lab, lab)] for lab in labels],
                                dtype="<U64")
    arrays["meta"] = np.array(json.dumps(_meta(result), ensure_ascii=False, allow_nan=False))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def map_to_csv(result: MapResult) -> str:
    """One row per grid point: the axis values, ``certified``, ``binding``, ``p_max`` and the
    status and margin of every condition (empty cells for NaN)."""
    shape = result.certified.shape
    if result.y is None:
        cols = {result.x_param: np.asarray(result.x, float)}
    else:
        X, Y = np.meshgrid(result.x, result.y)
        cols = {result.x_param: X.ravel(), result.y_param: Y.ravel()}
    header = list(cols) + ["certified", "binding"] + (["p_max"] if result.p_max is not None
                                                     else [])
    labels = list(result.statuses)
    for lab in labels:
        header += [f"status {lab}", f"margin {lab}"]  # row ids; meta/NPZ "labels" name them
    flat = {lab: (result.statuses[lab].ravel(), result.margins[lab].ravel()) for lab in labels}
    cert, bind = result.certified.ravel(), result.binding.ravel()
    pm = None if result.p_max is None else result.p_max.ravel()

    def num(v: float) -> str:
        return "" if not math.isfinite(v) else repr(float(v))

    def quote(s: str) -> str:
        return f'"{s}"' if ("," in s or '"' in s) else s

    lines = [",".join(quote(h) for h in header)]
    for i in range(int(np.prod(shape))):
        row = [num(v[i]) for v in cols.values()] + [str(bool(cert[i])).lower(), quote(bind[i])]
        if pm is not None:
            row.append(num(pm[i]))
        for lab in labels:
            row += [flat[lab][0][i], num(flat[lab][1][i])]
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def _meta(result: MapResult) -> dict:
    return jsonable({"name": result.name, "x_param": result.x_param,
                     "y_param": result.y_param, "design_point": list(result.design_point),
                     "config_p": result.config_p, "units": result.units,
                     "rows": list(result.statuses), "labels": result.labels,
                     "notes": result.notes})


def map_summary(result: MapResult) -> dict:
    """A JSON-ready summary: axes, counts of each status per condition, the certified
    fraction, the range of p_max, and the values at the grid point nearest the design
    point."""
    shape = result.certified.shape
    counts = {lab: {s.value: int(np.sum(st == s.value)) for s in Status}
              for lab, st in result.statuses.items()}
    out = _meta(result)
    out.update({
        "x": {"min": float(result.x[0]), "max": float(result.x[-1]), "n": int(len(result.x))},
        "y": None if result.y is None else {"min": float(result.y[0]),
                                            "max": float(result.y[-1]),
                                            "n": int(len(result.y))},
        "points": int(np.prod(shape)), "certified_points": int(result.certified.sum()),
        "certified_fraction": float(result.certified.mean()) if result.certified.size else 0.0,
        "status_counts": counts,
        "binding_counts": {str(k): int(v) for k, v in zip(*np.unique(result.binding,
                                                                    return_counts=True))},
    })
    if result.p_max is not None:
        finite = result.p_max[np.isfinite(result.p_max)]
        out["p_max"] = {"min": float(finite.min()) if finite.size else None,
                        "max": float(finite.max()) if finite.size else None,
                        "defined_points": int(finite.size)}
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
                "binding": str(result.binding[idx]),
                "statuses": {lab: str(st[idx]) for lab, st in result.statuses.items()},
                "p_max": None if result.p_max is None else float(result.p_max[idx])}
    return jsonable(out)
