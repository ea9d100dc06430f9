"""Inputs for the report tests that other stages make: synthetic feasibility maps (rows keyed
by condition id, as :class:`~rnpid_verify.design.map_result.MapResult` has them) and synthetic
simulation results (for bundles that must not depend on the integrators)."""

from __future__ import annotations

import numpy as np

from rnpid_verify.design.axes import label
from rnpid_verify.design.map_result import MapResult
from rnpid_verify.sim.result import Metrics, SimResult, SimStatus

__all__ = ["synthetic_map_2d", "synthetic_map_slice", "synthetic_simulation"]


def _binding(statuses: dict, margins: dict) -> np.ndarray:
    labels = list(statuses)
    shape = next(iter(statuses.values())).shape
    out = np.empty(shape, dtype=object)
    for idx in np.ndindex(shape):
        failing = [k for k in labels if statuses[k][idx] == "FAILS"]
        if failing:
            out[idx] = failing[0]
        else:
            out[idx] = min(labels, key=lambda k: np.nan_to_num(margins[k][idx], nan=np.inf))
    return out


def synthetic_map_2d(name: str = "K_p against K_I") -> MapResult:
    """A K_p-K_I map with all three statuses, several binding conditions and p_max."""
    x = np.geomspace(0.5, 200.0, 36)          # K_p scale
    y = np.linspace(0.1, 10.0, 28)            # K_I scale
    X, Y = np.meshgrid(x, y)
    margins = {"28": Y - 3.0, "33": np.log(X / 20.0), "34": np.log(X / 50.0) - 0.05 * Y,
               "52": 8.0 - Y}
    statuses = {}
    for k, m in margins.items():
        st = np.where(m > 0, "HOLDS", "FAILS").astype(object)
        st[np.abs(m) < 0.08] = "INCONCLUSIVE"
        statuses[k] = st
    certified = np.all([s == "HOLDS" for s in statuses.values()], axis=0)
    p_max = np.where(np.all([margins[k] > 0 for k in ("28", "33", "52")], axis=0),
                     0.08 * np.log(X / 20.0), np.nan)
    return MapResult(name=name, x_param="K_p", x=x, y_param="K_I", y=y, statuses=statuses,
                     margins=margins, binding=_binding(statuses, margins), certified=certified,
                     p_max=p_max, design_point=(3.0, 1.0), config_p=0.1414,
                     units={"K_p": "N (task-space force per unit of s(x̃))",
                            "K_I": "N (task-space force per unit of s_I(w))",
                            "p_max": "m/rad (bound on ‖J − Ĵ‖, (32))"},
                     notes="synthetic map for the report tests",
                     labels={k: label(k) for k in margins})


def synthetic_map_slice(name: str = "p slice") -> MapResult:
    """A 1-D map over p."""
    x = np.linspace(0.0, 0.3, 40)
    margins = {"34": 0.12 - x, "33": np.full_like(x, 2.0)}
    statuses = {k: np.where(m > 0, "HOLDS", "FAILS").astype(object)
                for k, m in margins.items()}
    certified = np.all([s == "HOLDS" for s in statuses.values()], axis=0)
    return MapResult(name=name, x_param="p", x=x, y_param=None, y=None, statuses=statuses,
                     margins=margins, binding=_binding(statuses, margins), certified=certified,
                     design_point=(0.1414, None), config_p=0.1414,
                     units={"p": "m/rad (bound on ‖J − Ĵ‖, (32))"},
                     labels={k: label(k) for k in margins})


def synthetic_simulation(scheme: str = "rnpid_simplified", scenario: str = "nominal",
                         *, n: int = 2, k: int = 2001, t_final: float = 20.0,
                         tau_max: float = 85.0, x_d=(1.2, 0.9), failed: bool = False,
                         seed: int = 0) -> SimResult:
    """A decaying response with a saturating start, shaped like the paper's runs."""
    t = np.linspace(0.0, t_final, k)
    decay = np.exp(-t / 3.0)[:, None]
    x0 = np.array([0.2364, 1.5643])[:n]
    xd = np.asarray(x_d, float)[:n]
    x = xd + (x0 - xd) * decay * np.cos(t / 2.0)[:, None]
    tau_cmd = 120.0 * decay * np.cos(t)[:, None] * np.ones(n)
    tau_app = np.clip(tau_cmd, -tau_max, tau_max)
    w = np.cumsum(x - xd, axis=0) * (t[1] - t[0])
    s_I_w = np.clip(3.0 * w, -15.0, 15.0)
    zeros = np.zeros((k, n))
    metrics = Metrics(rise_time=1.2, overshoot=(5.0,) * n, settling_time=9.5,
                      steady_state_error=1e-4, final_error=1e-4, saturation_time=(0.8,) * n,
                      peak_abs_w=tuple(np.abs(w).max(axis=0)), windup_time=0.0,
                      min_abs_det_Jhat=0.2, final_branch="negative",
                      error_envelope_ratio=0.2, initial_error=float(np.linalg.norm(x0 - xd)))
    status = SimStatus.DIVERGED if failed else SimStatus.SUCCESS
    return SimResult(status=status, message=status.value, scheme=scheme, scenario=scenario,
                     seed=seed, t=t, q=zeros.copy(), qd=zeros.copy(), x=x, tau_cmd=tau_cmd,
                     tau_app=tau_app, w=w, s_I_w=s_I_w, tau_d=zeros.copy(), tau_f=zeros.copy(),
                     metrics=metrics, stats={"method": "synthetic", "wall_time": 0.0},
                     t_final=t_final, paper_case=1)
