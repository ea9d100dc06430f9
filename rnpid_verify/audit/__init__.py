"""Audit of the Lyapunov argument of Theorem 1 itself (issue 7).

The certificate checks the theorem's *conditions* (28), (33), (34). This module checks the
*proof* that those conditions imply stability, step by step, on the configuration at hand:

1. (36): V0 is built from line integrals ∫Fᵀdx̃ in x̃ with q = q(x̃) on Ω; they define a
   function only if each integrand is a gradient field (symmetric ∂F/∂x̃ = ∂F/∂q·J⁻¹).
2. (37): the printed Hessian against the Jacobian of the proof's gradient field and the
   true Hessian of the path-integral V0; the α factor of the K_v term; T_s = 0 outside the
   linear zone of a saturation (what that does to (37) > 0 and which reading the
   certificate uses).
3. (38)-(42): the proof's derivative against the exact time derivative along the closed
   loop (24) (RN-PID (20)/(21), no saturation, friction or disturbance), by CasADi's
   automatic differentiation and by exact symbolic cancellation; the bounds (40), (41),
   (42) against the exact values.
4. Falsification: states in the proof's domain (q ∈ Ω, every q̇ and ϖ) where V̇ > 0 or
   V ≤ 0, by dense sampling and multistart local optimisation, each re-checked at 50
   digits; and V along long simulations.

Every finding says how its numbers were obtained: ``symbolic`` (exact cancellation or a
structural fact of the formulas), ``rigorous`` (ball arithmetic or branch and bound) or
``sampled`` (dense samples and local optimisation, with witnesses re-checked at 50 digits;
a sampled "OK" means no violation was found, not a proof). ``counterexamples`` holds only
re-checked states where V̇ > 0 or V ≤ 0 (the verdict policy downgrades a CERTIFIED design
when it is not empty); ``bound_violations`` holds re-checked states where an intermediate
inequality of the proof, as printed, fails.

``audit`` is pure: it prints nothing and touches no file.

Public API::

    audit(config, model, verification, *, samples=1500, seed=0, simulations=None,
          thorough=False, qd_max=2.0, varpi_max=None) -> AuditResult
    AuditResult(findings, proof_holds, counterexamples, bound_violations, settings,
                seconds).to_json() / .finding(name) / .conclusion_refuted
    AuditFinding(name, step, status, method, detail, numbers, witness)
    Counterexample(kind, step, lyapunov, state, value, float_value, recheck, detail)
    AuditStatus: OK | GAP | COUNTEREXAMPLE | INCONCLUSIVE

Building blocks, usable on their own: :func:`~.fields.field_asymmetry` (is a field
of q a gradient in task coordinates?), :func:`~.search.falsify` (sampling plus
multistart search with an independent re-check), :func:`~.symbolic.
derivative_identities` (the exact algebra of (38)-(39)).

Module layout: ``result`` (the records), ``lyapunov`` (V, V̇ and the bounds as
CasADi graphs), ``fields`` (gradient fields, line integrals), ``symbolic``,
``recheck`` (50-digit re-evaluation), ``search``, ``checks`` (the
findings).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from ..config import Config
from ..derivations.model import ArmModel
from ..verify.certify import Verification
from .checks import AuditContext, run_checks
from .result import (
    RIGOROUS,
    SAMPLED,
    SYMBOLIC,
    AuditFinding,
    AuditResult,
    AuditStatus,
    Counterexample,
    summary,
)

__all__ = ["AuditStatus", "AuditFinding", "Counterexample", "AuditResult", "audit",
           "SYMBOLIC", "RIGOROUS", "SAMPLED", "DEFAULT_SAMPLES", "DEFAULT_QD_MAX"]

# Samples of Ω (and of states over it) per search by default: with the local optimisation
# started from the best few, this keeps the whole audit within a few seconds.
DEFAULT_SAMPLES = 1500
# Range of q̇ [rad/s] for the sampled checks of (40)-(42) (|q̇_i| ≤ this); the search for
# V̇ > 0 is over every q̇ (V̇ is quadratic in q̇, so its supremum is exact).
DEFAULT_QD_MAX = 2.0


def audit(config: Config, model: ArmModel, verification: Verification, *,
          samples: int = DEFAULT_SAMPLES, seed: int = 0, simulations: Sequence | None = None,
          thorough: bool = False, qd_max: float = DEFAULT_QD_MAX,
          varpi_max: float | None = None) -> AuditResult:
    """Audit the proof of Theorem 1 for ``config`` (see the module notes).

    Parameters
    ----------
    config, model, verification
        The configuration, its model and its :func:`~rnpid_verify.verify.certify.verify`
        result (q_e, Ω and the constants' rigorous upper bounds are taken from it).
    samples : int
        Points of Ω (and states over it) per sampled check.
    seed : int
        Seed of every sample.
    simulations : sequence of SimResult, optional
        Trajectories along which V is checked. Default: the audit simulates the RN-PID loop
        (20)/(21) for 30 s from the configured initial state, saturation off and on
        (``thorough`` adds four more initial states in Ω, saturation off).
    thorough : bool
        Four times the samples and more local starts, the rigorous (branch-and-bound)
        version of the α-corrected (33), and the extra simulations.
    qd_max : float
        |q̇_i| ≤ qd_max [rad/s] in the sampled checks of (40)-(42).
    varpi_max : float, optional
        |ϖ_i| ≤ varpi_max in the sampled checks of U (default 2 max ε_I, or 10 for ε_I = ∞).

    Returns
    -------
    AuditResult
    """
    if samples < 16:
        raise ValueError(f"samples must be at least 16, got {samples}")
    if qd_max <= 0:
        raise ValueError(f"qd_max must be positive, got {qd_max}")
    t0 = time.perf_counter()
    if thorough:
        samples *= 4
    ctx = AuditContext.create(config, model, verification, samples=samples, seed=seed,
                              starts=16 if thorough else 6, thorough=thorough, qd_max=qd_max,
                              varpi_max=varpi_max)
    findings, cex, viol, seconds = run_checks(ctx, simulations)
    seconds["total"] = time.perf_counter() - t0
    settings = {"samples": samples, "seed": seed, "thorough": thorough, "qd_max": qd_max,
                "varpi_max": float(ctx.varpi_max), "local_starts": ctx.starts,
                "scheme": "rnpid (20)/(21)", "saturation": False,
                "path_integral": "straight joint-space segment from q_e, composite "
                                 f"Gauss-Legendre ({ctx.quadrature})",
                "recheck": "mpmath, 50 significant digits",
                "q_e": None if ctx.setup is None else [float(v) for v in ctx.setup.q_e]}
    return AuditResult(tuple(findings), summary(findings), tuple(cex), tuple(viol),
                       settings, seconds)
