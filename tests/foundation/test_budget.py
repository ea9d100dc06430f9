"""Requests that would run away are refused before any work: the estimate of each stage
(:mod:`rnpid_verify.budget`) names the key, the estimate and what would fit, and a CLI run
under a hard address-space limit exits 2 with that message instead of growing until an
allocation fails. Every case is ``examples/certified_two_link.toml`` with one change."""

from __future__ import annotations

import copy
import math
import re
import resource
import subprocess
import sys

import pytest

from rnpid_verify.budget import (
    BASE_BYTES,
    DEFAULT_MAX_BYTES,
    DEFAULT_MAX_SECONDS,
    check,
    estimate,
    parse_duration,
    parse_size,
)
from rnpid_verify.config import parse_config
from rnpid_verify.errors import ConfigError
from tests.conftest import EXAMPLES, ROOT, load_example_dict

CERTIFIED = EXAMPLES / "certified_two_link.toml"
GiB = 1024**3


def _config(changes: dict):
    data = copy.deepcopy(load_example_dict("certified_two_link.toml"))
    for section, values in changes.items():
        node = data
        for part in section.split("."):
            node = node.setdefault(part, {})
        node.update(values)
    return parse_config(data)


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.stem)
def test_every_example_fits_the_default_caps(path):
    from rnpid_verify.config import load_config

    costs = check(load_config(path))
    assert sum(c.bytes for c in costs) + BASE_BYTES < DEFAULT_MAX_BYTES
    assert max(c.seconds for c in costs) < DEFAULT_MAX_SECONDS


# (changed section, values, the key the refusal must name, caps [bytes], how to apply the
# "allowed" value to the key)
REFUSED = [
    pytest.param("simulation", {"dt_output": 1e-7}, "simulation.dt_output", DEFAULT_MAX_BYTES,
                 id="dt_output"),
    pytest.param("simulation", {"t_final": 1e4}, "simulation.t_final", DEFAULT_MAX_BYTES,
                 id="t_final"),
    pytest.param("simulation.disturbance", {"sample_rate": 1e6},
                 "simulation.disturbance.sample_rate", DEFAULT_MAX_BYTES, id="disturbance-rate"),
    pytest.param("simulation.noise", {"sample_rate": 1e6}, "simulation.noise.sample_rate",
                 DEFAULT_MAX_BYTES, id="noise-rate"),
    pytest.param("simulation.campaign", {"runs": 100_000}, "simulation.campaign.runs",
                 DEFAULT_MAX_BYTES, id="campaign"),
    pytest.param("verify", {"box_budget": 10_000_000}, "verify.box_budget", DEFAULT_MAX_BYTES,
                 id="box_budget"),
    pytest.param("verify", {"multistart": 10_000}, "verify.multistart", 800e6,
                 id="multistart-under-800MB"),
    pytest.param("maps", {"resolution": 2000}, "maps.resolution", 1 * GiB,
                 id="maps-under-1GiB"),
]


def _allowed(message: str) -> float:
    m = re.search(r"allowed: at (?:most|least) ([\d,.e+-]+)", message)
    assert m, message
    return float(m.group(1).replace(",", ""))


@pytest.mark.parametrize("section, values, key, max_bytes", REFUSED)
def test_a_runaway_request_is_refused_naming_the_key(section, values, key, max_bytes):
    config = _config({section: values})
    with pytest.raises(ConfigError) as info:
        check(config, max_bytes=max_bytes)
    assert info.value.path == key
    message = str(info.value)
    assert re.search(r"would (bring the run to about [\d.]+ [KMGT]iB of memory|take about [\d.]+ "
                     r"(s|min|h|years))", message)
    assert "--max-memory" in message or "--max-time" in message
    # what the message allows does fit
    allowed = _allowed(message)
    name = key.rsplit(".", 1)[1]
    fitted = {name: allowed if name in ("dt_output", "t_final", "sample_rate")
              else int(allowed)}
    section = key.rsplit(".", 1)[0]
    check(_config({section: values | fitted}), max_bytes=max_bytes)
    assert (allowed > getattr(config.simulation, name) if name == "dt_output"
            else allowed < values.get(name, math.inf))


def test_the_largest_legal_map_fits_the_default_cap():
    """maps.resolution = 2000 is legal and is served (by tiles) within 2 GiB."""
    costs = check(_config({"maps": {"resolution": 2000}}))
    maps = next(c for c in costs if c.key == "maps.resolution")
    assert 0 < maps.bytes < 1.5e9


def test_a_request_that_no_value_of_its_key_can_save_says_so():
    """At t_final = 10⁴ s the disturbance and noise signals alone exceed 2 GiB, so no
    dt_output fits: the message says so instead of allowing a value that fails."""
    with pytest.raises(ConfigError, match=r"allowed: no value of simulation.dt_output alone"):
        check(_config({"simulation": {"t_final": 1e4, "dt_output": 1e-6}}))


def test_skipped_stages_cost_nothing():
    from rnpid_verify.pipeline import Stages

    config = _config({"simulation": {"dt_output": 1e-7}, "maps": {"resolution": 2000}})
    costs = estimate(config, Stages(simulate=False, maps=False, stability=False))
    assert {c.stage for c in costs} == {"verify"}
    check(config, Stages(simulate=False, maps=False, stability=False))
    assert {c.stage for c in estimate(config, Stages(simulate=False, maps=False))} == {
        "verify", "stability"}


def test_the_stability_estimate_grows_with_its_budget_and_basin():
    small = _config({"stability": {"box_budget": 1000, "basin_resolution": 5}})
    large = _config({"stability": {"box_budget": 100000, "basin_resolution": 50}})

    def cost(config, key):
        return next(c for c in estimate(config) if c.key == key)

    for key in ("stability.box_budget", "stability.basin_resolution"):
        assert cost(large, key).seconds > 10 * cost(small, key).seconds
    with pytest.raises(ConfigError, match=r"stability\.box_budget") as info:
        check(_config({"stability": {"box_budget": 10_000_000}}))
    assert "allowed: at most" in str(info.value)


def test_the_estimate_grows_with_what_drives_it():
    small, large = (_config({"simulation": {"t_final": t}}) for t in (20.0, 200.0))

    def sim_bytes(config):
        return next(c.bytes for c in estimate(config) if c.stage == "simulate")

    assert sim_bytes(large) == pytest.approx(10 * sim_bytes(small), rel=1e-3)


@pytest.mark.parametrize("text, value", [
    ("2G", 2 * GiB), ("512M", 512 * 1024**2), ("1.5GB", 1.5 * GiB), ("3000000", 3e6),
    ("64k", 64 * 1024), ("2GiB", 2 * GiB)])
def test_sizes(text, value):
    assert parse_size(text) == value


@pytest.mark.parametrize("text, value", [
    ("600", 600.0), ("90s", 90.0), ("30m", 1800.0), ("30min", 1800.0), ("2h", 7200.0)])
def test_durations(text, value):
    assert parse_duration(text) == value


@pytest.mark.parametrize("bad", ["", "lots", "-1G", "2X", "1e9"])
def test_bad_sizes_and_durations(bad):
    with pytest.raises(ValueError):
        parse_size(bad)
    with pytest.raises(ValueError):
        parse_duration(bad + "y")


# the CLI under a hard memory limit ----------------------------------------------------

# The interpreter with NumPy and pydantic maps well under 1 GiB of address space before the
# check; a run that started to allocate for the request would hit the limit and fail with
# a MemoryError (exit 3 and a traceback), not exit 2.
ADDRESS_SPACE = 3 * GiB


def _limited():
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


CLI_CASES = [
    pytest.param("[simulation]\ndt_output = 1e-6\n", [],
                 "simulation.dt_output", id="samples"),
    pytest.param("[simulation.disturbance]\nsample_rate = 1e6\n", [],
                 "simulation.disturbance.sample_rate", id="disturbance-rate"),
    pytest.param("[simulation.campaign]\nruns = 100000\n", [], "simulation.campaign.runs",
                 id="campaign"),
    pytest.param("[verify]\nbox_budget = 10000000\n", [], "verify.box_budget", id="boxes"),
    pytest.param("[maps]\nresolution = 2000\n", ["--max-memory", "1G"], "maps.resolution",
                 id="maps"),
    pytest.param("[simulation.campaign]\nruns = 1000\n", ["--max-time", "30m"],
                 "simulation.campaign.runs", id="time-cap"),
]


@pytest.mark.parametrize("extra, options, key", CLI_CASES)
def test_the_cli_refuses_before_any_work(tmp_path, extra, options, key):
    config = tmp_path / "c.toml"
    config.write_text(CERTIFIED.read_text(encoding="utf-8") + "\n" + extra, encoding="utf-8")
    done = subprocess.run(
        [sys.executable, "-m", "rnpid_verify.cli", str(config), "--out", str(tmp_path / "out"),
         "--quiet", *options],
        capture_output=True, text=True, cwd=ROOT, preexec_fn=_limited,
        timeout=120)  # guards a hang, not a speed
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert f"bad configuration: {key}:" in done.stderr
    assert re.search(r"allowed: at (most|least) \d", done.stderr)
    assert not (tmp_path / "out").exists()


def test_a_bad_cap_is_a_usage_error(tmp_path):
    done = subprocess.run([sys.executable, "-m", "rnpid_verify.cli", str(CERTIFIED),
                           "--out", str(tmp_path / "out"), "--max-memory", "lots"],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 2
    assert "--max-memory" in done.stderr and "Traceback" not in done.stderr
