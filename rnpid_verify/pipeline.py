"""The whole job as pure stages: config -> model -> checks -> certificate (-> sims, maps).

Stages take objects and return objects; ``progress(stage, fraction, message)`` is the only
way they talk to the caller (the CLI prints it).
"""

from __future__ import annotations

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

__all__ = ["RunResult", "run", "versions", "Progress"]

Progress = Callable[[str, float, str], None]

_DEPENDENCIES = ("numpy", "scipy", "sympy", "casadi", "python-flint", "cvxpy", "clarabel",
                 "pydantic", "matplotlib", "jinja2")


def versions() -> dict[str, str]:
    out = {"rnpid-verify": __version__}
    for dist in _DEPENDENCIES:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


@dataclass(frozen=True)
class RunResult:
    config: Config
    model: ArmModel
    certificate: Certificate
    verification: Verification | None = None
    timings: dict[str, float] = field(default_factory=dict)


def _quiet(stage: str, fraction: float, message: str) -> None:
    pass


def run(config: Config, config_sha256: str, progress: Progress = _quiet) -> RunResult:
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    progress("derive", 0.0, "deriving the model with SymPy")
    model = build_model(config)
    ranges = list(zip(config.workspace.q_lower, config.workspace.q_upper))
    checks = model_checks(model, ranges)
    timings["derive"] = time.perf_counter() - t0
    progress("derive", 1.0, f"{len(checks)} model checks")
    t0 = time.perf_counter()
    ver = verify(config, model, checks,
                 progress=lambda f, m: progress("verify", f, m))
    timings["verify"] = time.perf_counter() - t0
    v = config.verify
    certificate = Certificate(
        verdict=ver.verdict, config_sha256=config_sha256, versions=versions(),
        interpretation=interpretations(config), model_checks=checks,
        assumptions=ver.assumptions, constants=ver.constants, conditions=ver.conditions,
        provenance={"config_name": config.name, "timings_s": timings | {
                        f"verify.{k}": s for k, s in ver.seconds.items()},
                    "tolerances": {"relative_tolerance": v.relative_tolerance,
                                   "box_budget": v.box_budget, "multistart": v.multistart},
                    "seed": config.simulation.seed,
                    "equilibrium_q_e": None if ver.equilibrium is None else
                    [float(x) for x in ver.equilibrium.center]})
    return RunResult(config=config, model=model, certificate=certificate,
                     verification=ver, timings=timings)
