"""Assemble the certificate: Assumption 1, the constants and the conditions, and the verdict
(DESIGN.md, "Soundness rules")."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from ..certificate import (
    AssumptionResult,
    CheckStatus,
    ConditionResult,
    ConstantBound,
    ModelCheck,
    Status,
    Verdict,
)
from ..config import Config
from ..derivations.model import ArmModel
from ..derivations.quantities import Quantities, bound_quantities
from .assumptions import Equilibrium, find_equilibrium, initial_in_workspace, nonsingular
from .boxes import Region
from .conditions import (
    actuator_margin,
    condition_28,
    condition_32,
    condition_33,
    condition_34,
    condition_48,
)
from .constants import ConstantsEngine
from .workspace import is_convex, workspace_region

__all__ = ["Verification", "verify", "verdict_of", "initial_configuration", "assumption_1",
           "model_properties"]

Progress = Callable[[float, str], None]


@dataclass(frozen=True, eq=False)
class Verification:
    """Everything the certificate reports about Theorem 1, plus the objects behind it."""

    assumptions: list[AssumptionResult]
    constants: dict[str, ConstantBound]
    conditions: list[ConditionResult]
    model_checks: list[ModelCheck]
    verdict: Verdict
    equilibrium: Equilibrium | None
    region: Region
    quantities: Quantities
    seconds: dict[str, float] = field(default_factory=dict)


def verdict_of(assumptions: list[AssumptionResult], conditions: list[ConditionResult]
               ) -> Verdict:
    statuses = [a.status for a in assumptions] + [c.status for c in conditions]
    if any(s is Status.FAILS for s in statuses):
        return Verdict.VIOLATED
    if statuses and all(s is Status.HOLDS for s in statuses):
        return Verdict.CERTIFIED
    return Verdict.INCONCLUSIVE


def initial_configuration(config: Config, model: ArmModel):
    """q(0): given, or the solution of x(q) = x(0) on the configured elbow branch."""
    import numpy as np

    if config.task.q0 is not None:
        return np.asarray(config.task.q0, dtype=float)
    sols = model.inverse_kinematics(config.task.x0, config.task.ik_branch)
    if not sols:
        from ..errors import ConfigError

        raise ConfigError(f"no configuration on the {config.task.ik_branch!r} branch reaches "
                          f"x0 = {list(config.task.x0)}", "task.x0")
    return sols[0]


def model_properties(model_checks: list[ModelCheck], lam_min: ConstantBound, C_source: str
                      ) -> AssumptionResult:
    """(6) and (7) for the matrices the proof uses."""
    label = "Christoffel C" if C_source == "christoffel" else "printed C"
    skew = next((c for c in model_checks if c.equation == "(7)" and label in c.name), None)
    pd_ok = lam_min.lower is not None and lam_min.lower > 0
    pd_bad = lam_min.upper is not None and lam_min.upper <= 0
    skew_ok = skew is not None and skew.status is CheckStatus.PASS
    skew_bad = skew is not None and skew.status is CheckStatus.FAIL
    status = (Status.HOLDS if pd_ok and skew_ok else
              Status.FAILS if pd_bad or skew_bad else Status.INCONCLUSIVE)
    return AssumptionResult(
        "model properties (6) and (7)", status,
        f"M(q) positive definite on Ω with λ_m{{M}} ≥ {lam_min.lower} (rigorous); "
        f"skew-symmetry (7) of Ṁ − 2C for the {label}: "
        f"{skew.status.value if skew else 'not checked'}", lam_min.witness_q)


def assumption_1(config: Config, model: ArmModel, quantities: Quantities, region: Region
                 ) -> tuple[list[AssumptionResult], Equilibrium]:
    """Assumption 1 on Ω: J and Ĵ nonsingular, one equilibrium q_e of x_d, q(0) in Ω."""
    margin, budget = config.workspace.singularity_margin, config.verify.box_budget
    assumptions = [
        nonsingular("J(q) nonsingular on Ω", quantities.det_J, model.q, region, margin,
                    is_convex(config), budget),
        nonsingular("Ĵ(q) nonsingular on Ω", quantities.det_Jhat, model.q, region, margin,
                    is_convex(config), budget),
    ]
    eq = find_equilibrium(model, region, config.task.x_d, budget)
    assumptions.append(eq.result)
    assumptions.append(initial_in_workspace(initial_configuration(config, model), region))
    return assumptions, eq


def verify(config: Config, model: ArmModel, model_checks: list[ModelCheck],
           progress: Progress | None = None) -> Verification:
    say = progress or (lambda f, m: None)
    seconds: dict[str, float] = {}
    t = time.perf_counter()
    quantities = bound_quantities(model)
    region = workspace_region(config, model, quantities)
    seconds["quantities"] = time.perf_counter() - t
    say(0.05, "Assumption 1: nonsingular Jacobians, unique equilibrium, initial state")
    t = time.perf_counter()
    assumptions, eq = assumption_1(config, model, quantities, region)
    seconds["assumption_1"] = time.perf_counter() - t
    constants: dict[str, ConstantBound] = {}
    conditions: list[ConditionResult] = []
    singular = any(a.status is not Status.HOLDS for a in assumptions[:2])
    no_equilibrium = not eq.balls or not math.isfinite(eq.radius)
    if no_equilibrium or singular:
        why = ("Ĵ or J is not proved nonsingular on Ω" if singular else
               "no isolated equilibrium q_e in Ω")
        say(1.0, f"constants skipped: {why}")
        for name in ("p", "k_c", "k_g", "k_g_bar", "k_j", "k_j_bar", "mu_bar", "lambda_min_M",
                     "lambda_max_M", "sup_norm_Jhat_inv", "sup_norm_Jhat_T",
                     "sup_norm_Jhat_invT_M", "sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "eta"):
            constants[name] = ConstantBound(None, None, None, "not computed", False,
                                            detail=f"not computed: {why}; a supremum over a "
                                                   f"set with a singularity has no finite "
                                                   f"rigorous bound")
        return Verification(assumptions, constants, conditions, model_checks,
                            verdict_of(assumptions, conditions), eq, region, quantities,
                            seconds)
    engine = ConstantsEngine(config, model, quantities, region, eq.center)
    t = time.perf_counter()
    n_const = [0]

    def constant_progress(msg: str) -> None:
        n_const[0] += 1
        say(0.1 + 0.7 * n_const[0] / 15, f"constant {msg}")

    constants = engine.all(constant_progress)
    seconds["constants"] = time.perf_counter() - t
    assumptions.append(model_properties(model_checks, constants["lambda_min_M"],
                                         config.arm.C_source))
    t = time.perf_counter()
    say(0.85, "conditions (28), (48), (33), (34), (52)/(53)")
    law = config.controller.law
    if law != "rnpid_gravity":
        conditions.append(condition_28(config, model, eq.balls))
    if law == "rnpid_gravity" or max(config.vector(config.verify.disturbance_bound)) > 0:
        conditions.append(condition_48(config, model, eq.balls))
    if config.estimate.p != "derive":
        conditions.append(condition_32(float(config.estimate.p), engine.get("p_derived")))
    conditions.append(condition_33(config, model, quantities, region, eq.center,
                                   constants["mu_bar"]))
    conditions.extend(condition_34(config, constants))
    if law == "rnpid_gravity":
        ups = getattr(engine, "g_hat_per_joint", None)
        conditions.append(actuator_margin(config, model, eq.balls, g_hat_sup=ups))
    else:
        conditions.append(actuator_margin(config, model, eq.balls))
    seconds["conditions"] = time.perf_counter() - t
    say(1.0, "verification done")
    return Verification(assumptions, constants, conditions, model_checks,
                        verdict_of(assumptions, conditions), eq, region, quantities, seconds)
