"""Benchmark of the simulation part (issue 4): the paper's Case 1 with LuGre friction, 20 s.

Two runs, each with the tool's integrator and with a careful SciPy ``solve_ivp``
implementation of the same closed loop at the same tolerances (config rtol/atol):

1. deterministic: friction on, no disturbance or noise (the tool: CVODES over the output
   grid);
2. sampled: friction, τ_d and measurement noise at 1 kHz (the tool: one Rodas4 step per hold
   interval; also timed: the tool's error-controlled CVODES restarted per interval).

The SciPy side uses the same closed-loop right-hand side (the CasADi function of
``rnpid_verify.sim.closed_loop``, evaluated numerically) and its exact CasADi-generated
Jacobian; Radau and LSODA; for the sampled run one ``solve_ivp`` call per hold interval.
It checks that the trajectories agree and prints the wall-time ratios. Run:

    python benchmarks/bench_sim.py [--quick]

(``--quick`` limits the SciPy per-sample runs to the first 2 s and scales their time by 10.)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rnpid_verify.config import load_config  # noqa: E402
from rnpid_verify.derivations.model import build_model  # noqa: E402
from rnpid_verify.sim import PlantSwitches, SimOptions, build_closed_loop, simulate  # noqa: E402
from rnpid_verify.sim.closed_loop import initial_state  # noqa: E402

SCHEME = "rnpid_simplified"   # Sch.-A of Section 4
# Agreement limits on max |Δq| [rad]. Deterministic: both sides are error-controlled at the
# same tolerances and agree to ~1e-7. Sampled: two error-controlled codes (SciPy, CVODES per
# interval) already differ by ~2e-6 here (stick-slip amplifies tolerance-level differences),
# and the fixed-step Rodas4 path by ~6e-6; 1e-5 rad is 1/10 of the simulated q noise (1e-4).
AGREE_DETERMINISTIC = 1e-6
AGREE_SAMPLED = 1e-5


class ScipyModel:
    """The closed loop's RHS f(ξ, u) and Jacobian ∂f/∂ξ as fast NumPy callables."""

    def __init__(self, loop):
        xi, u = ca.SX.sym("xi", loop.nx), ca.SX.sym("u", loop.nu)
        f = loop.ode(xi, u)
        self.f = ca.Function("f", [xi, u], [f])
        self.J = ca.Function("J", [xi, u], [ca.densify(ca.jacobian(f, xi))])
        self.u = np.zeros(loop.nu)

    def rhs(self, t, y):
        return self.f(y, self.u).full().ravel()

    def jac(self, t, y):
        return self.J(y, self.u).full()


def scipy_continuous(sm: ScipyModel, xi0, t_out, method, rtol, atol):
    start = time.perf_counter()
    sol = solve_ivp(sm.rhs, (t_out[0], t_out[-1]), xi0, method=method, t_eval=t_out,
                    jac=sm.jac, rtol=rtol, atol=atol)
    wall = time.perf_counter() - start
    return sol.y, wall, sol.nfev, sol.status


def scipy_sampled(sm: ScipyModel, xi0, t_grid, U, method, rtol, atol, n_intervals):
    start = time.perf_counter()
    y = np.asarray(xi0, dtype=float)
    out = [y]
    nfev = 0
    for k in range(n_intervals):
        sm.u = U[:, k]
        sol = solve_ivp(sm.rhs, (t_grid[k], t_grid[k + 1]), y, method=method, jac=sm.jac,
                        rtol=rtol, atol=atol)
        if sol.status != 0:
            raise RuntimeError(f"SciPy {method} failed at interval {k}: {sol.message}")
        y = sol.y[:, -1]
        nfev += sol.nfev
        out.append(y)
    wall = time.perf_counter() - start
    return np.array(out).T, wall, nfev


def timed(fn, repeat=3):
    best, res = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = fn()
        best = min(best, time.perf_counter() - t0)
    return res, best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    config = load_config(ROOT / "examples" / "paper_case1.toml")
    model = build_model(config)
    sim = config.simulation
    rtol, atol = sim.rtol, sim.atol
    print(f"Case 1, {SCHEME}, t_final = {sim.t_final} s, rtol = {rtol:g}, atol = {atol:g}")

    # 1. deterministic -------------------------------------------------------------------
    sw = PlantSwitches(friction=True)
    t0 = time.perf_counter()
    simulate(model, config, SCHEME, switches=sw)                  # cold: builds CVODES
    cold = time.perf_counter() - t0
    res, warm = timed(lambda: simulate(model, config, SCHEME, switches=sw))
    loop = build_closed_loop(model, config, SCHEME, sw)
    xi0 = initial_state(model, config, loop)
    sm = ScipyModel(loop)
    print("\n[deterministic, LuGre friction]")
    print(f"  tool (CVODES): {warm:.4f} s per run (integration {res.stats['wall_time']:.4f} s,"
          f" {res.stats['nsteps']} steps); first call incl. build {cold:.3f} s")
    best = np.inf
    ref = None
    for method in ("Radau", "LSODA"):
        y, wall, nfev, status = scipy_continuous(sm, xi0, res.t, method, rtol, atol)
        err = np.abs(y[:2].T - res.q).max() if status == 0 else np.nan
        print(f"  SciPy {method:6s}: {wall:8.3f} s, nfev {nfev}, status {status}, "
              f"max |Δq| vs tool {err:.2e} rad, ratio {wall / warm:7.1f}x")
        if method == "Radau":
            ratio_radau = wall / warm
            ref = y
        best = min(best, wall)
    agree_det = np.abs(ref[:2].T - res.q).max()
    ok = bool(agree_det < AGREE_DETERMINISTIC)
    print(f"  speed-up vs best SciPy: {best / warm:.1f}x (goal 5x); vs Radau: "
          f"{ratio_radau:.1f}x (goal 20x); agreement {agree_det:.2e} rad "
          f"(limit {AGREE_DETERMINISTIC:g}): {'agree' if ok else 'DISAGREE'}")

    # 2. sampled --------------------------------------------------------------------------
    print("\n[sampled: LuGre friction, τ_d and noise at 1 kHz]")
    t0 = time.perf_counter()
    simulate(model, config, SCHEME, "perturbed")                   # cold: JIT build
    cold = time.perf_counter() - t0
    resp, warm = timed(lambda: simulate(model, config, SCHEME, "perturbed"))
    resc, warm_c = timed(lambda: simulate(model, config, SCHEME, "perturbed",
                                          options=SimOptions(sampled_method="cvodes")), 1)
    print(f"  tool (Rodas4, jit={resp.stats['jit']}): {warm:.4f} s per run (integration "
          f"{resp.stats['wall_time']:.4f} s); first call incl. build {cold:.3f} s")
    print(f"  tool (CVODES per interval): {warm_c:.3f} s; max |Δq| Rodas4 vs CVODES "
          f"{np.abs(resp.q - resc.q).max():.2e} rad")
    loop_p = build_closed_loop(model, config, SCHEME, PlantSwitches.for_scenario("perturbed"))
    from rnpid_verify.sim.signals import generate_inputs
    grid = resp.t
    U = generate_inputs(config, grid[:-1], resp.seed, disturbance=True, noise=True).stacked()
    smp = ScipyModel(loop_p)
    n_int = grid.size - 1
    if args.quick:
        n_int = n_int // 10
    best = np.inf
    worst = 0.0
    for method in ("Radau", "LSODA"):
        y, wall, nfev = scipy_sampled(smp, xi0, grid, U, method, rtol, atol, n_int)
        wall_full = wall * (grid.size - 1) / n_int
        err = np.abs(y[:2].T - resc.q[:n_int + 1]).max()
        err_r = np.abs(y[:2].T - resp.q[:n_int + 1]).max()
        print(f"  SciPy {method:6s} per interval: {wall_full:8.2f} s"
              f"{' (extrapolated)' if args.quick else ''}, nfev {nfev}, max |Δq| vs tool "
              f"CVODES {err:.2e}, vs tool Rodas4 {err_r:.2e} rad, ratio {wall_full / warm:.0f}x")
        best = min(best, wall_full)
        worst = max(worst, err_r)
    ok_s = bool(worst < AGREE_SAMPLED)
    print(f"  speed-up vs best SciPy: {best / warm:.0f}x (goal 20x); tool run "
          f"{warm:.3f} s (goal < 0.2 s); agreement {worst:.2e} rad (limit "
          f"{AGREE_SAMPLED:g}): {'agree' if ok_s else 'DISAGREE'}")
    return 0 if ok and ok_s else 1


if __name__ == "__main__":
    raise SystemExit(main())
