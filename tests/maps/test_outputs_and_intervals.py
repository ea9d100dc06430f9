"""The map's data formats (NPZ without pickles, CSV, a JSON-ready summary) and its specs."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest

from rnpid_verify.design import (
    MapAxis,
    MapSpec,
    feasibility_map,
    map_summary,
    map_to_csv,
    map_to_npz,
)
from rnpid_verify.errors import ConfigError


def test_bad_specs_raise():
    with pytest.raises(ConfigError, match="unknown map parameter"):
        MapAxis("K_d", [1.0, 2.0])
    with pytest.raises(ConfigError, match="positive"):
        MapAxis("K_p", [0.0, 1.0])
    with pytest.raises(ConfigError, match="increase"):
        MapAxis("K_p", [2.0, 1.0])
    with pytest.raises(ConfigError, match="same parameter"):
        MapSpec("x", MapAxis("K_p", [1.0]), MapAxis("K_p", [2.0]))


@pytest.fixture(scope="module")
def small(certified_context):
    spec = MapSpec("small", MapAxis.log("K_p", 5.0, 200.0, 7), MapAxis.log("K_v", 0.5, 50.0, 5))
    return feasibility_map(certified_context, spec, exact_budget=0)


def test_npz_round_trip_without_pickles(small):
    data = np.load(io.BytesIO(map_to_npz(small)), allow_pickle=False)
    np.testing.assert_array_equal(data["x"], small.x)
    np.testing.assert_array_equal(data["certified"], small.certified)
    np.testing.assert_array_equal(data["p_max"], small.p_max)
    labels = {row: lab for row, lab in data["labels"]}
    assert set(labels) == set(small.statuses) and labels["33"] == "(33)"
    meta = json.loads(str(data["meta"]))
    names = {code: name for name, code in meta["status_codes"].items()}
    for row in labels:
        assert data[f"status_{row}"].dtype == np.int8
        decoded = np.vectorize(names.get)(data[f"status_{row}"])
        np.testing.assert_array_equal(decoded, small.statuses[row])
        np.testing.assert_array_equal(data[f"margin_{row}"], small.margins[row])
    rows = data["labels"][:, 0]
    np.testing.assert_array_equal(rows[data["binding"]], small.binding)
    assert meta["x_param"] == "K_p" and meta["design_point"] == [100.0, 30.0]


def test_csv_has_one_row_per_point(small):
    lines = map_to_csv(small).splitlines()
    assert len(lines) == 1 + small.certified.size
    header = lines[0].split(",")
    assert header[:4] == ["K_p", "K_v", "certified", "binding"]
    assert "status 33" in header and "margin 34" in header
    row = lines[1].split(",")
    assert float(row[0]) == pytest.approx(small.x[0]) and row[2] in ("true", "false")


def test_summary_is_json_without_nan(small):
    s = map_summary(small)
    json.dumps(s, allow_nan=False)
    assert s["points"] == 35 and s["certified_points"] == int(small.certified.sum())
    assert s["nearest_design_point"]["values"]["K_p"] == pytest.approx(small.x[5])
    assert sum(s["status_counts"]["33"].values()) == 35
    assert s["p_max"]["defined_points"] == int(np.isfinite(small.p_max).sum())
    assert not math.isnan(s["certified_fraction"])
