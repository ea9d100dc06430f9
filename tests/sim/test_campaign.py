"""Monte-Carlo campaigns: seeded per run, identical whichever executor runs them."""

from __future__ import annotations

import numpy as np

from rnpid_verify.scaleout import Executor, ForkedExecutor
from rnpid_verify.sim.campaign import CampaignSpec, campaign_configs, run_campaign


def _short(config):
    sim = config.simulation.model_copy(update={"t_final": 0.5})
    return config.model_copy(update={"simulation": sim})


def test_runs_draw_their_own_errors_and_seeds(case1_config):
    spec = CampaignSpec(runs=3, length_error=0.05, orientation_std_deg=2.0, q0_spread=0.05)
    runs = campaign_configs(case1_config, spec)
    assert [k for k, _, _ in runs] == [0, 1, 2]
    assert len({seed for _, seed, _ in runs}) == 3
    lengths = np.array([cfg.estimate.lengths for _, _, cfg in runs])
    assert np.all(lengths != np.array(case1_config.estimate.lengths))
    # The same spec gives the same variants (seeded per run, not per call order).
    again = campaign_configs(case1_config, spec)
    assert [c.estimate.lengths for _, _, c in again] == [c.estimate.lengths for _, _, c in runs]


def test_local_pool_and_serial_give_identical_runs(case1_config):
    config = _short(case1_config)
    spec = CampaignSpec(runs=3, scheme="rnpid_simplified", scenario="perturbed", seed=7)
    serial = run_campaign(config, spec, Executor.serial())
    with Executor.local(max_workers=2) as pool:
        parallel = run_campaign(config, spec, pool)
    with ForkedExecutor(2) as forked:   # what `rnpid-verify` uses without --scheduler
        in_children = run_campaign(config, spec, forked)
    assert serial.runs == parallel.runs == in_children.runs
    assert serial.summary["runs"] == 3 and serial.summary["succeeded"] == 3
