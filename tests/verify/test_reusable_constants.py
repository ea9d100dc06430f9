"""Which constants a changed design shares with its certificate (verify/constants.py
reusable_constants): exactly those a fresh certificate would recompute unchanged."""

from __future__ import annotations

import copy

import pytest

from rnpid_verify.config import parse_config
from rnpid_verify.derivations.checks import model_checks
from rnpid_verify.derivations.model import build_model
from rnpid_verify.verify.certify import verify
from rnpid_verify.verify.constants import CONSTANT_NAMES, reusable_constants
from tests.conftest import load_example_dict

PLACEHOLDER = {name: object() for name in CONSTANT_NAMES}


def _config(**changes):
    data = copy.deepcopy(load_example_dict("certified_two_link.toml"))
    for dotted, value in changes.items():
        *parents, last = dotted.split("__")
        node = data
        for part in parents:
            node = node.setdefault(part, {})
        node[last] = value
    return parse_config(data)


@pytest.mark.parametrize("changes, dropped", [
    ({"controller__K_p": 120.0}, set()),
    ({"controller__K_I": 12.0, "controller__alpha": 0.04, "controller__tau_max": 45.0},
     set()),
    ({"controller__s_I__eps": 3.0}, set()),
    ({"controller__K_v": 40.0}, {"sup_lambda_max_Jhat_invT_Kv_Jhat_inv"}),
    ({"controller__s__rho": 8.0}, {"mu_bar", "eta"}),
    ({"controller__K_v": 40.0, "controller__s__eps": 0.4},
     {"sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "mu_bar", "eta"}),
])
def test_gains_and_shapes_keep_the_constants_that_do_not_read_them(changes, dropped):
    kept = reusable_constants(_config(), _config(**changes), PLACEHOLDER)
    assert set(kept) == set(CONSTANT_NAMES) - dropped
    assert all(kept[k] is PLACEHOLDER[k] for k in kept)


@pytest.mark.parametrize("changes", [
    {"workspace__q_upper": [1.1, 0.6]},
    {"estimate__lengths": [0.52, 0.39]},
    {"task__x_d": [0.51, 0.69]},
    {"arm__masses": [1.1, 0.6]},
    {"verify__box_budget": 10000},
    {"simulation__seed": 7},                 # the searches' sampling seed
    {"controller__law": "rnpid_gravity"},
    {"controller__gravity_estimate__scale": 0.9},
])
def test_anything_else_shares_nothing(changes):
    assert reusable_constants(_config(), _config(**changes), PLACEHOLDER) == {}


@pytest.mark.slow
def test_a_certificate_with_shared_constants_is_the_fresh_certificate():
    old = _config()
    new = _config(controller__K_p=120.0, controller__K_v=36.0, controller__alpha=0.04)
    model = build_model(old)
    checks = model_checks(model, list(zip(old.workspace.q_lower, old.workspace.q_upper)))
    base = verify(old, model, checks)
    known = reusable_constants(old, new, base.constants)
    assert set(known) == set(CONSTANT_NAMES) - {"sup_lambda_max_Jhat_invT_Kv_Jhat_inv"}
    shared, fresh = verify(new, model, checks, known=known), verify(new, model, checks)
    def values(v):
        return {k: (c.upper, c.lower, c.witness_q, c.gap, c.boxes) for k, c in
                v.constants.items()}

    assert values(shared) == values(fresh)
    assert [(c.id, c.status, c.margin) for c in shared.conditions] == \
        [(c.id, c.status, c.margin) for c in fresh.conditions]
