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

from . import __version__
from .certificate import Certificate
from .config import Config
from .derivations.checks import model_checks
from .derivations.model import ArmModel, build_model
from .interpretations import interpretations
from .verify.certify import Verification, verify

__all__ = ["RunResult", "run", "versions", "Progress", "Stages"]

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
    """Which optional stages run (the certificate always does)."""

    simulate: bool = True
    maps: bool = True
    audit: bool = True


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
    audit: object = None
    timings: dict[str, float] = field(default_factory=dict)


def _quiet(stage: str, fraction: float, message: str) -> None:
    pass


def _simulations(model: ArmModel, config: Config, progress: Progress):
    from .sim import paper_case, paper_claims, run_paper_section4

    progress("simulate", 0.0, "closed-loop runs (CasADi): schemes × scenarios")
    results = run_paper_section4(model, config)
    ok = sum(r.success for r in results)
    progress("simulate", 1.0, f"{len(results)} runs, {ok} succeeded")
    claims = paper_claims(results) if paper_case(config) else []
    return results, claims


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
        sims, claims = _simulations(model, config, progress)
        timings["simulate"] = time.perf_counter() - t0

    v = config.verify
    certificate = Certificate(
        verdict=ver.verdict, config_sha256=config_sha256, versions=versions(),
        interpretation=interpretations(config), model_checks=checks,
        assumptions=ver.assumptions, constants=ver.constants, conditions=ver.conditions,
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
    return RunResult(config=config, model=model, certificate=certificate, verification=ver,
                     simulations=sims, claims=claims, timings=timings)
