"""The Python API (README, "Python API"): the README's example runs as written; the bundled
examples' verdicts; a certificate's one-line and notebook views; its JSON round trip; the
stages added one at a time. Results are looked up by their stable ids, never by their text.

The certificates are made with the design stage off (a few seconds each, once per module)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import subprocess
import sys
from html.parser import HTMLParser

import pytest

import rnpid_verify as rv
from rnpid_verify import explain
from rnpid_verify.certificate import ConditionResult, ConstantBound, Fix, Status, Verdict
from tests.conftest import EXAMPLES, ROOT, load_example_dict

CERTIFIED = EXAMPLES / "certified_two_link.toml"
VIOLATED = EXAMPLES / "violated_two_link.toml"
ONLY_VERIFY = {"design": False, "simulate": False, "maps": False, "audit": False,
               "stability": False}


def readme_example() -> str:
    """The first Python block of the README's "Python API" section."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, re.S)[0]


@pytest.fixture(scope="module")
def certified_run():
    """The certified example, given by its path."""
    return rv.run(CERTIFIED, **ONLY_VERIFY)


@pytest.fixture(scope="module")
def violated_run():
    """The violated example, given as a Config."""
    return rv.run(rv.load_config(VIOLATED), **ONLY_VERIFY)


def test_readme_example_runs_as_written(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    code = compile(readme_example(), "README.md (Python API)", "exec")
    exec(code, {"__name__": "readme_example"})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("<Certificate CERTIFIED: ")
    assert lines[2].startswith("HOLDS ")          # condition "34"


def test_the_certified_example_is_certified(certified_run):
    cert = certified_run.certificate
    assert cert.verdict is Verdict.CERTIFIED
    assert all(c.status is Status.HOLDS for c in cert.conditions)
    assert cert.condition("34").ratio > 1


def test_the_violated_example_is_violated(violated_run):
    viol = violated_run.certificate
    assert viol.verdict is Verdict.VIOLATED
    assert viol.condition("34").status is Status.FAILS   # K_p below μ̄
    assert viol.condition("33").status is Status.HOLDS
    assert viol.assumption("unique_equilibrium").status is Status.HOLDS


def test_the_certificate_records_its_configuration_text(certified_run, violated_run):
    # a path: the file's text, hashed as the CLI hashes it
    assert certified_run.config_text == CERTIFIED.read_text(encoding="utf-8")
    # a Config: its validated values as JSON, which read back into the same Config
    config = violated_run.config
    assert rv.Config.from_dict(json.loads(violated_run.config_text)) == config
    for result in (certified_run, violated_run):
        digest = hashlib.sha256(result.config_text.encode("utf-8")).hexdigest()
        assert result.certificate.config_sha256 == digest


def test_repr_counts_the_conditions(certified_run, violated_run):
    for cert in (certified_run.certificate, violated_run.certificate):
        holds = sum(c.status is Status.HOLDS for c in cert.conditions)
        fails = sum(c.status is Status.FAILS for c in cert.conditions)
        assert repr(cert) == (f"<Certificate {cert.verdict.value}: {holds} of "
                              f"{len(cert.conditions)} conditions hold, {fails} fail>")
    assert "1 fail>" in repr(violated_run.certificate)


class _Table(HTMLParser):
    """The header and the rows of texts of the tables in an HTML fragment, and its items."""

    def __init__(self):
        super().__init__()
        self.header, self.rows, self.items, self._cell = [], [], [], None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th", "li"):
            self._cell = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            (self.header if tag == "th" else self.rows[-1]).append(self._cell)
            self._cell = None
        elif tag == "li":
            self.items.append(self._cell)
            self._cell = None


def _parsed(fragment: str) -> _Table:
    table = _Table()
    table.feed(fragment)
    table.rows = [r for r in table.rows if r]
    return table


@pytest.mark.parametrize("which", ["certified_run", "violated_run"])
def test_repr_html_shows_every_condition_by_id(which, request):
    cert = request.getfixturevalue(which).certificate
    fragment = cert._repr_html_()
    table = _parsed(fragment)
    assert table.header == ["id", *explain.CONDITIONS_HEADER]
    assert [row[0] for row in table.rows] == [c.id for c in cert.conditions]
    for row, cells in zip(table.rows, explain.conditions_cells(cert.conditions)):
        assert tuple(row[1:]) == cells                   # the CLI's cells, unchanged
    by_id = {row[0]: row for row in table.rows}
    for c in cert.conditions:
        assert by_id[c.id][2] == c.status.value
    assert table.items == list(cert.summary)
    assert f"<strong>{cert.verdict.value}</strong>" in fragment


def test_repr_html_escapes_every_text(certified_run):
    cert = certified_run.certificate
    hostile = "<script>alert('x')</script> & \"q\""
    c = dataclasses.replace(cert.conditions[0], equation=hostile, id="<b>id</b>")
    fragment = dataclasses.replace(cert, summary=(hostile,), verdict_reason=hostile,
                                   conditions=[c])._repr_html_()
    assert "<script>" not in fragment and "<b>" not in fragment
    assert "&lt;script&gt;" in fragment and "&lt;b&gt;id&lt;/b&gt;" in fragment
    table = _parsed(fragment)
    assert table.rows[0][:2] == ["<b>id</b>", hostile] and table.items == [hostile]


@pytest.mark.parametrize("which", ["certified_run", "violated_run"])
def test_json_round_trip(which, request):
    cert = request.getfixturevalue(which).certificate
    assert rv.Certificate.from_json(cert.to_json()).to_json() == cert.to_json()
    again = rv.Certificate.from_json(cert.to_json_text())
    assert again.to_json_text() == cert.to_json_text()
    assert rv.Certificate.from_json(again.to_json()) == again       # a fixed point
    assert again.verdict is cert.verdict
    for c in again.conditions:
        assert isinstance(c, ConditionResult) and isinstance(c.status, Status)
        assert isinstance(c.fixes, tuple) and all(isinstance(f, Fix) for f in c.fixes)
    assert all(isinstance(k, ConstantBound) for k in again.constants.values())
    assert isinstance(again.summary, tuple) and again.summary == cert.summary
    assert again.condition("34").ratio == cert.condition("34").ratio


def test_from_json_reads_what_the_cli_writes(certified_run, tmp_path):
    path = tmp_path / "certificate.json"
    path.write_text(certified_run.certificate.to_json_text(), encoding="utf-8")
    assert rv.Certificate.from_json(path.read_bytes()).to_json() == \
        certified_run.certificate.to_json()


def _with(data: dict, path: tuple, value) -> dict:
    data = json.loads(json.dumps(data))
    *parents, last = path
    target = data
    for key in parents:
        target = target[key]
    if value is KeyError:
        del target[last]
    else:
        target[last] = value
    return data


@pytest.mark.parametrize("path, value, message", [
    (("conditions", 1, "status"), "MAYBE",
     r"^conditions\.1\.status: must be one of HOLDS, FAILS, INCONCLUSIVE; got 'MAYBE'$"),
    (("verdict",), KeyError, r"^verdict: Certificate needs this field$"),
    (("colour",), "red", r"^colour: Certificate has no field 'colour'$"),
    (("conditions", 0, "ratio"), "1.5", r"^conditions\.0\.ratio: must be a number; got a "
                                        r"string$"),
    (("conditions", 0, "fixes"), {}, r"^conditions\.0\.fixes: must be a list; got an object$"),
    (("constants", "mu_bar", "rigorous"), 1, r"^constants\.mu_bar\.rigorous: must be true or "
                                             r"false; got a number$"),
    (("summary", 0), None, r"^summary\.0: must be a string; got null$"),
])
def test_from_json_names_the_field_that_does_not_fit(certified_run, path, value, message):
    data = _with(certified_run.certificate.to_json(), path, value)
    with pytest.raises(rv.CertificateError, match=message):
        rv.Certificate.from_json(data)


def test_from_json_refuses_text_that_is_not_json():
    with pytest.raises(rv.CertificateError, match="not JSON"):
        rv.Certificate.from_json("{verdict: CERTIFIED")
    with pytest.raises(rv.CertificateError, match="must be an object"):
        rv.Certificate.from_json("[1, 2]")


def test_config_from_dict_is_parse_config():
    data = load_example_dict("certified_two_link.toml")
    assert rv.Config.from_dict(data) == rv.load_config(CERTIFIED)
    data["controller"]["K_vv"] = 1.0
    with pytest.raises(rv.ConfigError, match=r"^controller\.K_vv: unknown key 'K_vv'; did you "
                                             r"mean 'K_v'\?$"):
        rv.Config.from_dict(data)
    with pytest.raises(rv.ConfigError, match="table of sections"):
        rv.Config.from_dict(["not", "a", "table"])


def test_run_refuses_what_is_not_a_configuration():
    with pytest.raises(TypeError, match="Config or the path"):
        rv.run(42)
    with pytest.raises(TypeError, match="config_text goes with a Config"):
        rv.run(CERTIFIED, config_text="name = 'x'")
    with pytest.raises(rv.ConfigError, match="cannot read"):
        rv.certify(EXAMPLES / "no_such_file.toml")


def test_a_stage_added_later_returns_a_new_result(certified_run):
    audited = rv.with_audit(certified_run)
    assert certified_run.audit is None and certified_run.certificate.audit is None
    assert audited.audit is not None and audited.certificate.audit is not None
    assert audited.certificate.audit["counterexamples"] == []
    assert audited.certificate.verdict is Verdict.CERTIFIED
    assert set(audited.certificate.provenance["timings_s"]) >= {"derive", "verify", "audit"}
    assert audited.certificate.conditions == certified_run.certificate.conditions


def test_report_renders_a_result_without_writing(certified_run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    files = rv.report(certified_run, pdf=False)
    assert files.pdf is None and "CERTIFIED" in files.html
    assert certified_run.config.name in files.html
    assert list(tmp_path.iterdir()) == []


def test_package_import_loads_no_numerical_library():
    """``import rnpid_verify`` stays light; the API loads on first use of one of its names."""
    script = ("import sys\n"
              "import rnpid_verify as rv\n"
              "heavy = {'numpy', 'pydantic', 'sympy', 'casadi', 'matplotlib', 'flint'}\n"
              "print(sorted(heavy & set(sys.modules)))\n"
              "missing = [n for n in rv.__all__ if getattr(rv, n, None) is None]\n"
              "print(missing, set(rv.__all__) <= set(dir(rv)), 'numpy' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, check=True, cwd=ROOT)
    assert done.stdout.splitlines() == ["[]", "[] True True"], done.stdout + done.stderr


@pytest.mark.slow
def test_stages_added_one_by_one_make_the_whole_run(certified_run):
    """with_simulations then with_audit give the certificate of one run with both stages
    (timings apart: the stages' ``timings_s`` and the ``seconds`` of each search)."""
    staged = rv.with_audit(rv.with_simulations(certified_run))
    whole = rv.run(CERTIFIED, design=False, maps=False, stability=False)

    def untimed(value):
        if isinstance(value, dict):
            return {k: untimed(v) for k, v in value.items() if k not in ("seconds", "timings_s")}
        return [untimed(v) for v in value] if isinstance(value, list) else value

    assert [r.scheme for r in staged.simulations] == [r.scheme for r in whole.simulations]
    assert untimed(staged.certificate.to_json()) == untimed(whole.certificate.to_json())


def test_the_audit_computed_alongside_the_stages_is_the_audit_in_its_place(certified_run):
    """run() computes the audit in a forked child from the stability stage on; what it
    collects is the audit with_audit() computes in this process, verdict included."""
    alongside = rv.run(CERTIFIED, **(ONLY_VERIFY | {"audit": True, "simulate": True}))
    in_place = rv.with_audit(certified_run)
    a, b = alongside.audit.to_json(), in_place.audit.to_json()
    assert a.pop("seconds").keys() == b.pop("seconds").keys()
    assert a == b and a["findings"]
    assert alongside.certificate.verdict == in_place.certificate.verdict
