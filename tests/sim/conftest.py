"""Fixtures of the simulation tests: the paper's Section 4 configurations and models."""

from __future__ import annotations

from pathlib import Path

import pytest

from rnpid_verify.config import load_config
from rnpid_verify.derivations.model import build_model

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="session")
def case1_config():
    """Section 4, Case 1 (K_p = 3I, K_v = 30I, K_I = I, ε_I = 5)."""
    return load_config(EXAMPLES / "paper_case1.toml")


@pytest.fixture(scope="session")
def case2_config():
    """Section 4, Case 2 (K_p = 1.5I, K_v = 25I, K_I = 2I, ε_I = 2.3)."""
    return load_config(EXAMPLES / "paper_case2.toml")


@pytest.fixture(scope="session")
def case1_model(case1_config):
    return build_model(case1_config)


@pytest.fixture(scope="session")
def case2_model(case2_config):
    return build_model(case2_config)
