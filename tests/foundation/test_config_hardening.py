"""Hostile and careless input: strict number types, physical ranges, messages that name the
key and say what is allowed, files that are not files, TOML that breaks its reader, control
and bidi characters in text. Every case starts from ``examples/certified_two_link.toml``
with one change."""

from __future__ import annotations

import copy
import dataclasses
import html
import math
import os
import re
import subprocess
import sys
import textwrap

import pytest

from rnpid_verify.config import (
    MAX_NESTING,
    load_config,
    parse_config,
    parse_config_text,
    read_config_text,
)
from rnpid_verify.errors import ConfigError
from tests.conftest import EXAMPLES, ROOT, load_example_dict

CERTIFIED = EXAMPLES / "certified_two_link.toml"
# What pydantic says in its own words; none of it may reach the user.
INTERNAL = re.compile(r"Input should|Value error|constrained|\[type=|tuple|pydantic|"
                      r"validation error|For further information")
GAIN_FORMS = (r"a positive number, a list of 2 positive numbers, or a 2x2 symmetric positive "
              r"definite matrix")


def _set(data: dict, key: str, value) -> dict:
    """``data`` with the dotted ``key`` (list entries by index) set to ``value``."""
    *parents, last = key.split(".")
    node = data
    for part in parents:
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    node[int(last) if isinstance(node, list) else last] = value
    return data


def _certified(key: str | None = None, value=None) -> dict:
    data = copy.deepcopy(load_example_dict("certified_two_link.toml"))
    return data if key is None else _set(data, key, value)


# (key changed, value, key named by the error, what the message must say)
CASES = [
    # 1. strict types: no bool or string for a number, no float for a count
    ("controller.K_p", True, "controller.K_p", GAIN_FORMS + r".*got true \(a boolean"),
    ("controller.K_p", "100", "controller.K_p", GAIN_FORMS + r".*got \"100\" \(a string"),
    ("controller.alpha", True, "controller.alpha", r"a number in \(0, 1e6\]; got true"),
    ("arm.masses", [True, 1], "arm.masses", r"a list of 2 numbers in \(0, 1e5\] kg.*entry 0"),
    ("task.q0", ["0.75", "0.2"], "task.q0", r"numbers in \[-100, 100\] rad.*a string"),
    ("controller.s.eps", "0.3", "controller.s.eps", r"a number in \(0, 1e6\]"),
    ("verify.box_budget", 1e9, "verify.box_budget",
     r"an integer in \[1, 10000000\]; got 1000000000.0 \(a float, not an integer\)"),
    ("verify.box_budget", True, "verify.box_budget", r"an integer in .*a boolean"),
    ("verify.multistart", "64", "verify.multistart", r"an integer in \[1, 10000\]"),
    ("simulation.seed", 1.0, "simulation.seed", r"an integer in \[0, 4294967295\]"),
    ("maps.resolution", True, "maps.resolution", r"an integer in \[2, 2000\]"),
    ("simulation.campaign.runs", 2.0, "simulation.campaign.runs", r"an integer in \[0, "),
    ("maps.enabled", "yes", "maps.enabled", r"must be true or false; got \"yes\""),
    ("report.pdf", 0, "report.pdf", r"must be true or false; got 0"),
    # 2. physical ranges
    ("kinematics.lengths", [1e308, 0.4], "kinematics.lengths", r"in \(0, 100\] m"),
    ("estimate.lengths", [0.51, 0.0], "estimate.lengths", r"in \(0, 100\] m.*entry 1"),
    ("arm.masses", [1e308, 0.6], "arm.masses", r"in \(0, 1e5\] kg"),
    ("arm.com", [0.25, 1e308], "arm.com", r"in \[0, 100\] m"),
    ("arm.inertias", [1e308, 0.01], "arm.inertias", r"in \[0, 1e5\] kg m\^2"),
    ("arm.gravity", [0.0, 1e308], "arm.gravity", r"2 numbers in \[-1000, 1000\] m/s\^2"),
    ("controller.K_v", 1e308, "controller.K_v", GAIN_FORMS + r".*at most 1e9"),
    ("controller.K_I", [[1e308, 0.0], [0.0, 1.0]], "controller.K_I", GAIN_FORMS),
    ("controller.alpha", 1e308, "controller.alpha", r"in \(0, 1e6\]"),
    ("controller.s.rho", 1e308, "controller.s.rho", r"in \(0, 1e9\]"),
    ("controller.s.m", 1e308, "controller.s.m", r"in \(0, 1e9\]"),
    ("controller.s.eps", 1e308, "controller.s.eps", r"in \(0, 1e6\]"),
    ("controller.s.eps", math.inf, "controller.s.eps", r"in \(0, 1e6\].*not a finite number"),
    ("controller.s_I.eps", -1.0, "controller.s_I.eps", r"in \(0, 1e6\] or inf"),
    ("controller.tau_max", 0, "controller.tau_max", r"in \(0, 1e7\] N m.*; got 0$"),
    ("controller.tau_max", [40.0, 1e308], "controller.tau_max", r"list of 2 such numbers"),
    ("controller.gravity_estimate.scale", 1e308, "controller.gravity_estimate.scale",
     r"in \[0, 100\]"),
    ("controller.back_calculation_gain", 1e308, "controller.back_calculation_gain",
     r"in \(0, 1e6\] 1/s"),
    ("estimate.p", 1e308, "estimate.p", r"a number in \(0, 1e4\] m, or \"derive\""),
    ("estimate.p", "auto", "estimate.p", r"or \"derive\""),
    ("estimate.orientation_offset_deg", 1e308, "estimate.orientation_offset_deg",
     r"in \[-360, 360\] deg"),
    ("task.x_d", [1e308, 0.69], "task.x_d", r"in \[-1000, 1000\] m"),
    ("task.q0", [1e3, 0.2], "task.q0", r"in \[-100, 100\] rad"),
    ("workspace.q_lower", [-1e308, 0.0], "workspace.q_lower", r"in \[-100, 100\] rad"),
    ("workspace.constraints.0.a", [1e308, -1.0], "workspace.constraints.0.a",
     r"in \[-1e6, 1e6\]"),
    ("workspace.constraints.0.b", 1e308, "workspace.constraints.0.b", r"in \[-1e9, 1e9\]"),
    ("workspace.singularity_margin", 1e308, "workspace.singularity_margin",
     r"in \[0, 1e4\]"),
    ("verify.delta", 1e308, "verify.delta", r"in \(0, 1e7\] N m"),
    ("verify.disturbance_bound", 1e308, "verify.disturbance_bound", r"in \[0, 1e7\] N m"),
    ("verify.relative_tolerance", 2.0, "verify.relative_tolerance", r"in \(0, 1\]"),
    ("simulation.rtol", 1e-20, "simulation.rtol", r"in \[1e-14, 0.1\]"),
    ("simulation.atol", 1.0, "simulation.atol", r"in \[1e-14, 0.1\]"),
    ("simulation.t_final", 1e308, "simulation.t_final", r"in \(0, 1e4\] s"),
    ("simulation.dt_output", 0.0, "simulation.dt_output", r"in \(0, 1e4\] s"),
    ("simulation.noise.sample_rate", 1e308, "simulation.noise.sample_rate",
     r"in \(0, 1e6\] Hz"),
    ("simulation.lugre.sigma0", 1e308, "simulation.lugre.sigma0", r"in \(0, 1e9\] N m/rad"),
    ("simulation.lugre.v_s", 0.0, "simulation.lugre.v_s", r"in \(0, 1000\] rad/s"),
    ("simulation.disturbance.random_std", [1e308, 0.0], "simulation.disturbance.random_std",
     r"in \[0, 1e7\] N m"),
    ("simulation.disturbance.chirp_f1", 1e308, "simulation.disturbance.chirp_f1",
     r"in \(0, 1e4\] Hz"),
    ("simulation.noise.q_std", 1e308, "simulation.noise.q_std", r"in \[0, 100\] rad"),
    ("simulation.campaign.length_error", 5.0, "simulation.campaign.length_error",
     r"in \[0, 1\]"),
    ("maps.K_p_range", [1.0, 1e308], "maps.K_p_range", r"2 numbers in \(0, 1e9\]"),
    # 3. clean messages for shapes, tables and choices
    ("controller.K_p", [[100, 0], [0]], "controller.K_p", GAIN_FORMS + r".*row 1 has 1"),
    ("controller.K_p", [100.0, [1.0]], "controller.K_p", GAIN_FORMS),
    ("controller.K_p", [100.0, 50.0, 20.0], "controller.K_p", GAIN_FORMS + r".*list of 3"),
    ("controller.s", 5, "controller.s", r"must be a table"),
    ("workspace.constraints.0", 5, "workspace.constraints.0", r"must be a table"),
    ("workspace.constraints.0.a", [1.0, "x"], "workspace.constraints.0.a",
     r"numbers in .*entry 1 is \"x\""),
    ("controller.law", "pid", "controller.law", r"must be one of \"rnpid\", .*; got \"pid\""),
    ("simulation.schemes", ["rnpid", "pid"], "simulation.schemes.1", r"must be one of"),
    ("controller.s.rhoo", 10.0, "controller.s.rhoo", r"unknown key 'rhoo'; did you mean 'rho'"),
    ("workspace.constraints.0.bb", 0.3, "workspace.constraints.0.bb", r"did you mean 'b'"),
    # 5. text: a length cap on every free-text field, no control characters
    ("report.title", "x" * 100_000, "report.title",
     r"at most 200 characters.*; got 100000 characters"),
    ("name", "x" * 201, "name", r"at most 200 characters"),
    ("description", "x" * 5001, "description", r"at most 5000 characters"),
    ("name", "a\x00b", "name", r"without control characters.*U\+0000 at position 1"),
    ("description", "red \x1b[31m", "description", r"U\+001B"),
    ("report.title", "C1 \x85", "report.title", r"U\+0085"),
    ("name", 5, "name", r"must be text"),
    ("arm.C_printed", [["0", "x\x00"], ["0", "0"]], "arm.C_printed", r"U\+0000"),
]


@pytest.mark.parametrize(("key", "value", "path", "allowed"), CASES,
                         ids=[f"{c[0]}={str(c[1])[:24]!r}" for c in CASES])
def test_bad_value_names_the_key_and_what_is_allowed(key, value, path, allowed):
    with pytest.raises(ConfigError) as info:
        parse_config(_certified(key, value))
    message = str(info.value)
    assert info.value.path == path, message
    assert message.startswith(f"{path}: "), message
    assert re.search(allowed, message), message
    assert not INTERNAL.search(message), message
    assert len(message) < 400, message          # never the whole config
    assert "Certified two-link arm" not in message


def test_the_tau_max_message_reads_as_documented():
    with pytest.raises(ConfigError) as info:
        parse_config(_certified("controller.tau_max", 1e308))
    assert str(info.value) == ("controller.tau_max: must be a number in (0, 1e7] N m, or a "
                               "list of 2 such numbers (one per joint); got 1e+308")


@pytest.mark.parametrize(("key", "value", "stored"), [
    ("controller.K_p", 100, 100.0),             # a TOML integer where a float belongs
    ("controller.K_p", [[100, 5], [5, 80]], ((100.0, 5.0), (5.0, 80.0))),
    ("controller.tau_max", [40, 1e7], (40.0, 1e7)),
    ("controller.s_I.eps", math.inf, math.inf),  # the unbounded integral
    ("verify.box_budget", 10_000_000, 10_000_000),
    ("estimate.p", "derive", "derive"),
    ("name", "tab\tand\nnewline, \u202e and é", None),  # bidi: stripped in the report only
    ("report.title", "x" * 200, None),
])
def test_edges_that_are_allowed(key, value, stored):
    config = parse_config(_certified(key, value))
    node = config
    for part in key.split("."):
        node = getattr(node, part)
    expected = value if stored is None else stored
    assert node == expected and type(node) is type(expected)


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_every_example_parses_and_survives_a_round_trip(path):
    config = load_config(path)
    assert parse_config(config.model_dump(mode="python")) == config


# 4. reading the file ------------------------------------------------------------------

def test_a_directory_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="it is a directory, not a regular file"):
        read_config_text(tmp_path)


def test_a_link_to_a_device_is_refused_before_reading(tmp_path):
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    with pytest.raises(ConfigError, match="character device, not a regular file"):
        read_config_text(link)


def test_deep_nesting_is_a_config_error():
    text = "a = " + "[" * 1000 + "]" * 1000 + "\n"
    with pytest.raises(ConfigError, match="cfg.toml nests lists or inline tables too deeply"):
        parse_config_text(text, "cfg.toml")


def test_an_integer_beyond_the_conversion_limit_is_a_config_error():
    text = CERTIFIED.read_text().replace("K_I = 10.0", "K_I = " + "9" * 5000)
    with pytest.raises(ConfigError, match="holds an integer too long to read"):
        parse_config_text(text, "cfg.toml")


def test_a_long_integer_is_out_of_range_not_an_overflow():
    text = CERTIFIED.read_text().replace("K_I = 10.0", "K_I = " + "9" * 400)
    with pytest.raises(ConfigError, match=r"^controller.K_I: must be a positive number"):
        parse_config_text(text, "cfg.toml")


def test_nesting_that_the_reader_survives_is_capped_with_its_key():
    deep = 1.0
    for _ in range(40):
        deep = [deep]
    with pytest.raises(ConfigError) as info:
        parse_config(_certified("controller.K_p", deep))
    assert info.value.path.startswith("controller.K_p.0.0")
    assert f"nested more than {MAX_NESTING} levels" in str(info.value)


def test_load_config_and_parse_config_text_agree():
    assert load_config(CERTIFIED) == parse_config_text(CERTIFIED.read_text(), "x.toml")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_a_fifo_swapped_in_after_the_check_does_not_block(tmp_path):
    """The first check sees a regular file; the open must still not wait for a writer."""
    fifo = tmp_path / "swapped.toml"
    os.mkfifo(fifo)
    script = textwrap.dedent(f"""
        import os
        from pathlib import Path
        from rnpid_verify.config import read_config_text
        from rnpid_verify.errors import ConfigError
        regular = os.stat({str(CERTIFIED)!r})
        Path.stat = lambda self, **kw: regular      # the swap happens after this check
        try:
            read_config_text({str(fifo)!r})
        except ConfigError as exc:
            print(exc)
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=20, cwd=ROOT)
    assert "named pipe (FIFO), not a regular file" in done.stdout, done.stderr


# the CLI: exit 2, a message, no traceback, no wait --------------------------------------

def _cli(target, tmp_path):
    return subprocess.run(
        [sys.executable, "-m", "rnpid_verify.cli", str(target), "--out", str(tmp_path / "out"),
         "--no-stability", "--no-sim", "--no-maps", "--no-audit", "--no-design", "--no-report"],
        capture_output=True, text=True, timeout=20, cwd=ROOT)  # the timeout guards a hang


def _written(tmp_path, text: str):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(("make", "says"), [
    pytest.param(lambda tmp: "/dev/zero", "character device", id="dev-zero"),
    pytest.param(lambda tmp: (os.mkfifo(tmp / "fifo.toml"), tmp / "fifo.toml")[1],
                 "named pipe", id="fifo",
                 marks=pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs")),
    pytest.param(lambda tmp: tmp, "directory", id="directory"),
    pytest.param(lambda tmp: _written(tmp, CERTIFIED.read_text().replace(
        "tau_max = 40.0", "tau_max = 1e308")), "controller.tau_max: must be a number in "
        "(0, 1e7] N m", id="tau_max"),
    pytest.param(lambda tmp: _written(tmp, CERTIFIED.read_text().replace(
        "K_p = 100.0", "K_p = [[100, 0], [0]]")), "controller.K_p: must be a positive "
        "number", id="ragged-gain"),
    pytest.param(lambda tmp: _written(tmp, CERTIFIED.read_text().replace(
        'name = "Certified', 'name = "\\u0000Certified')), "name: must be text",
        id="nul-in-name"),
    pytest.param(lambda tmp: _written(tmp, CERTIFIED.read_text() + "\n[extra]\nx = "
                                      + "[" * 1000 + "]" * 1000 + "\n"),
                 "nests lists or inline tables too deeply", id="deep-nesting"),
    pytest.param(lambda tmp: _written(tmp, CERTIFIED.read_text().replace(
        "K_I = 10.0", "K_I = " + "9" * 5000)), "integer too long", id="5000-digits"),
])
def test_cli_refuses_bad_input_with_exit_2(tmp_path, make, says):
    done = _cli(make(tmp_path), tmp_path)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert says in done.stderr
    assert not (tmp_path / "out").exists()      # nothing was started


# 5. the report shows text, never controls ---------------------------------------------

HOSTILE_NAME = "evil\u202eeman\x00 \u2066x\u2069\u200f\u061c\x07\x85"
CLEANED_NAME = "evileman x"
UNSAFE = re.compile("[\u202a-\u202e\u2066-\u2069\u200e\u200f\u061c"
                    "\x00-\x08\x0b-\x1f\x7f-\x9f]")


class _Printed:
    def __str__(self):
        return "a\x00<\u202eb"


def test_the_report_environment_cleans_every_printed_value():
    from rnpid_verify.reports.render_html import environment

    page = environment().from_string(
        "<p>{{ a }}</p><p>{{ b | math }}</p><p>{{ c | key }}</p><p>{{ d }}</p>").render(
        a=HOSTILE_NAME, b="K_p\u202e<b>", c="verify.k_j\x00form", d=_Printed())
    assert not UNSAFE.search(page)
    assert f"<p>{CLEANED_NAME}</p>" in page
    assert "K<sub>p</sub>&lt;b&gt;" in page     # the filters still work, still escape
    assert "k_<wbr>jform" in page
    assert "<p>a&lt;b</p>" in page               # any object, by its str()


@pytest.fixture(scope="module")
def certified_run():
    """The certificate of the certified example alone, with loose tolerances (fast)."""
    from rnpid_verify import pipeline
    from rnpid_verify.config import config_sha256

    config = load_config(CERTIFIED)
    config = config.model_copy(update={"verify": config.verify.model_copy(
        update={"relative_tolerance": 0.5, "box_budget": 100, "multistart": 2})})
    stages = pipeline.Stages(simulate=False, maps=False, audit=False, design=False,
                             stability=False)
    return pipeline.run(config, config_sha256(CERTIFIED.read_text()), stages=stages)


def test_the_report_holds_no_bidi_or_control_character_from_the_config(certified_run):
    from rnpid_verify.reports import ReportBundle, build_report

    run = certified_run
    # the schema refuses NUL in a name; the report must not rely on that
    config = run.config.model_copy(update={"name": HOSTILE_NAME, "description": HOSTILE_NAME})
    text = CERTIFIED.read_text().replace('name = "Certified two-link arm"',
                                         f'name = "{HOSTILE_NAME}"')
    cert = dataclasses.replace(run.certificate, provenance={**run.certificate.provenance,
                                                            "config_name": HOSTILE_NAME})
    bundle = ReportBundle(config=config, config_text=text, certificate=cert,
                          verification=run.verification, model=run.model)
    page = build_report(bundle, pdf=False).html
    found = UNSAFE.search(page)
    assert found is None, f"U+{ord(found.group()):04X} at {page[found.start() - 60:found.end()]}"
    assert f"<bdi>{CLEANED_NAME}</bdi> · Theorem 1" in page   # the subtitle reads in order
    assert f'name = "{CLEANED_NAME}"' in html.unescape(page)  # the config text, cleaned too
