"""A constant whose branch and bound ran out of boxes says so in its detail (every one of
them, k_c's four faces included), so a gap above the tolerance is never unexplained."""

from __future__ import annotations

import copy

from rnpid_verify.config import parse_config
from rnpid_verify.derivations.model import build_model
from rnpid_verify.derivations.quantities import bound_quantities
from rnpid_verify.verify.assumptions import find_equilibrium
from rnpid_verify.verify.constants import ConstantsEngine
from rnpid_verify.verify.workspace import workspace_region
from tests.conftest import load_example_dict

BUDGET = 40


def test_a_spent_budget_is_named_in_the_detail():
    data = copy.deepcopy(load_example_dict("paper_case1.toml"))
    data.setdefault("verify", {})["box_budget"] = BUDGET
    config = parse_config(data)
    model = build_model(config)
    quantities = bound_quantities(model)
    region = workspace_region(config, model, quantities)
    eq = find_equilibrium(model, region, config.task.x_d, 20000)
    engine = ConstantsEngine(config, model, quantities, region, eq.center)
    constants = engine.all(workers=1)
    short = {name: c for name, c in constants.items()
             if c.gap is not None and c.gap > config.verify.relative_tolerance and c.boxes}
    assert "k_c" in short          # 40 boxes are far too few for Case 1's k_c
    for name, c in short.items():
        assert f"box budget ({BUDGET}) spent" in c.detail, (name, c.detail)
