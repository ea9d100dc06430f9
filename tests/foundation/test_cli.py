"""The CLI contract of DESIGN.md: exit codes, output files, no tracebacks on bad input."""

from __future__ import annotations

import json
import shutil

import pytest

from rnpid_verify.cli import main
from tests.conftest import EXAMPLES


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert "rnpid-verify" in capsys.readouterr().out


def test_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == 2


def test_bad_config_exits_2_naming_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    text = (EXAMPLES / "paper_case1.toml").read_text().replace("K_v = 30.0", "K_vv = 30.0")
    bad.write_text(text)
    assert main([str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "controller.K_vv: unknown key 'K_vv'; did you mean 'K_v'?" in err
    assert "Traceback" not in err


def test_missing_file_exits_2(tmp_path, capsys):
    assert main([str(tmp_path / "nope.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_malicious_formula_exits_2(tmp_path, capsys):
    bad = tmp_path / "evil.toml"
    text = (EXAMPLES / "paper_case1.toml").read_text().replace(
        '"78.4*sin(q1)"', '"__import__(\'os\').system(\'touch pwned\')"')
    bad.write_text(text)
    assert main([str(bad), "--out", str(tmp_path / "out")]) == 2
    assert "arm.g.0" in capsys.readouterr().err
    assert not (tmp_path / "pwned").exists()


def test_paper_case_writes_certificate_and_bad_input_keeps_it(tmp_path, capsys):
    out = tmp_path / "out"
    cfg = tmp_path / "case.toml"
    shutil.copy(EXAMPLES / "paper_case1.toml", cfg)
    code = main([str(cfg), "--out", str(out), "--quiet", "--no-stability", "--no-sim",
                 "--no-maps", "--no-audit", "--no-report", "--no-design"])
    assert code == 1                                   # Section 4, Case 1 is VIOLATED
    printed = capsys.readouterr().out
    cert_path = out / "certificate.json"
    cert = json.loads(cert_path.read_text())
    assert cert["verdict"] == "VIOLATED"
    checks = {c["id"]: c["status"] for c in cert["model_checks"]}
    assert checks["skew_printed"] == "FAIL" and checks["skew_christoffel"] == "PASS"
    conds = {c["id"]: c for c in cert["conditions"]}
    assert conds["28"]["status"] == "FAILS" and conds["52"]["status"] == "HOLDS"
    assert conds["34"]["ratio"] == 0.0 and conds["34"]["actual"] == 0.0   # no p works
    assert conds["34_damping"]["required"] == pytest.approx(3072, rel=2e-3)   # αη
    assert conds["34_damping"]["actual"] == 30.0                            # λ_min(K_v)
    # the first lines after the verdict are the summary, then an aligned conditions table
    lines = printed.splitlines()
    assert lines[0] == "verdict: VIOLATED"
    assert lines[1].strip() == cert["summary"][0]
    header = next(ln for ln in lines if "required" in ln and "actual" in ln)
    assert header.split() == ["condition", "status", "required", "actual", "ratio", "best",
                              "fix"]
    before = cert_path.read_bytes()
    cfg.write_text(cfg.read_text().replace("alpha = 2.0", "alpha = -2.0"))
    assert main([str(cfg), "--out", str(out), "--quiet"]) == 2
    assert cert_path.read_bytes() == before
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_unreachable_scheduler_exits_2(capsys):
    code = main([str(EXAMPLES / "paper_case1.toml"), "--scheduler", "tcp://127.0.0.1:9"])
    assert code == 2
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler" in err and "Traceback" not in err


def test_help_loads_no_numerical_library():
    """`rnpid-verify --help` answers from the standard library alone (start-up in tens of
    milliseconds, measured in benchmarks/bench_startup.py): NumPy, pydantic, SymPy, CasADi
    and matplotlib load only once a config is to be run, and so do the output folder's
    module and what it needs (hashing, subprocesses, inspect through dataclasses)."""
    import subprocess
    import sys

    script = ("import sys, contextlib, io\n"
              "from rnpid_verify.cli import main\n"
              "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
              "    main(['--help'])\n"
              "heavy = {'numpy', 'pydantic', 'sympy', 'casadi', 'matplotlib', 'flint',\n"
              "         'rnpid_verify.run_folder', 'dataclasses', 'json'}\n"
              "print(sorted(heavy & set(sys.modules)))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, check=True)
    assert done.stdout.strip() == "[]", done.stdout
