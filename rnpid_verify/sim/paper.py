"""Section 4 of the paper: the runs behind Figs. 4-9 and a table of what the paper claims
about them against what the simulation shows.

Section 4 compares Sch.-A, "RN-PID controller (46)", with Sch.-B, the transpose-Jacobian
NPID with ε_I = ∞ and the other parameters the same, in two cases:

* Case 1: K_p = 3I, K_v = 30I, K_I = I, Sch.-A ε_I = [5 5] (Figs. 4, 5, 6, and Fig. 9 with
  a 10° task-frame orientation error, Fig. 3(b));
* Case 2: K_p = 1.5I, K_v = 25I, K_I = 2I, Sch.-A ε_I = [2.3 2.3] (Figs. 7, 8).

Every run uses the configuration as given; the paper's parameters are never changed to make
a claim reproduce. Extra runs with other settings carry a ``variant`` name that says so.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..derivations.model import ArmModel, build_model
from ..scaleout import forked_map
from .result import SimResult, SimStatus
from .simulate import SimOptions, simulate
from .tolerances import (
    CLAIM_CONVERGED_ERROR,
    CLAIM_GROWTH_RATIO,
    CLAIM_OVERSHOOT_MARGIN,
    SETTLING_BAND,
)

__all__ = ["Claim", "paper_case", "run_paper_section4", "paper_claims", "fig9_config",
           "SCHEME_A", "SCHEME_B", "FIG9_VARIANT", "GRAVITY_VARIANT"]

SCHEME_B = "npid_unbounded"
SCHEME_A = "rnpid_simplified"
FIG9_VARIANT = "fig9_orientation_offset_10deg"
GRAVITY_VARIANT = "extra_gravity_estimate_51"
FIG9_OFFSET_DEG = 10.0   # "joint angle error Δq = 10° arises from the uncertain orientation"

_CASES = {1: (3.0, 30.0, 1.0, 5.0), 2: (1.5, 25.0, 2.0, 2.3)}   # K_p, K_v, K_I, ε_I


@dataclass(frozen=True)
class Claim:
    """One statement of Section 4 and what the simulation shows.

    ``verdict`` is "reproduced" or "not reproduced"; ``reason`` says which part holds or
    fails; ``numbers`` holds the values the verdict rests on.
    """

    key: str
    figure: str
    case: int
    statement: str
    evidence: str
    verdict: str
    reason: str
    numbers: dict = dataclasses.field(default_factory=dict)

    @property
    def reproduced(self) -> bool:
        return self.verdict == "reproduced"


def paper_case(config: Config) -> int | None:
    """1 or 2 when the gains and ε_I are Section 4's Case 1 or Case 2, else None."""
    g = config.gains()
    eps_I = config.shaping("s_I")["eps"]
    for case, (kp, kv, ki, ei) in _CASES.items():
        if (np.allclose(g["K_p"], kp * np.eye(config.n)) and
                np.allclose(g["K_v"], kv * np.eye(config.n)) and
                np.allclose(g["K_I"], ki * np.eye(config.n)) and np.allclose(eps_I, ei)):
            return case
    return None


def fig9_config(config: Config) -> Config:
    """The configuration with the task frame rotated by 10° (Fig. 3(b), Fig. 9).

    The printed Ĵ of Section 4 describes the unrotated estimate, so it is dropped from the
    variant (it would only feed the model checks)."""
    est = config.estimate.model_copy(update={"orientation_offset_deg": FIG9_OFFSET_DEG,
                                             "jacobian_printed": None})
    return config.model_copy(update={"estimate": est,
                                     "name": f"{config.name} (Fig. 9: 10° orientation)"})


def _gravity_config(config: Config) -> Config:
    ctrl = config.controller.model_copy(update={"law": "rnpid_gravity"})
    return config.model_copy(update={"controller": ctrl})


def run_paper_section4(model: ArmModel, config: Config, *,
                       options: SimOptions | None = None) -> list[SimResult]:
    """Every scheme of ``simulation.schemes`` (plus Sch.-A and Sch.-B) in every scenario of
    ``simulation.scenarios``; for Case 1 also Fig. 9 (nominal, Sch.-A and Sch.-B with the
    10° orientation offset); and, as a named extra, the gravity-compensated law (51)."""
    case = paper_case(config)
    plan = section4_plan(config)
    variants = {"paper": (model, config)}
    if any(v == FIG9_VARIANT for _, _, v in plan):
        cfg9 = fig9_config(config)
        variants[FIG9_VARIANT] = (build_model(cfg9), cfg9)
    variants[GRAVITY_VARIANT] = (model, _gravity_config(config))

    def run(k: int) -> SimResult:
        scheme, scenario, variant = plan[k]
        mdl, cfg = variants[variant]
        res = simulate(mdl, cfg, scheme, scenario, options=options)
        return dataclasses.replace(res, variant=variant, paper_case=case)

    # independent runs (each seeds its own noise from the configuration): in forked
    # children, which inherit the models and find the compiled steps on disk
    return forked_map(run, len(plan))


def section4_plan(config: Config) -> list[tuple[str, str, str]]:
    """(scheme, scenario, variant) of every run of :func:`run_paper_section4`, in order."""
    schemes = list(dict.fromkeys([config.controller.law, SCHEME_B,
                                  *config.simulation.schemes]))
    plan = [(s, scenario, "paper") for scenario in config.simulation.scenarios
            for s in schemes]
    if paper_case(config) == 1:
        plan += [(s, "nominal", FIG9_VARIANT) for s in (config.controller.law, SCHEME_B)]
    plan += [("rnpid_gravity", scenario, GRAVITY_VARIANT)
             for scenario in config.simulation.scenarios]
    return plan


# ---------------------------------------------------------------------------------------
def _find(results, scheme, scenario, variant="paper") -> SimResult | None:
    for r in results:
        if r.scheme == scheme and r.scenario == scenario and r.variant == variant:
            return r
    return None


def _fmt(v, unit="", digits=3) -> str:
    if v is None:
        return "not reached"
    if isinstance(v, tuple):
        return "[" + ", ".join(_fmt(x, "", digits) for x in v) + "]" + (f" {unit}" if unit
                                                                         else "")
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"


def _summary(name: str, r: SimResult | None) -> tuple[str, dict]:
    if r is None:
        return f"{name}: not run", {}
    m = r.metrics
    if m is None:
        return f"{name}: {r.status.name} ({r.message}), no output", {"status": r.status.name}
    e0 = m.initial_error
    nums = {"status": r.status.name, "saturation_time_s": list(m.saturation_time),
            "windup_time_s": m.windup_time, "overshoot_pct": list(m.overshoot),
            "settling_time_s": m.settling_time, "steady_state_error_m": m.steady_state_error,
            "relative_steady_state_error": m.steady_state_error / e0 if e0 else 0.0,
            "error_envelope_ratio": m.error_envelope_ratio, "peak_abs_w": list(m.peak_abs_w),
            "min_abs_det_Jhat": m.min_abs_det_Jhat, "final_branch": m.final_branch}
    text = (f"{name}: saturated {_fmt(m.saturation_time, 's')}, windup {_fmt(m.windup_time)} s,"
            f" overshoot {_fmt(m.overshoot, '%')}, settling {_fmt(m.settling_time, 's')}, "
            f"steady-state error {_fmt(m.steady_state_error, 'm')} "
            f"({100 * nums['relative_steady_state_error']:.2g} % of ‖x̃(0)‖), final branch "
            f"{m.final_branch}" + ("" if r.success else f"; {r.status.name}: {r.message}"))
    return text, nums


def _converged(r: SimResult | None) -> bool:
    if r is None or not r.success or r.metrics is None:
        return False
    m = r.metrics
    return (m.settling_time is not None and
            m.steady_state_error <= CLAIM_CONVERGED_ERROR * m.initial_error)


def _verdict(checks: list[tuple[bool, str]]) -> tuple[str, str]:
    failed = [text for ok, text in checks if not ok]
    if failed:
        return "not reproduced", "; ".join(failed)
    return "reproduced", "; ".join(text for _, text in checks)


def _claim(key, figure, case, statement, parts, checks) -> Claim:
    texts, numbers = [], {}
    for name, r in parts:
        t, nums = _summary(name, r)
        texts.append(t)
        numbers[name] = nums
    verdict, reason = _verdict(checks)
    return Claim(key, figure, case, statement, " | ".join(texts), verdict, reason, numbers)


def _windup_checks(a, b) -> list[tuple[bool, str]]:
    ma, mb = a.metrics if a else None, b.metrics if b else None
    sat_b = bool(mb and mb.total_saturation_time > 0)
    wind_b = bool(mb and mb.windup_time > 0)
    more_os = bool(ma and mb and mb.max_overshoot > ma.max_overshoot + CLAIM_OVERSHOOT_MARGIN)
    longer = bool(ma and mb and (mb.settling_time is None and ma.settling_time is not None or
                                 (ma.settling_time is not None and mb.settling_time is not None
                                  and mb.settling_time > ma.settling_time)))
    conv_a = _converged(a)
    return [
        (sat_b, "Sch.-B's torque saturates" if sat_b else "Sch.-B's torque never saturates"),
        (wind_b, "Sch.-B stays saturated after the error changes sign (windup)" if wind_b
         else "Sch.-B shows no windup (no saturation after the error changes sign)"),
        (more_os, "Sch.-B overshoots more than Sch.-A" if more_os
         else "Sch.-B does not overshoot more than Sch.-A"),
        (longer, "Sch.-B settles later than Sch.-A" if longer
         else "Sch.-B does not settle later than Sch.-A"),
        (_unsaturated(a), "Sch.-A's actuators do not saturate" if _unsaturated(a)
         else "Sch.-A's actuators saturate (or its run did not reach t_final)"),
        (conv_a, "Sch.-A converges to x_d" if conv_a
         else "Sch.-A does not converge to x_d (steady-state error above "
              f"{100 * CLAIM_CONVERGED_ERROR:g} % of ‖x̃(0)‖ or not settled)"),
    ]


def _unsaturated(r: SimResult | None) -> bool:
    """The run reached t_final and its torque never saturated (a missing or failed run says
    nothing about saturation)."""
    return bool(r and r.success and r.metrics and r.metrics.total_saturation_time == 0)


def _unstable(r: SimResult | None) -> bool:
    """The error does not decay, or the state blew up; a solver that gave up (step limit,
    an error) is no evidence of instability."""
    if r is None:
        return False
    if not r.success:
        return r.status in (SimStatus.DIVERGED, SimStatus.NONFINITE)
    m = r.metrics
    return m is not None and m.settling_time is None and \
        m.error_envelope_ratio >= CLAIM_GROWTH_RATIO


def paper_claims(results: list[SimResult]) -> list[Claim]:
    """The claims of Section 4 about Figs. 4-9, each with the numbers and a verdict.

    Uses the results of :func:`run_paper_section4` for one paper case (Case 1 or 2); returns
    an empty list when the results are not of a paper case.
    """
    if not results:
        return []
    case = results[0].paper_case
    a_law = next((r.scheme for r in results if r.variant == "paper"
                  and r.scheme.startswith("rnpid")), SCHEME_A)
    A = {s: _find(results, a_law, s) for s in ("nominal", "perturbed")}
    B = {s: _find(results, SCHEME_B, s) for s in ("nominal", "perturbed")}
    claims: list[Claim] = []
    if case == 1:
        a, b = A["nominal"], B["nominal"]
        sat_b = bool(b and b.metrics and b.metrics.total_saturation_time > 0)
        calm_a = _unsaturated(a)
        claims.append(_claim(
            "case1_fig4_saturation", "Fig. 4", 1,
            "Case 1 without τ_d, noise or friction: the applied torque of Sch.-B saturates, "
            "that of Sch.-A does not.", [("Sch.-A", a), ("Sch.-B", b)],
            [(sat_b, "Sch.-B saturates" if sat_b else "Sch.-B never saturates"),
             (calm_a, "Sch.-A does not saturate" if calm_a else
              "Sch.-A saturates (or its run did not reach t_final)")]))
        claims.append(_claim(
            "case1_fig5_windup", "Fig. 5", 1,
            "Case 1 without τ_d, noise or friction: Sch.-B winds up, with large overshoot and "
            "long settling; Sch.-A prevents windup and performs well.",
            [("Sch.-A", a), ("Sch.-B", b)], _windup_checks(a, b)))
        a, b = A["perturbed"], B["perturbed"]
        claims.append(_claim(
            "case1_fig6_windup_perturbed", "Fig. 6", 1,
            "Case 1 with τ_d, measurement noise and LuGre friction: as in Fig. 5 (Sch.-B "
            "winds up; Sch.-A does not saturate and performs well).",
            [("Sch.-A", a), ("Sch.-B", b)], _windup_checks(a, b)))
        a9 = _find(results, a_law, "nominal", FIG9_VARIANT)
        b9 = _find(results, SCHEME_B, "nominal", FIG9_VARIANT)
        conv = _converged(a9)
        calm9 = _unsaturated(a9)
        claims.append(_claim(
            "case1_fig9_orientation", "Fig. 9", 1,
            "Case 1 with uncertain lengths and a 10° orientation error of the task frame "
            "(Fig. 3(b)), no τ_d, noise or friction: Sch.-A remains effective.",
            [("Sch.-A", a9), ("Sch.-B", b9)],
            [(conv, "Sch.-A converges to x_d" if conv else "Sch.-A does not converge to x_d"),
             (calm9, "Sch.-A does not saturate" if calm9 else
              "Sch.-A saturates (or its run did not reach t_final)")]))
    elif case == 2:
        a = A["nominal"]
        conv = _converged(a)
        claims.append(_claim(
            "case2_fig7_A_stable", "Fig. 7", 2,
            "Case 2 without τ_d, noise or friction: Sch.-A makes the loop asymptotically "
            "stable.", [("Sch.-A", a)],
            [(conv, "Sch.-A converges to x_d" if conv else
              "Sch.-A does not converge to x_d within the run")]))
        ub = {s: _unstable(B[s]) for s in B}
        claims.append(_claim(
            "case2_fig7_8_B_unstable", "Figs. 7-8", 2,
            "Case 2: Sch.-B tends to instability because of its unbounded integral action, "
            "with and without τ_d, noise and friction.",
            [("Sch.-B nominal", B["nominal"]), ("Sch.-B perturbed", B["perturbed"])],
            [(ub["nominal"], "Sch.-B (nominal) does not settle and its error does not decay"
              if ub["nominal"] else "Sch.-B (nominal) settles or its error decays"),
             (ub["perturbed"], "Sch.-B (perturbed) does not settle and its error does not "
              "decay" if ub["perturbed"] else "Sch.-B (perturbed) settles or its error "
              "decays")]))
        a = A["perturbed"]
        settled = bool(a and a.success and a.metrics and a.metrics.settling_time is not None)
        claims.append(_claim(
            "case2_fig8_A_stable_perturbed", "Fig. 8", 2,
            "Case 2 with τ_d, measurement noise and LuGre friction: Sch.-A keeps the loop "
            "stable.", [("Sch.-A", a)],
            [(settled, f"Sch.-A stays within the {100 * SETTLING_BAND:g} % band of x_d"
              if settled else f"Sch.-A does not settle into the {100 * SETTLING_BAND:g} % "
              "band of x_d")]))
    return claims
