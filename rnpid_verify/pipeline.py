"""The whole job as pure stages: config -> model -> checks -> certificate -> simulations
(-> maps, audit). Stages take objects and return objects; ``progress(stage, fraction,
message)`` is the only way they talk to the caller (the CLI prints it).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from . import __version__, explain
from .certificate import Certificate, Verdict
from .config import Config
from .derivations.checks import model_checks
from .derivations.model import ArmModel, build_model
from .interpretations import interpretations
from .verify.certify import Verification, verify

__all__ = ["RunResult", "run", "versions", "Progress", "Stages", "verdict_after_audit"]

Progress = Callable[[str, float, str], None]

_DEPENDENCIES = ("numpy", "scipy", "sympy", "casadi", "python-flint", "cvxpy", "clarabel",
                 "pydantic", "matplotlib", "jinja2", "weasyprint")


def versions() -> dict[str, str]:
    out = {"rnpid-verify": __version__}
    for dist in _DEPENDENCIES:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


@dataclass(frozen=True)
class Stages:
    """Which optional stages run (the certificate always does), and where sweeps run
    (``scheduler``: the address of a Dask cluster; None: the cores of this machine).
    ``design``: the fixes, sensitivity, synthesis, tuning and remedies of the certificate."""

    simulate: bool = True
    maps: bool = True
    audit: bool = True
    design: bool = True
    scheduler: str | None = None


@dataclass(frozen=True, eq=False)
class RunResult:
    config: Config
    model: ArmModel
    certificate: Certificate
    verification: Verification | None = None
    simulations: list = field(default_factory=list)
    claims: list = field(default_factory=list)
    maps: list = field(default_factory=list)
    synthesis: object = None
    tuning: object = None
    campaign: object = None
    audit: object = None
    timings: dict[str, float] = field(default_factory=dict)


def _quiet(stage: str, fraction: float, message: str) -> None:
    pass


def _simulations(model: ArmModel, config: Config, ver: Verification, progress: Progress):
    from .sim import paper_case, paper_claims, run_paper_section4
    from .sim.metrics import run_facts

    progress("simulate", 0.0, "closed-loop runs (CasADi): schemes × scenarios")
    results = run_paper_section4(model, config)
    refs = {}
    if ver.equilibrium is not None and ver.equilibrium.balls:
        refs["q_e"] = np.asarray(ver.equilibrium.center, float)
    eq = ver.assumption("unique_equilibrium")
    for sol in (eq.data.get("solutions", []) if eq is not None else []):
        if sol["role"] == "mirror":
            refs.setdefault("mirror", np.asarray(sol["q"], float))
    results = [dataclasses.replace(r, facts=run_facts(r, config.task.x_d,
                                                      ver.region.feasible_mask, refs))
               for r in results]
    ok = sum(r.success for r in results)
    progress("simulate", 1.0, f"{len(results)} runs, {ok} succeeded")
    claims = paper_claims(results) if paper_case(config) else []
    return results, claims


@dataclass
class _Design:
    conditions: list
    summary: tuple[str, ...] = ()
    remedies: tuple = ()
    remedies_note: str = ""
    sensitivity: dict = field(default_factory=dict)
    synthesis: object = None
    tuning: object = None


def _design(config: Config, model: ArmModel, ver: Verification, context, checks,
            progress: Progress) -> _Design:
    """What would have to change: the fixes of every condition, the sensitivity to Ω and p,
    the SDP gain synthesis and the ε_I tuning of Section 2.3, and remedies re-verified with
    full rigour."""
    from .certificate import Fix
    from .design import synthesize_gains, tune_eps_I
    from .design.fixes import condition_fixes
    from .design.remedies import remedies
    from .design.sensitivity import sensitivity, workspace_fix
    from .theorem1 import spec

    if not context.ready:
        progress("design", 1.0, "skipped: Assumption 1 does not hold, so no constants")
        return _Design(list(ver.conditions), remedies_note="not searched: Assumption 1 is "
                       "not established")
    conditions = condition_fixes(context, ver.conditions,
                                 progress=lambda f, m: progress("design", 0.4 * f, m))
    progress("design", 0.4, "sensitivity: Ω shrunk about q_e, the limit Ω → {q_e}, and p")
    sens = sensitivity(config, model, ver, checks,
                       progress=lambda f, m: progress("design", 0.4 + 0.3 * f, m))
    if "workspace" in sens:
        scales = [r["scale"] for r in sens["workspace"]]
        updated = []
        for c in conditions:
            if "workspace" in spec(c.id).parameter_keys:
                scale, hopeless = workspace_fix(sens["workspace"], sens["limit"], c.id)
                mu = sens["limit"]["constants_lower"].get("mu_bar")
                fix = Fix("workspace", 1.0, scale, explain.workspace_fix(
                    c.id, scale, hopeless, scales, f"μ̄ ≥ {explain.fmt(mu)} as Ω → {{q_e}}"),
                    True, direction="at most", tight=False)
                c = dataclasses.replace(c, fixes=c.fixes + (fix,))
            updated.append(c)
        conditions = updated
    progress("design", 0.7, "gain synthesis (cvxpy SDP) and the ε_I tuning of Section 2.3")
    synthesis = synthesize_gains(context, reverify=False)
    tuning = tune_eps_I(context)
    progress("design", 0.8, "remedies: candidate designs, each certified afresh")
    found, note = remedies(config, model, checks, conditions, synthesis,
                           progress=lambda f, m: progress("design", 0.8 + 0.2 * f, m))
    hopeless = explain.no_workspace(sens.get("limit", {}),
                                    float(np.linalg.eigvalsh(config.gains()["K_p"]).min()))
    if hopeless and not found:
        note = f"{note}; {hopeless}"
    progress("design", 1.0, f"{len(found)} remedies; synthesis {synthesis.status.value}; "
                            f"ε_I tuning {tuning.status.value}")
    return _Design(conditions, remedies=tuple(found), remedies_note=note, sensitivity=sens,
                   synthesis=synthesis, tuning=tuning)


def _maps(context, stages: Stages, progress: Progress) -> list:
    """The default feasibility maps."""
    from .design import default_maps

    if not context.ready:
        progress("maps", 1.0, "skipped: Assumption 1 does not hold, so no constants to map")
        return []
    with _executor(stages) as executor:
        maps = default_maps(context, executor=executor, resolution=context.config.maps.resolution,
                            progress=lambda f, m: progress("maps", f, m))
    progress("maps", 1.0, f"{len(maps)} maps")
    return maps


# Seconds a Dask scheduler may take to answer when a sweep connects to it.
SCHEDULER_TIMEOUT = 30.0


def _executor(stages: Stages):
    """The sweep executor: the Dask cluster at ``stages.scheduler`` (falling back to this
    machine, with a logged warning, when it has no workers) or this machine's cores."""
    from .scaleout import Executor

    if stages.scheduler:
        return Executor.from_address(stages.scheduler, timeout=SCHEDULER_TIMEOUT)
    return Executor.local()


def _campaign(config: Config, stages: Stages, progress: Progress):
    """The Monte-Carlo campaign of ``simulation.campaign`` on the sweep executor."""
    from .sim.campaign import CampaignSpec, run_campaign

    c = config.simulation.campaign
    spec = CampaignSpec(runs=c.runs, length_error=c.length_error,
                        orientation_std_deg=c.orientation_std_deg, q0_spread=c.q0_spread,
                        scheme=config.controller.law, scenario=c.scenario,
                        seed=config.simulation.seed)
    progress("campaign", 0.0, f"{c.runs} Monte-Carlo runs of {config.controller.law}")
    with _executor(stages) as executor:
        result = run_campaign(config, spec, executor,
                              progress=lambda done, total: progress(
                                  "campaign", done / total, f"{done}/{total} runs"))
    s = result.summary
    progress("campaign", 1.0, f"{s['succeeded']}/{s['runs']} succeeded, {s['settled']} settled")
    return result


def _audit(config: Config, model: ArmModel, ver: Verification, progress: Progress):
    from .audit import audit

    if ver.equilibrium is None or not ver.constants.get("mu_bar") or \
            ver.constants["mu_bar"].upper is None:
        progress("audit", 1.0, "skipped: no equilibrium or constants to audit against")
        return None
    progress("audit", 0.0, "checking the steps of the proof and searching for counterexamples")
    result = audit(config, model, ver, seed=config.simulation.seed)
    progress("audit", 1.0, f"{len(result.findings)} findings, "
                           f"{len(result.counterexamples)} counterexamples")
    return result


def verdict_after_audit(verdict: Verdict, audit_result) -> tuple[Verdict, str]:
    """The verdict policy for the audit: a CERTIFIED design whose proof the audit refutes
    at a re-checked state (V̇ > 0 or V ≤ 0 where the proof says otherwise) is INCONCLUSIVE,
    since the conditions no longer establish stability; structural gaps without such a
    state are reported but leave the verdict as the conditions decide it."""
    if verdict is Verdict.CERTIFIED and audit_result is not None \
            and audit_result.conclusion_refuted:
        return Verdict.INCONCLUSIVE, (
            "Every condition of Theorem 1 holds, but the audit of its proof found "
            f"{len(audit_result.counterexamples)} re-checked state(s) where the Lyapunov "
            "argument fails for this design (see 'audit'), so the certificate does not "
            "establish stability.")
    return verdict, ""


def run(config: Config, config_sha256: str, progress: Progress = _quiet,
        stages: Stages = Stages()) -> RunResult:
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    progress("derive", 0.0, "deriving the model with SymPy")
    model = build_model(config)
    ranges = list(zip(config.workspace.q_lower, config.workspace.q_upper))
    checks = model_checks(model, ranges)
    timings["derive"] = time.perf_counter() - t0
    progress("derive", 1.0, f"{len(checks)} model checks")

    t0 = time.perf_counter()
    ver = verify(config, model, checks, progress=lambda f, m: progress("verify", f, m))
    timings["verify"] = time.perf_counter() - t0

    sims, claims = [], []
    if stages.simulate and config.simulation.schemes:
        t0 = time.perf_counter()
        sims, claims = _simulations(model, config, ver, progress)
        timings["simulate"] = time.perf_counter() - t0

    campaign = None
    if stages.simulate and config.simulation.campaign.runs > 0:
        t0 = time.perf_counter()
        campaign = _campaign(config, stages, progress)
        timings["campaign"] = time.perf_counter() - t0

    context = None
    if (stages.design or (stages.maps and config.maps.enabled)) and ver.equilibrium is not None:
        from .design import MapContext

        context = MapContext.from_verification(config, model, ver)
    design = _Design(list(ver.conditions))
    if stages.design and context is not None:
        t0 = time.perf_counter()
        design = _design(config, model, ver, context, checks, progress)
        timings["design"] = time.perf_counter() - t0

    maps = []
    if stages.maps and config.maps.enabled and context is not None:
        t0 = time.perf_counter()
        maps = _maps(context, stages, progress)
        timings["maps"] = time.perf_counter() - t0
    synthesis, tuning = design.synthesis, design.tuning

    audit_result = None
    if stages.audit:
        t0 = time.perf_counter()
        audit_result = _audit(config, model, ver, progress)
        timings["audit"] = time.perf_counter() - t0
    verdict, reason = verdict_after_audit(ver.verdict, audit_result)

    v = config.verify
    reason = "; ".join(r for r in (ver.verdict_reason, reason) if r)
    lam_Kp = float(np.linalg.eigvalsh(config.gains()["K_p"]).min())
    summary = explain.summary(design.conditions, ver.constants, lam_Kp, ver.verdict_reason)
    certificate = Certificate(
        verdict=verdict, verdict_reason=reason, config_sha256=config_sha256,
        summary=summary, remedies=design.remedies,
        remedies_note=design.remedies_note or ("not searched (--no-design)"
                                               if not stages.design else ""),
        sensitivity=design.sensitivity,
        versions=versions(),
        audit=None if audit_result is None else audit_result.to_json(),
        interpretation=interpretations(config), model_checks=checks,
        assumptions=ver.assumptions, constants=ver.constants, conditions=design.conditions,
        provenance={"config_name": config.name,
                    "timings_s": timings | {f"verify.{k}": s for k, s in ver.seconds.items()},
                    "tolerances": {"relative_tolerance": v.relative_tolerance,
                                   "box_budget": v.box_budget, "multistart": v.multistart,
                                   "simulation_rtol": config.simulation.rtol,
                                   "simulation_atol": config.simulation.atol},
                    "seed": config.simulation.seed,
                    "equilibrium_q_e": None if ver.equilibrium is None else
                    [float(x) for x in ver.equilibrium.center]})
    if claims:
        certificate = dataclasses.replace(certificate, extras=certificate.extras | {
            "paper_claims": [dataclasses.asdict(c) for c in claims]})
    extras = {}
    if synthesis is not None:
        extras["gain_synthesis"] = synthesis.summary()
    if campaign is not None:
        extras["campaign"] = campaign.to_json()["summary"]
    if tuning is not None:
        extras["eps_I_tuning"] = tuning.summary() if hasattr(tuning, "summary") else \
            dataclasses.asdict(tuning)
    if extras:
        from .certificate import jsonable

        certificate = dataclasses.replace(certificate,
                                          extras=certificate.extras | jsonable(extras))
    return RunResult(config=config, model=model, certificate=certificate, verification=ver,
                     simulations=sims, claims=claims, maps=maps, synthesis=synthesis,
                     tuning=tuning, campaign=campaign, audit=audit_result, timings=timings)
