"""The whole job as pure stages: config -> model -> checks -> certificate -> simulations
(-> maps, audit). Stages take objects and return objects; ``progress(stage, fraction,
message)`` is the only way they talk to the caller (the CLI prints it).

:func:`derive_and_verify` makes a :class:`RunResult`; :func:`with_simulations`,
:func:`with_design`, :func:`with_maps` and :func:`with_audit` each return a new one with
that stage's results, and the certificate assembled again from all of them
(:func:`_certificate`, the one place a certificate is built). :func:`run` is those stages in
the CLI's order.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from . import __version__, explain
from .certificate import Certificate, Verdict, jsonable
from .config import Config
from .derivations.checks import model_checks
from .derivations.model import ArmModel, build_model
from .interpretations import interpretations
from .scaleout import Background, in_background
from .verify.certify import Verification, verify

__all__ = ["RunResult", "DesignAnswers", "run", "versions", "Progress", "Stages",
           "verdict_after_audit", "derive_and_verify", "with_stability", "with_simulations",
           "with_design", "with_maps", "with_audit"]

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
    stability: bool = True


@dataclass(frozen=True, eq=False)
class RunResult:
    """The results of the stages run so far, and the certificate built from them.

    ``simulations`` (:class:`~rnpid_verify.sim.result.SimResult`), ``claims`` (the paper's
    claims about Figs. 4-9) and ``campaign`` come from :func:`with_simulations`; ``design``
    (None until :func:`with_design` ran), ``synthesis`` and ``tuning`` from
    :func:`with_design`; ``maps`` from :func:`with_maps`; ``audit`` from :func:`with_audit`.
    ``timings`` [s] per stage. ``config_text`` is the configuration as given (empty when the
    caller did not give it); ``context`` the map context that design and maps share;
    ``stability`` the closed loop's resting points, local stability, region of attraction
    and basin map (:func:`with_stability`; independent of Theorem 1)."""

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
    config_sha256: str = ""
    config_text: str = ""
    checks: list = field(default_factory=list)
    design: DesignAnswers | None = None
    context: object = field(default=None, repr=False)
    stability: object = None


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


@dataclass(frozen=True)
class DesignAnswers:
    """What the design stage adds to the certificate: the conditions with their ``fixes``,
    the remedies (or why there are none), the sensitivity to Ω and p, the gain synthesis and
    the ε_I tuning."""

    conditions: list
    summary: tuple[str, ...] = ()
    remedies: tuple = ()
    remedies_note: str = ""
    sensitivity: dict = field(default_factory=dict)
    synthesis: object = None
    tuning: object = None


def _design(config: Config, model: ArmModel, ver: Verification, context, checks,
            progress: Progress) -> DesignAnswers:
    """What would have to change: the fixes of every condition, the sensitivity to Ω and p,
    the SDP gain synthesis and the ε_I tuning of Section 2.3, and remedies re-verified with
    full rigour."""
    from .certificate import Fix
    from .design import synthesize_gains, tune_eps_I
    from .design.fixes import FixSearch, condition_fixes
    from .design.remedies import remedies
    from .design.sensitivity import sensitivity, workspace_fix
    from .scaleout import ForkedExecutor
    from .theorem1 import spec

    if not context.ready:
        progress("design", 1.0, "skipped: Assumption 1 does not hold, so no constants")
        return DesignAnswers(list(ver.conditions), remedies_note="not searched: Assumption 1 "
                             "is not established")
    # the sweeps' per-value suprema in forked children: they read the map context's
    # compiled functions as they are here
    conditions = condition_fixes(context, ver.conditions, FixSearch(executor=ForkedExecutor()),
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
    synthesis = synthesize_gains(context)
    tuning = tune_eps_I(context)
    progress("design", 0.8, "remedies: candidate designs, each certified afresh")
    found, note = remedies(config, model, checks, conditions, synthesis,
                           progress=lambda f, m: progress("design", 0.8 + 0.2 * f, m),
                           constants=ver.constants)
    hopeless = explain.no_workspace(sens.get("limit", {}),
                                    float(np.linalg.eigvalsh(config.gains()["K_p"]).min()))
    if hopeless and not found:
        note = f"{note}; {hopeless}"
    progress("design", 1.0, f"{len(found)} remedies; synthesis {synthesis.status.value}; "
                            f"ε_I tuning {tuning.status.value}")
    return DesignAnswers(conditions, remedies=tuple(found), remedies_note=note,
                         sensitivity=sens, synthesis=synthesis, tuning=tuning)


def _maps(context, scheduler: str | None, progress: Progress) -> list:
    """The default feasibility maps."""
    from .design import default_maps

    if not context.ready:
        progress("maps", 1.0, "skipped: Assumption 1 does not hold, so no constants to map")
        return []
    with _executor(scheduler) as executor:
        maps = default_maps(context, executor=executor, resolution=context.config.maps.resolution,
                            progress=lambda f, m: progress("maps", f, m))
    progress("maps", 1.0, f"{len(maps)} maps")
    return maps


# Seconds a Dask scheduler may take to answer when a sweep connects to it.
SCHEDULER_TIMEOUT = 30.0


def _executor(scheduler: str | None):
    """The sweep executor: the Dask cluster at ``scheduler`` (falling back to this machine,
    with a logged warning, when it has no workers) or this machine's cores, in children
    forked per sweep (they inherit the model, the compiled formulas and the map context;
    spawned workers would import the project and build them again first)."""
    from .scaleout import Executor, ForkedExecutor

    if scheduler:
        return Executor.from_address(scheduler, timeout=SCHEDULER_TIMEOUT)
    return ForkedExecutor()


def _campaign(config: Config, scheduler: str | None, progress: Progress):
    """The Monte-Carlo campaign of ``simulation.campaign`` on the sweep executor."""
    from .sim.campaign import CampaignSpec, run_campaign

    c = config.simulation.campaign
    spec = CampaignSpec(runs=c.runs, length_error=c.length_error,
                        orientation_std_deg=c.orientation_std_deg, q0_spread=c.q0_spread,
                        scheme=config.controller.law, scenario=c.scenario,
                        seed=config.simulation.seed)
    progress("campaign", 0.0, f"{c.runs} Monte-Carlo runs of {config.controller.law}")
    with _executor(scheduler) as executor:
        result = run_campaign(config, spec, executor,
                              progress=lambda done, total: progress(
                                  "campaign", done / total, f"{done}/{total} runs"))
    s = result.summary
    progress("campaign", 1.0, f"{s['succeeded']}/{s['runs']} succeeded, {s['settled']} settled")
    return result


def _auditable(ver: Verification) -> bool:
    return ver.equilibrium is not None and bool(ver.constants.get("mu_bar")) and \
        ver.constants["mu_bar"].upper is not None


def _audit_of(result: RunResult):
    """The audit of ``result``'s proof (a pure function of its configuration, model and
    verification: what :func:`run` computes alongside the other stages)."""
    from .audit import audit

    return audit(result.config, result.model, result.verification,
                 seed=result.config.simulation.seed)


def _audit(result: RunResult, progress: Progress, job: Background | None = None):
    if not _auditable(result.verification):
        progress("audit", 1.0, "skipped: no equilibrium or constants to audit against")
        return None
    progress("audit", 0.0, "waiting for the audit of the proof, which ran alongside the "
                           "other stages" if job is not None and job.forked else
             "checking the steps of the proof and searching for counterexamples")
    audit_result = _audit_of(result) if job is None else job.result()
    progress("audit", 1.0, f"{len(audit_result.findings)} findings, "
                           f"{len(audit_result.counterexamples)} counterexamples")
    return audit_result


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


def derive_and_verify(config: Config, config_sha256: str,
                      progress: Progress = _quiet) -> RunResult:
    """The model and its checks (SymPy), then Assumption 1, the constants and the conditions:
    a :class:`RunResult` whose certificate has no design answers, simulations or audit."""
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
    return _assembled(RunResult(config=config, model=model, certificate=None,
                                verification=ver, timings=timings,
                                config_sha256=config_sha256, checks=checks))


def with_stability(result: RunResult, *, progress: Progress = _quiet,
                   scheduler: str | None = None) -> RunResult:
    """``result`` with what the closed loop actually does (:mod:`rnpid_verify.stability`):
    its resting points over the joint box, their local stability, a rigorous region of
    attraction and the basin map (on the Dask cluster at ``scheduler`` or this machine's
    cores). Theorem 1's verdict is unchanged; ``stability.enabled = false`` skips it."""
    if not result.config.stability.enabled:
        return result
    from .stability import analyse

    t0 = time.perf_counter()
    say = lambda f, m: progress("stability", f, m)  # noqa: E731
    # here the basin's few hundred short runs go to forked children, which inherit the
    # model and its compiled closed loop (spawned workers would each build them again)
    with _executor(scheduler) as executor:
        closed_loop = analyse(result.config, result.model, result.verification,
                              executor=executor, progress=say)
    timings = result.timings | {"stability": time.perf_counter() - t0}
    return _assembled(dataclasses.replace(result, stability=closed_loop, timings=timings))


def with_simulations(result: RunResult, *, progress: Progress = _quiet,
                     scheduler: str | None = None) -> RunResult:
    """``result`` with Section 4's closed-loop runs (``simulation.schemes`` × scenarios), the
    table of the paper's claims, and the Monte-Carlo campaign of ``simulation.campaign``
    (on the Dask cluster at ``scheduler``, or this machine's cores)."""
    config, timings = result.config, dict(result.timings)
    sims, claims, campaign = [], [], None
    if config.simulation.schemes:
        t0 = time.perf_counter()
        sims, claims = _simulations(result.model, config, result.verification, progress)
        timings["simulate"] = time.perf_counter() - t0
    if config.simulation.campaign.runs > 0:
        t0 = time.perf_counter()
        campaign = _campaign(config, scheduler, progress)
        timings["campaign"] = time.perf_counter() - t0
    return _assembled(dataclasses.replace(result, simulations=sims, claims=claims,
                                          campaign=campaign, timings=timings))


def _context(result: RunResult):
    """The map context of ``result`` (built once, shared by design and maps); None without an
    equilibrium."""
    if result.context is not None or result.verification.equilibrium is None:
        return result.context
    from .design import MapContext

    return MapContext.from_verification(result.config, result.model, result.verification)


def with_design(result: RunResult, *, progress: Progress = _quiet) -> RunResult:
    """``result`` with the design answers: the fixes of every condition, the sensitivity to
    Ω and p, the gain synthesis, the ε_I tuning and the remedies (see :func:`_design`)."""
    ver, context = result.verification, _context(result)
    design, timings = DesignAnswers(list(ver.conditions)), dict(result.timings)
    if context is not None:
        t0 = time.perf_counter()
        design = _design(result.config, result.model, ver, context, result.checks, progress)
        timings["design"] = time.perf_counter() - t0
    return _assembled(dataclasses.replace(result, design=design, synthesis=design.synthesis,
                                          tuning=design.tuning, context=context,
                                          timings=timings))


def with_maps(result: RunResult, *, progress: Progress = _quiet,
              scheduler: str | None = None) -> RunResult:
    """``result`` with the default feasibility maps (when ``maps.enabled`` and there is an
    equilibrium), swept on the Dask cluster at ``scheduler`` or this machine's cores."""
    context = _context(result) if result.config.maps.enabled else None
    if context is None:
        return result
    t0 = time.perf_counter()
    maps = _maps(context, scheduler, progress)
    timings = result.timings | {"maps": time.perf_counter() - t0}
    return _assembled(dataclasses.replace(result, maps=maps, context=context,
                                          timings=timings))


def with_audit(result: RunResult, *, progress: Progress = _quiet) -> RunResult:
    """``result`` with the audit of the proof; a CERTIFIED verdict whose proof is refuted at
    a re-checked state becomes INCONCLUSIVE (:func:`verdict_after_audit`)."""
    return _with_audit(result, progress)


def _with_audit(result: RunResult, progress: Progress, job: Background | None = None
                ) -> RunResult:
    t0 = time.perf_counter()
    audit_result = _audit(result, progress, job)
    waited = time.perf_counter() - t0
    if job is not None and job.forked and job.seconds is not None:
        # computed alongside the stages before it: its own time, and what the run waited
        timings = result.timings | {"audit": job.seconds, "audit_wait": waited}
    else:
        timings = result.timings | {"audit": waited}
    return _assembled(dataclasses.replace(result, audit=audit_result, timings=timings))


def run(config: Config, config_sha256: str, progress: Progress = _quiet,
        stages: Stages = Stages()) -> RunResult:
    """The whole job: derive and verify, then the stages ``stages`` selects, in this order:
    stability, simulations, design, maps, audit.

    The audit reads only the verification, so it is computed in a forked child from the
    start of the stability stage on (:func:`~rnpid_verify.scaleout.in_background`: on a
    second core, beside stages that use one for most of their time) and collected in its
    place; where this process may not fork it runs there, as before."""
    result = derive_and_verify(config, config_sha256, progress)
    verified = result
    audit = (lambda: _audit_of(verified)) if stages.audit and _auditable(
        result.verification) else None
    with in_background(audit) as audit_job:
        if stages.stability:
            result = with_stability(result, progress=progress, scheduler=stages.scheduler)
        if stages.simulate:
            result = with_simulations(result, progress=progress, scheduler=stages.scheduler)
        if stages.design:
            result = with_design(result, progress=progress)
        if stages.maps:
            result = with_maps(result, progress=progress, scheduler=stages.scheduler)
        if stages.audit:
            result = _with_audit(result, progress, audit_job)
    return result


def _assembled(result: RunResult) -> RunResult:
    return dataclasses.replace(result, certificate=_certificate(result))


def _certificate(result: RunResult) -> Certificate:
    """The certificate of everything ``result`` holds: the verification, the design answers
    (or the bare conditions when design did not run), the claims, the audit's verdict policy,
    the synthesis, campaign and tuning summaries, and the timings."""
    config, ver = result.config, result.verification
    design = result.design if result.design is not None else DesignAnswers(
        list(ver.conditions), remedies_note="not searched (--no-design)")
    verdict, reason = verdict_after_audit(ver.verdict, result.audit)
    v = config.verify
    reason = "; ".join(r for r in (ver.verdict_reason, reason) if r)
    lam_Kp = float(np.linalg.eigvalsh(config.gains()["K_p"]).min())
    summary = explain.summary(design.conditions, ver.constants, lam_Kp, ver.verdict_reason)
    certificate = Certificate(
        verdict=verdict, verdict_reason=reason, config_sha256=result.config_sha256,
        summary=summary, remedies=design.remedies, remedies_note=design.remedies_note,
        sensitivity=design.sensitivity,
        versions=versions(),
        audit=None if result.audit is None else result.audit.to_json(),
        interpretation=interpretations(config), model_checks=result.checks,
        assumptions=ver.assumptions, constants=ver.constants, conditions=design.conditions,
        provenance={"config_name": config.name,
                    "timings_s": result.timings | {f"verify.{k}": s
                                                   for k, s in ver.seconds.items()},
                    "tolerances": {"relative_tolerance": v.relative_tolerance,
                                   "box_budget": v.box_budget, "multistart": v.multistart,
                                   "simulation_rtol": config.simulation.rtol,
                                   "simulation_atol": config.simulation.atol},
                    "seed": config.simulation.seed,
                    "equilibrium_q_e": None if ver.equilibrium is None else
                    [float(x) for x in ver.equilibrium.center]})
    if result.stability is not None:
        closed_loop = result.stability.to_json()
        closed_loop["summary"] = explain.closed_loop_summary(closed_loop)
        certificate = dataclasses.replace(certificate, closed_loop=closed_loop)
    if result.claims:
        certificate = dataclasses.replace(certificate, extras=certificate.extras | {
            "paper_claims": [dataclasses.asdict(c) for c in result.claims]})
    extras = {}
    if design.synthesis is not None:
        extras["gain_synthesis"] = design.synthesis.summary()
    if result.campaign is not None:
        extras["campaign"] = result.campaign.to_json()["summary"]
    if design.tuning is not None:
        extras["eps_I_tuning"] = design.tuning.summary() if hasattr(design.tuning, "summary") \
            else dataclasses.asdict(design.tuning)
    if extras:
        certificate = dataclasses.replace(certificate,
                                          extras=certificate.extras | jsonable(extras))
    return certificate
