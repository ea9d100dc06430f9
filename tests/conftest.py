"""Fixtures shared by the test suite: the paper's Section 4 configurations."""

from __future__ import annotations

import copy
import signal
import tomllib
from pathlib import Path

import pytest
from hypothesis import settings

from rnpid_verify.config import parse_config

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=40)
settings.register_profile("dev", deadline=None, max_examples=40)
settings.load_profile("ci")


def pytest_collection_modifyitems(items):
    """Under pytest-xdist (``--dist loadgroup``) each test file runs whole on one worker, so
    its module fixtures are built once; the report tests, which share one session-wide run
    of the paper example, all go to the same worker."""
    for item in items:
        path = Path(str(item.fspath)).relative_to(ROOT).as_posix()
        group = "reports" if path.startswith("tests/reports/") else path
        item.add_marker(pytest.mark.xdist_group(group))


def load_example_dict(name: str) -> dict:
    return tomllib.loads((EXAMPLES / name).read_text(encoding="utf-8"))


@pytest.fixture
def paper_case1_dict() -> dict:
    return copy.deepcopy(load_example_dict("paper_case1.toml"))


@pytest.fixture(scope="session")
def paper_case1():
    return parse_config(load_example_dict("paper_case1.toml"))


@pytest.fixture(scope="session")
def paper_case2():
    return parse_config(load_example_dict("paper_case2.toml"))


@pytest.fixture(scope="session")
def paper_model(paper_case1):
    from rnpid_verify.derivations.model import build_model

    return build_model(paper_case1)


@pytest.fixture(scope="session")
def certified_config():
    return parse_config(load_example_dict("certified_two_link.toml"))


@pytest.fixture(scope="session")
def certified_context(certified_config):
    """The certified example's model, Ω, q_e and workspace constants, computed once."""
    from rnpid_verify.design import MapContext

    return MapContext.build(certified_config)


@pytest.fixture(autouse=True)
def _sigint_left_as_found():
    """No test may leave this process ignoring Ctrl-C: every subprocess a later test starts
    would inherit SIGINT ignored, and the tests of Ctrl-C would fail far from the cause."""
    before = signal.getsignal(signal.SIGINT)
    yield
    after = signal.getsignal(signal.SIGINT)
    if after is not before:
        signal.signal(signal.SIGINT, before)
        pytest.fail(f"the test left SIGINT handled by {after!r} (was {before!r})")
