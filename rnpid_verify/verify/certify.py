"""Assemble the certificate: Assumption 1, the constants and the conditions, and the verdict
(DESIGN.md, "Soundness rules")."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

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
from .boxes import Box, Classification, Region
from .conditions import (
    actuator_margin,
    applicable,
    condition_28,
    condition_32,
    condition_33,
    condition_34,
    condition_48,
)
from .constants import ConstantsEngine
from .workspace import is_convex, point_of_workspace, workspace_region

__all__ = ["Verification", "verify", "verdict_of", "verdict_reason_of", "model_invalid",
           "initial_configuration", "assumption_1", "model_properties", "decide_conditions"]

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
    verdict_reason: str = ""

    def condition(self, condition_id: str) -> ConditionResult | None:
        return next((c for c in self.conditions if c.id == condition_id), None)

    def assumption(self, assumption_id: str) -> AssumptionResult | None:
        return next((a for a in self.assumptions if a.id == assumption_id), None)


def verdict_of(assumptions: list[AssumptionResult], conditions: list[ConditionResult]
               ) -> Verdict:
    """CERTIFIED when everything holds; VIOLATED when an assumption or condition fails;
    INCONCLUSIVE otherwise, and also when the model itself is invalid (its properties (6)
    or (7) fail): the theorem then says nothing about the design either way."""
    if model_invalid(assumptions):
        return Verdict.INCONCLUSIVE
    statuses = [a.status for a in assumptions] + [c.status for c in conditions]
    if any(s is Status.FAILS for s in statuses):
        return Verdict.VIOLATED
    if statuses and all(s is Status.HOLDS for s in statuses):
        return Verdict.CERTIFIED
    return Verdict.INCONCLUSIVE


def model_invalid(assumptions: list[AssumptionResult]) -> AssumptionResult | None:
    """The failed model-properties result, if the model itself is invalid."""
    return next((a for a in assumptions if a.id == "model_properties"
                 and a.status is Status.FAILS), None)


def verdict_reason_of(assumptions: list[AssumptionResult]) -> str:
    bad = model_invalid(assumptions)
    return "" if bad is None else (
        f"the model itself is invalid: {bad.detail}. Theorem 1 assumes (6) and (7), so it "
        f"neither covers nor rules out this design")


def initial_configuration(config: Config, model: ArmModel):
    """q(0): given, or the solution of x(q) = x(0) on the configured elbow branch."""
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
    pd_ok = lam_min.lower is not None and lam_min.lower > 0
    pd_bad = lam_min.upper is not None and lam_min.upper <= 0
    skew = next((c for c in model_checks if c.id == ("skew_christoffel" if C_source ==
                                                     "christoffel" else "skew_printed")), None)
    skew_ok = skew is not None and skew.status is CheckStatus.PASS
    skew_bad = skew is not None and skew.status is CheckStatus.FAIL
    status = (Status.HOLDS if pd_ok and skew_ok else
              Status.FAILS if pd_bad or skew_bad else Status.INCONCLUSIVE)
    return AssumptionResult(
        "model properties (6) and (7)", status,
        f"M(q) positive definite on Ω with λ_m{{M}} ≥ {lam_min.lower} (rigorous); "
        f"skew-symmetry (7) of Ṁ − 2C for the {label}: "
        f"{skew.status.value if skew else 'not checked'}", lam_min.witness_q,
        id="model_properties")


def assumption_1(config: Config, model: ArmModel, quantities: Quantities, region: Region
                 ) -> tuple[list[AssumptionResult], Equilibrium]:
    """Assumption 1 on Ω: J and Ĵ nonsingular, one equilibrium q_e of x_d, q(0) in Ω."""
    margin, budget = config.workspace.singularity_margin, config.verify.box_budget
    convex = is_convex(config)
    assumptions = [
        replace(nonsingular("J(q) nonsingular on Ω", quantities.det_J, model.q, region, margin,
                            convex, budget), id="J_nonsingular"),
        replace(nonsingular("Ĵ(q) nonsingular on Ω", quantities.det_Jhat, model.q, region,
                            margin, convex, budget), id="Jhat_nonsingular"),
    ]
    eq = find_equilibrium(model, region, config.task.x_d, budget)
    assumptions.append(eq.result)
    assumptions.append(replace(initial_in_workspace(initial_configuration(config, model),
                                                    region), id="q0_in_workspace"))
    return assumptions, eq


def verify(config: Config, model: ArmModel, model_checks: list[ModelCheck],
           progress: Progress | None = None,
           known: dict[str, ConstantBound] | None = None) -> Verification:
    """The certificate's verification of ``config``: Assumption 1, the constants and the
    conditions. ``known``: constants already computed for a configuration with the same
    constants (:func:`~.constants.reusable_constants`), taken as they are."""
    say = progress or (lambda f, m: None)
    seconds: dict[str, float] = {}
    t = time.perf_counter()
    quantities = bound_quantities(model)
    region = workspace_region(config, model, quantities)
    point_of_workspace(config, region, hints=[initial_configuration(config, model)])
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
    engine.cache.update(known or {})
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
    conditions = decide_conditions(config, model, quantities, region, eq, constants,
                                   engine)
    seconds["conditions"] = time.perf_counter() - t
    say(1.0, "verification done")
    return Verification(assumptions, constants, conditions, model_checks,
                        verdict_of(assumptions, conditions), eq, region, quantities, seconds,
                        verdict_reason_of(assumptions))


def decide_conditions(config: Config, model: ArmModel, quantities: Quantities, region: Region,
                      eq: Equilibrium, constants: dict[str, ConstantBound],
                      engine: ConstantsEngine | None = None) -> list[ConditionResult]:
    """Every condition of :func:`.conditions.applicable` for ``config``, in order, from the
    workspace ``constants`` (``engine`` supplies p_derived and sup|ĝ_i| when needed)."""
    out: list[ConditionResult] = []
    for cid in applicable(config):
        if cid == "28":
            out.append(condition_28(config, model, eq.balls))
        elif cid in ("48_49", "48_50"):
            out.append(condition_48(config, model, eq.balls))
        elif cid == "32":
            derived = constants.get("p_derived") or engine.get("p_derived")
            out.append(condition_32(float(config.estimate.p), derived))
        elif cid == "33":
            out.append(condition_33(config, model, quantities, region, eq.center,
                                    constants["mu_bar"]))
        elif cid == "34_damping":
            out.extend(condition_34(config, constants))
        elif cid == "53":
            if engine is not None and getattr(engine, "g_hat_per_joint", None) is None:
                engine.sup_abs_g_hat()
            ups = None if engine is None else engine.g_hat_per_joint
            out.append(actuator_margin(config, model, eq.balls, g_hat_sup=ups or [None] *
                                       model.n))
        elif cid == "52":
            out.append(actuator_margin(config, model, eq.balls))
    return [replace(c, witness_on_boundary=on_boundary(region, c.witness_q)) for c in out]


def on_boundary(region: Region, q) -> bool | None:
    """Whether q lies on the boundary of Ω (within 1e-9 rad), or None without a q."""
    if q is None:
        return None
    z = np.asarray(q, float)
    return region.classify(Box(z - 1e-9, z + 1e-9)) is not Classification.INSIDE
