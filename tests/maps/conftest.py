"""Fixtures of the map tests: the certified two-link example and its map context (the
workspace constants, computed once per session)."""

from __future__ import annotations

import pytest

from rnpid_verify.config import parse_config
from rnpid_verify.design import MapContext
from tests.conftest import load_example_dict


@pytest.fixture(scope="session")
def certified_config():
    return parse_config(load_example_dict("certified_two_link.toml"))


@pytest.fixture(scope="session")
def certified_context(certified_config):
    return MapContext.build(certified_config)
