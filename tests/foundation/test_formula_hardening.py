"""Formulas and models that are bad input: refused with the key that caused them, never a
hang, a traceback or exit code 3.

Every case changes one key of the ``matrices`` form of ``examples/certified_two_link.toml``
(M and g below are the ones its planar link parameters give).
"""

from __future__ import annotations

import copy
import json
import signal
import subprocess
import sys
import textwrap
import threading
import time

import pytest
import sympy as sp

from rnpid_verify.cli import main
from rnpid_verify.config import parse_config
from rnpid_verify.derivations import deadline
from rnpid_verify.derivations.deadline import simplification_deadline
from rnpid_verify.derivations.model import build_model
from rnpid_verify.errors import ConfigError, ExpressionError
from rnpid_verify.expressions import MAX_EXPANDED_TERMS, expanded_terms, parse_expression
from tests.conftest import ROOT, load_example_dict

M_ROWS = [["0.2325", "0.06*cos(q1 - q2)"], ["0.06*cos(q1 - q2)", "0.034"]]
G_ENTRIES = ["5.39*sin(q1)", "1.176*sin(q2)"]
JHAT_ROWS = [["0.51*cos(q1)", "0.39*cos(q2)"], ["-0.51*sin(q1)", "-0.39*sin(q2)"]]


def _tower(base: str, exponent: int, levels: int) -> str:
    """((base**e)**e)**e...: every exponent within the limit, the constant doubly
    exponential in the number of levels."""
    text = base
    for _ in range(levels):
        text = f"({text})**{exponent}"
    return text


PRODUCT_OF_SUMS = "0.2325 + " + "*".join(f"(1 + {k}*cos(q1 - q2))" for k in range(1, 16))
BOMBS = {
    "tower_of_squares": _tower("2", 2, 40),
    "tower_of_12th_powers": _tower("2", 12, 6),
    "tower_of_symbol_powers": _tower("q1", 12, 3),
    "product_of_sums": PRODUCT_OF_SUMS,
}


def matrices_dict() -> dict:
    """examples/certified_two_link.toml with its arm written as formulas."""
    data = copy.deepcopy(load_example_dict("certified_two_link.toml"))
    data["arm"] = {"model": "matrices", "M": copy.deepcopy(M_ROWS), "g": list(G_ENTRIES),
                   "gravity": [0.0, 9.8]}
    return data


def _with(section: str, key: str, value, base: dict | None = None) -> dict:
    data = copy.deepcopy(base) if base is not None else matrices_dict()
    data[section][key] = value
    return data


def _M(i: int, j: int, text: str, symmetric: bool = False) -> list[list[str]]:
    rows = copy.deepcopy(M_ROWS)
    rows[i][j] = text
    if symmetric:
        rows[j][i] = text
    return rows


def _g(text: str) -> list[str]:
    return [text, G_ENTRIES[1]]


def _planar(**changes) -> dict:
    data = copy.deepcopy(load_example_dict("certified_two_link.toml"))
    data["arm"].update(changes)
    return data


CASES = [
    # 1. formula bombs, refused while parsing
    pytest.param(_with("arm", "g", _g(BOMBS["tower_of_squares"])), "arm.g.0",
                 r"constant of about \d+ decimal digits", id="tower_of_squares"),
    pytest.param(_with("arm", "g", _g(BOMBS["tower_of_12th_powers"])), "arm.g.0",
                 r"constant of about \d+ decimal digits", id="tower_of_12th_powers"),
    pytest.param(_with("arm", "g", _g(BOMBS["tower_of_symbol_powers"])), "arm.g.0",
                 "exponent 144 after combining powers", id="power_of_a_power"),
    pytest.param(_with("arm", "M", _M(0, 0, PRODUCT_OF_SUMS)), "arm.M.0.0",
                 f"more than {MAX_EXPANDED_TERMS} terms", id="product_of_sums"),
    pytest.param(_with("arm", "g", ["5.39*sin(q1)", "1e308*1e308*sin(q2)"]), "arm.g.1",
                 "decimal digits", id="product_of_huge_constants"),
    # 2. not real
    pytest.param(_with("arm", "g", _g("5.39*sin(q1) + sqrt(-1)")), "arm.g.0",
                 r"sqrt\(-1\) is not real", id="sqrt_of_minus_one"),
    pytest.param(_with("arm", "M", _M(1, 1, "0.034 + (-1)**0.5")), "arm.M.1.1",
                 "is not real", id="half_power_of_minus_one"),
    pytest.param(_with("arm", "g", _g("5.39*sin(q1) + sqrt(q1 - 10)")), "arm.g.0",
                 r"not real at q = \(.*\): its value there is", id="sqrt_negative_on_box"),
    pytest.param(_with("arm", "M", _M(0, 0, "0.2325 + sqrt(q1 - 10)")), "arm.M.0.0",
                 r"not real at q = ", id="M_entry_complex_on_box"),
    pytest.param(_with("arm", "C_printed", [["sqrt(dq1 - 1)", "0"], ["0", "0"]]),
                 "arm.C_printed.0.0", r"not real at \(q, q̇\) = ", id="printed_C_complex"),
    pytest.param(_with("estimate", "jacobian_printed",
                       [["0.51*cos(q1) + sqrt(q1 - 10)", "0.39*cos(q2)"], JHAT_ROWS[1]]),
                 "estimate.jacobian_printed.0.0", "not real at q = ", id="printed_Jhat_complex"),
    # 3. division by zero, at once or only after simplification; other undefined values
    pytest.param(_with("arm", "g", _g("5.39*sin(q1) + 1/(q1 - q1)")), "arm.g.0",
                 "division by zero", id="divide_by_q1_minus_q1"),
    pytest.param(_with("arm", "g", _g("5.39*sin(q1) + 1/(sin(q1)**2 + cos(q1)**2 - 1)")),
                 "arm.g.0", "division by zero: the denominator .* is 0 for every q",
                 id="divide_by_pythagoras_minus_one"),
    pytest.param(_with("arm", "g", _g("5.39*sin(q1) + tan(pi/2)")), "arm.g.0",
                 "undefined", id="pole_of_tan"),
    pytest.param(_with("arm", "g", _g("5.39*sin(q1) + exp(1000)")), "arm.g.0",
                 "is infinite at q = ", id="overflow_of_exp"),
    pytest.param(_with("arm", "M", _M(0, 0, "1e200")), "arm.M.0.0",
                 "the most a model value may be", id="huge_value"),
    # 4. M not symmetric, not positive definite, not differentiable
    pytest.param(_with("arm", "M", _M(1, 0, "0.05*cos(q1 - q2)")), "arm.M",
                 r"must be symmetric, but arm\.M\.0\.1 = .* and arm\.M\.1\.0 = .* differ",
                 id="M_not_symmetric"),
    pytest.param(_with("arm", "M", _M(1, 0, "0.06*cos(q1 - q2) + 1e-15*sin(q1 - q2)**2")),
                 "arm.M", "does not simplify to 0", id="M_not_symmetric_below_rounding"),
    pytest.param(_with("arm", "M", _M(0, 0, "-0.2325")), "arm.M",
                 "must be positive definite", id="M_negative"),
    pytest.param(_with("arm", "M", [["1", "1"], ["1", "1"]]), "arm.M",
                 "must be positive definite", id="M_singular"),
    pytest.param(_with("arm", "M", _M(0, 0, "0.2325 + sqrt(q1 - 0.6)")), "arm.M",
                 "Coriolis matrix .* is undefined at", id="M_not_differentiable_at_corner"),
    pytest.param(_with("arm", "M", _M(0, 0, "0.2325 + 0.01*abs(q1 - q2)")), "arm.M",
                 "must be differentiable", id="M_with_abs"),
    pytest.param(_planar(com=[0.25, 0.0], inertias=[0.02, 0.0]), "arm.inertias.1",
                 "M\\(q\\) is singular", id="planar_link_without_inertia"),
]


@pytest.mark.parametrize("data, key, match", CASES)
def test_bad_model_is_refused_naming_the_key(data, key, match):
    config = parse_config(data)
    with pytest.raises(ConfigError, match=match) as info:
        build_model(config)
    assert info.value.path == key
    assert str(info.value).startswith(f"{key}: ")


def _assert_matrices_arm_matches_planar() -> None:
    planar = build_model(parse_config(load_example_dict("certified_two_link.toml")))
    printed = build_model(parse_config(matrices_dict()))
    for name in ("M", "g", "C"):
        difference = (getattr(printed, name) - getattr(planar, name)).applyfunc(sp.simplify)
        assert difference == sp.zeros(*difference.shape), name
    assert printed.M == sp.Matrix([[sp.Rational(93, 400), sp.Rational(3, 50) * sp.cos(
        printed.q[0] - printed.q[1])], [sp.Rational(3, 50) * sp.cos(printed.q[0] - printed.q[1]),
                                        sp.Rational(17, 500)]])


def test_matrices_arm_builds_the_model_of_its_link_parameters():
    """The formulas of the matrices form give exactly the planar arm's M, g and C."""
    _assert_matrices_arm_matches_planar()


def test_paper_M_is_the_printed_one(paper_model):
    q1, q2 = paper_model.q
    c = sp.Rational(16, 5) * sp.cos(q1 - q2)
    assert paper_model.M == sp.Matrix([[sp.Rational(32, 5), c], [c, sp.Rational(16, 5)]])


def test_equal_entries_written_differently_are_made_one():
    """M[0][1] and M[1][0] equal only after simplification: accepted, and M is symmetric
    term by term afterwards (the enclosures of M compare entries)."""
    rows = _M(1, 0, "0.06*cos(q1)*cos(q2) + 0.06*sin(q1)*sin(q2)")
    model = build_model(parse_config(_with("arm", "M", rows)))
    assert model.M == model.M.T


def test_bombs_do_not_hang():
    """A hang guard: each bomb is refused in a fresh process well within the timeout."""
    script = textwrap.dedent("""
        from rnpid_verify.config import parse_config
        from rnpid_verify.derivations.model import build_model
        from rnpid_verify.errors import ConfigError
        from tests.foundation.test_formula_hardening import BOMBS, matrices_dict
        for name, text in BOMBS.items():
            data = matrices_dict()
            data["arm"]["M"][0][0] = text
            try:
                build_model(parse_config(data))
            except ConfigError as exc:
                print(name, exc.path)
    """)
    started = time.monotonic()
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [w for name in BOMBS for w in (name, "arm.M.0.0")]
    assert time.monotonic() - started < 60


def test_slow_simplification_is_refused_naming_the_key(monkeypatch):
    """Past the time limit the derivation stops with a ConfigError for arm.M, and SymPy is
    left fit for the next model."""
    # Without a limit this simplification runs for hours: make sure the limit can be armed.
    assert threading.current_thread() is threading.main_thread()
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    monkeypatch.setattr(deadline, "SIMPLIFY_SECONDS", 0.5)
    rows = _M(0, 0, "0.3 + 0.01*(sin(q1) + cos(q2) + sin(q1 - q2) + tan(q1))**12")
    with pytest.raises(ConfigError, match="longer than 0.5 s") as info:
        build_model(parse_config(_with("arm", "M", rows)))
    assert info.value.path == "arm.M"
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    monkeypatch.undo()
    _assert_matrices_arm_matches_planar()


def _busy(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


@pytest.fixture
def own_alarm_handler():
    """A SIGALRM handler of the caller's, to see that the deadline puts it back."""
    def handler(signum, frame):
        raise AssertionError("the caller's alarm handler was called")
    previous = signal.signal(signal.SIGALRM, handler)
    yield handler
    signal.setitimer(signal.ITIMER_REAL, 0)
    signal.signal(signal.SIGALRM, previous)


def test_deadline_restores_handler_and_timer(own_alarm_handler):
    with simplification_deadline("arm.M", seconds=5):
        _busy(0.01)
    assert signal.getsignal(signal.SIGALRM) is own_alarm_handler
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    with pytest.raises(ConfigError, match=r"^arm\.g: simplifying these formulas took longer"):
        with simplification_deadline("arm.g", seconds=0.05):
            _busy(5)
    assert signal.getsignal(signal.SIGALRM) is own_alarm_handler
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_deadline_leaves_a_running_timer_alone(own_alarm_handler):
    """Inside another timer's period the deadline adds no limit of its own."""
    signal.setitimer(signal.ITIMER_REAL, 100)
    with simplification_deadline("arm.M", seconds=0.01):
        _busy(0.05)
    remaining, _ = signal.getitimer(signal.ITIMER_REAL)
    assert 90 < remaining <= 100
    assert signal.getsignal(signal.SIGALRM) is own_alarm_handler


def test_deadline_outside_the_main_thread_has_no_limit():
    errors: list[BaseException] = []

    def work():
        try:
            with simplification_deadline("arm.M", seconds=0.01):
                _busy(0.05)
        except BaseException as exc:  # noqa: BLE001 - reported to the test thread
            errors.append(exc)

    before = signal.getsignal(signal.SIGALRM)
    thread = threading.Thread(target=work)
    thread.start()
    thread.join()
    assert errors == []
    assert signal.getsignal(signal.SIGALRM) is before


def test_ctrl_c_still_interrupts_a_deadline():
    """SIGINT inside a deadline raises KeyboardInterrupt, and the handlers are restored."""
    script = textwrap.dedent("""
        import os, signal, time
        from rnpid_verify.derivations.deadline import simplification_deadline
        try:
            with simplification_deadline("arm.M", seconds=30):
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(5)
        except KeyboardInterrupt:
            print("interrupted")
        print(signal.getsignal(signal.SIGALRM) == signal.SIG_DFL,
              signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0),
              signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=30, cwd=ROOT)
    assert done.stdout.split() == ["interrupted", "True", "True", "True"], done.stderr


def _toml_with_arm(arm: dict) -> str:
    """examples/certified_two_link.toml as TOML text with its [arm] table replaced (JSON
    arrays of plain strings are TOML arrays)."""
    text = (ROOT / "examples" / "certified_two_link.toml").read_text(encoding="utf-8")
    start = text.index("[arm]\n")
    end = text.index("\n[", start + 1)
    table = "[arm]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in arm.items())
    return text[:start] + table + text[end:]


@pytest.mark.parametrize("key, value, path", [
    ("g", _g(BOMBS["tower_of_squares"]), "arm.g.0"),
    ("g", _g("5.39*sin(q1) + sqrt(q1 - 10)"), "arm.g.0"),
    ("M", _M(1, 0, "0.05*cos(q1 - q2)"), "arm.M"),
], ids=["bomb", "complex", "not_symmetric"])
def test_cli_exits_2_naming_the_key(tmp_path, capsys, key, value, path):
    arm = matrices_dict()["arm"] | {key: value}
    config = tmp_path / "case.toml"
    config.write_text(_toml_with_arm(arm), encoding="utf-8")
    assert main([str(config), "--out", str(tmp_path / "out"), "--quiet",
                 "--no-stability", "--no-sim", "--no-design", "--no-maps", "--no-audit",
                 "--no-report"]) == 2
    err = capsys.readouterr().err
    assert f"bad configuration: {path}: " in err
    assert "Traceback" not in err


@pytest.mark.parametrize("text", ["1e308", "5e-324", "1.7976931348623157e308 * q1",
                                  "(2*q1)**12", "sqrt(2)**12", "(q1 + q2)**12"])
def test_parser_accepts_large_but_bounded_constants(text):
    q1, q2 = sp.symbols("q1 q2", real=True)
    assert isinstance(parse_expression(text, {"q1": q1, "q2": q2}), sp.Expr)


@pytest.mark.parametrize("text, match", [
    ("1e308 * 1e308", "decimal digits"),
    ("1" + "0" * 400, "decimal digits"),
    ("(1e100)**4", "decimal digits"),
    ("q1**6 * q1**7", "exponent 13"),
    ("0**-1", "undefined"),
    ("1/tan(pi/2)", "undefined"),
    ("sqrt(-4)", "not real"),
    ("+".join(["1"] * 600), "numbers, names and operations"),
])
def test_parser_bounds(text, match):
    q1, q2 = sp.symbols("q1 q2", real=True)
    with pytest.raises(ExpressionError, match=match):
        parse_expression(text, {"q1": q1, "q2": q2}, "arm.g.0")


def test_expanded_terms_estimate():
    q1, q2 = sp.symbols("q1 q2", real=True)
    assert expanded_terms(q1 + q2) == 2
    assert expanded_terms((q1 + q2) * (q1 - q2 + 1)) == 6
    assert expanded_terms((q1 + q2 + 1) ** 3) == 10          # C(5, 3) monomials
    assert expanded_terms(sp.sin((q1 + 1) * (q2 + 1))) == 4  # the argument is expanded too


def test_the_deadline_never_raises_where_the_garbage_collector_would_swallow_it():
    """An alarm that lands in a finalizer or a weakref callback is put off (Python would
    report the exception as "ignored" and carry on), and raised in ordinary code."""
    import sys
    import weakref

    seen = {}

    class Finalized:
        def __del__(self):
            seen["__del__"] = deadline._swallows_exceptions(sys._getframe())

    class Target:
        pass

    Finalized()
    target = Target()
    weakref.finalize(target, lambda: seen.setdefault(
        "callback", deadline._swallows_exceptions(sys._getframe())))
    cache = weakref.WeakValueDictionary()
    cache["t"] = target
    del target
    assert seen["__del__"] is True and seen["callback"] is True
    assert deadline._swallows_exceptions(sys._getframe()) is False
    assert "t" not in cache
