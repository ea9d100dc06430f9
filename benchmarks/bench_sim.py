"""Benchmark of the simulation part against honest baselines: the paper's Case 1, Sch.-A
(46) with LuGre friction (56), 20 s, at the config's rtol/atol and output grid.

Baselines, none of which calls the tool's code while it integrates:

* SciPy ``solve_ivp`` (LSODA, BDF, Radau) on a plain-NumPy right-hand side of the same closed
  loop with its analytic Jacobian (:class:`NumpyClosedLoop`: the smooth parts lambdified from
  the model's SymPy matrices, saturation (17), the shaping functions and LuGre written out
  with their derivatives). Before any timing it is checked against the tool's CasADi
  right-hand side and exact Jacobian at random states.
* plain CasADi: ``integrator("cvodes", ...)`` on the tool's closed-loop ODE over the output
  grid (the same tolerances), the result converted to NumPy as a user would.

Two runs:

1. deterministic: friction on, no disturbance or noise (the tool: CVODES over the output
   grid); every wall time is the median of 3;
2. sampled: friction, τ_d and measurement noise at 1 kHz (the tool: one Rodas4 step per hold
   interval, and its error-controlled CVODES restarted per interval). The baselines restart
   per hold interval too: SciPy with one ``solve_ivp`` call per interval, CasADi with one
   CVODES call per interval chained by ``mapaccum``. The SciPy runs cover the first
   ``--sampled-seconds`` (default 5 s; 20 s takes ~4 min) and their time is scaled to the
   whole run (marked "extrapolated"). Their cost per interval grows along the run: scaled
   from 5 s they came out 20-30 % below one measured 20 s run (on a busier machine), scaled
   from 0.5 s up to 3x below.

Run:

    python benchmarks/bench_sim.py [--quick] [--sampled-seconds S]

(``--quick``: one repetition of each timing and SciPy sampled runs over 0.5 s.)
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rnpid_verify.config import load_config  # noqa: E402
from rnpid_verify.derivations.model import build_model  # noqa: E402
from rnpid_verify.sim import (  # noqa: E402
    ControllerSpec,
    PlantSwitches,
    SimOptions,
    build_closed_loop,
    simulate,
)
from rnpid_verify.sim.closed_loop import initial_state  # noqa: E402
from rnpid_verify.sim.lugre import bristle_scale  # noqa: E402
from rnpid_verify.sim.signals import generate_inputs  # noqa: E402

SCHEME = "rnpid_simplified"   # Sch.-A of Section 4, the law (46)
SCIPY_METHODS = ("LSODA", "BDF", "Radau")
# The NumPy right-hand side must match the tool's to this, relative to the largest entry of
# its block of ξ̇ (q̇, q̈, ẇ, dz̄/dt). Both evaluate the same formulas in double precision in a
# different order and agree to ~1e-15 per block; an entry of q̈ that is small by cancellation
# (τ_app − h − τ_f) agrees to ~1e-13 relative to itself, hence no entry-wise test.
RHS_MATCH = 1e-12
# The analytic Jacobian against CasADi's exact one, relative to the largest entry of each
# block of rows (~1e-15 measured; looser because a derivative has more terms to round).
JACOBIAN_MATCH = 1e-10
# Agreement limits on max |Δq| [rad]. Deterministic: all error-controlled codes at the same
# tolerances agree with the tool to ~1e-7. Sampled: stick-slip amplifies tolerance-level
# differences (two error-controlled codes differ by ~2e-6) and the fixed-step Rodas4 path
# differs by ~6e-6; 1e-5 rad is 1/10 of the simulated q noise (1e-4).
AGREE_DETERMINISTIC = 1e-6
AGREE_SAMPLED = 1e-5


class NumpyClosedLoop:
    """ξ̇ = f(ξ, u) and ∂f/∂ξ of the closed loop of (46), (17), (47), (56) in plain NumPy.

    Same state ξ = [q, q̇, w, z̄] and input u = [τ_d, n_q, n_q̇, n_x] as
    :mod:`rnpid_verify.sim.closed_loop` (held in ``self.u``). x(q), J(q), Ĵ(q_m), M(q),
    h = C(q, q̇) q̇ + g(q) and their partial derivatives are lambdified (scalar ``math``
    code) from the model's SymPy matrices; the rest is written out with its derivative:

        τ_cmd = −K_v q̇_m − Ĵᵀ(q_m) (K_p x̃_m + K_I s_I(w)),   τ_app = sat(τ_cmd)   (46), (17)
        ẇ = Ĵ(q_m) q̇_m + α s(x̃_m)                                                (21)
        M(q) q̈ = τ_app + τ_d − h − τ_f,   τ_f, ż of LuGre per joint               (56)
    """

    def __init__(self, model, config, loop):
        spec = ControllerSpec.from_config(config, SCHEME)
        if (spec.proportional, spec.anti_windup, spec.gravity_scale) != ("linear", "none",
                                                                         None):
            raise ValueError("NumpyClosedLoop implements the law (46) only")
        if spec.s.shape != "saturation" or spec.s_I.shape != "saturation":
            raise ValueError("NumpyClosedLoop implements saturation shaping only")
        self.n = n = model.n
        self.friction = loop.switches.friction
        self.nx = loop.nx
        self.u = np.zeros(4 * n)
        self.K_p, self.K_v, self.K_I = (np.array(m) for m in (spec.K_p, spec.K_v, spec.K_I))
        self.alpha, self.tau_max, self.x_d = spec.alpha, np.array(spec.tau_max), np.array(
            spec.x_d)
        self.rho, self.eps = np.array(spec.s.rho), np.array(spec.s.eps)
        self.rho_I, self.eps_I = np.array(spec.s_I.rho), np.array(spec.s_I.eps)
        self.lugre, self.zscale = loop.lugre, bristle_scale(loop.lugre)
        q, qd = model.q, model.qd
        qm = sp.symbols(f"qm1:{n + 1}", real=True)
        Jh = model.Jhat.subs(dict(zip(q, qm)), simultaneous=True)
        h = model.C * sp.Matrix(qd) + model.g
        values = [model.x, Jh, model.M, h]
        # ∂Ĵ_ij/∂q_m,k and ∂M_ij/∂q_k, flattened in (i, j, k) order
        dJh = [sp.diff(Jh[i, j], s) for i in range(n) for j in range(n) for s in qm]
        dM = [sp.diff(model.M[i, j], s) for i in range(n) for j in range(n) for s in q]
        derivatives = [model.J, dJh, dM, h.jacobian(q), h.jacobian(qd)]
        args = list(q) + list(qm) + list(qd)
        self._values = sp.lambdify(args, [e for m in values for e in m], "math", cse=True)
        self._all = sp.lambdify(args, [e for m in values + derivatives for e in m], "math",
                                cse=True)
        shapes = [(n,), (n, n), (n, n), (n,), (n, n), (n, n, n), (n, n, n), (n, n), (n, n)]
        ends = np.cumsum([int(np.prod(s)) for s in shapes])
        self._blocks = [(slice(end - int(np.prod(s)), end), s) for end, s in zip(ends, shapes)]

    def _parts(self, xi, with_derivatives: bool) -> dict:
        n, u = self.n, self.u
        q, qd, w = xi[:n], xi[n:2 * n], xi[2 * n:3 * n]
        qm, qdm = q + u[n:2 * n], qd + u[2 * n:3 * n]
        fn = self._all if with_derivatives else self._values
        flat = np.array(fn(*q.tolist(), *qm.tolist(), *qd.tolist()))
        x, Jh, M, h = (flat[s].reshape(shape) for s, shape in self._blocks[:4])
        e = x + u[3 * n:] - self.x_d
        a = self.K_p @ e + self.K_I @ (self.rho_I * np.minimum(np.maximum(w, -self.eps_I),
                                                               self.eps_I))
        tau_cmd = -self.K_v @ qdm - Jh.T @ a
        tau_app = np.minimum(np.maximum(tau_cmd, -self.tau_max), self.tau_max)
        w_dot = Jh @ qdm + self.alpha * self.rho * np.minimum(np.maximum(e, -self.eps),
                                                              self.eps)
        r = tau_app + u[:n] - h
        p = dict(q=q, qd=qd, w=w, qdm=qdm, e=e, a=a, tau_cmd=tau_cmd, Jh=Jh, M=M, w_dot=w_dot)
        if self.friction:
            lg, v = self.lugre, qd
            z = self.zscale * xi[3 * n:]
            level = lg.f_c + (lg.f_s - lg.f_c) * np.exp(-(v / lg.v_s) ** 2)     # σ0 h(v)
            z_dot = v - lg.sigma0 * np.abs(v) * z / level
            r = r - (lg.sigma0 * z + lg.sigma1 * z_dot + lg.sigma2 * v)           # − τ_f
            p.update(z=z, z_dot=z_dot, level=level)
        p["qdd"] = _solve(M, r)
        if with_derivatives:
            p.update((name, flat[s].reshape(shape)) for name, (s, shape) in
                     zip(("J", "dJh", "dM", "dh_dq", "dh_dqd"), self._blocks[4:]))
        return p

    def rhs(self, t, xi):
        p = self._parts(xi, False)
        rates = [p["qd"], p["qdd"], p["w_dot"]]
        if self.friction:
            rates.append(p["z_dot"] / self.zscale)
        return np.concatenate(rates)

    def jac(self, t, xi):
        n, p, lg = self.n, self._parts(xi, True), self.lugre
        eye = np.eye(n)
        inside = (np.abs(p["tau_cmd"]) < self.tau_max).astype(float)[:, None]  # ∂ sat
        slope_s = self.rho * (np.abs(p["e"]) < self.eps)
        slope_sI = self.rho_I * (np.abs(p["w"]) < self.eps_I)
        Jh, J, M = p["Jh"], p["J"], p["M"]
        # τ_cmd: ∂/∂q through Ĵ(q_m) and x(q), ∂/∂q̇ = −K_v, ∂/∂w through s_I
        dtau_dq = -np.einsum("jik,j->ik", p["dJh"], p["a"]) - Jh.T @ self.K_p @ J
        dtau_dw = -Jh.T @ self.K_I @ np.diag(slope_sI)
        dwdot_dq = np.einsum("ijk,j->ik", p["dJh"], p["qdm"]) + self.alpha * slope_s[:, None] * J
        # r = τ_app + τ_d − h − τ_f and q̈ = M⁻¹ r: ∂q̈ = M⁻¹ (∂r − (∂M/∂q_k) q̈)
        dr_dq = inside * dtau_dq - p["dh_dq"] - np.einsum("ijk,j->ik", p["dM"], p["qdd"])
        dr_dqd = inside * -self.K_v - p["dh_dqd"]
        dr_dw = inside * dtau_dw
        out = np.zeros((self.nx, self.nx))
        out[:n, n:2 * n] = eye
        out[2 * n:3 * n, :n] = dwdot_dq
        out[2 * n:3 * n, n:2 * n] = Jh
        if self.friction:
            v, z, level = p["qd"], p["z"], p["level"]
            dlevel = (level - lg.f_c) * (-2.0 * v / lg.v_s ** 2)
            dzdot_dv = 1.0 - lg.sigma0 * z * (np.sign(v) * level - np.abs(v) * dlevel) / level**2
            dzdot_dz = -lg.sigma0 * np.abs(v) / level
            dr_dqd = dr_dqd - np.diag(lg.sigma1 * dzdot_dv + lg.sigma2)
            dr_dzbar = -np.diag((lg.sigma0 + lg.sigma1 * dzdot_dz) * self.zscale)
            out[n:2 * n, 3 * n:] = _solve(M, dr_dzbar)
            out[3 * n:, n:2 * n] = np.diag(dzdot_dv / self.zscale)
            out[3 * n:, 3 * n:] = np.diag(dzdot_dz)
        out[n:2 * n, :3 * n] = _solve(M, np.hstack([dr_dq, dr_dqd, dr_dw]))
        return out


def _solve(M: np.ndarray, r: np.ndarray) -> np.ndarray:
    """M⁻¹ r: Cramer's rule for 2 × 2 (5x faster than ``np.linalg.solve`` there)."""
    if M.shape == (2, 2):
        det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
        inv = np.array([[M[1, 1], -M[0, 1]], [-M[1, 0], M[0, 0]]]) / det
        return inv @ r
    return np.linalg.solve(M, r)


def check_against_tool(npl: NumpyClosedLoop, loop, config, rng, count: int = 200
                       ) -> tuple[float, float]:
    """Largest block-relative differences of f and ∂f/∂ξ from the tool's at random states:
    q in the workspace box, |q̇| ≤ 4 rad/s and |w| ≤ 6 (both sides of the actuator limit
    and of ε_I), |z̄| ≤ 1, the inputs at the scale of the configured signals."""
    xi_s, u_s = ca.SX.sym("xi", loop.nx), ca.SX.sym("u", loop.nu)
    f = loop.ode(xi_s, u_s)
    tool_f = ca.Function("f", [xi_s, u_s], [f])
    tool_J = ca.Function("J", [xi_s, u_s], [ca.densify(ca.jacobian(f, xi_s))])
    n, blocks = npl.n, range(0, loop.nx, npl.n)
    q_lo, q_hi = config.workspace.q_lower, config.workspace.q_upper
    worst_f = worst_J = 0.0
    for _ in range(count):
        xi = np.concatenate([rng.uniform(q_lo, q_hi), rng.uniform(-2, 2, n),
                             rng.uniform(-6, 6, n), rng.uniform(-1, 1, loop.nx - 3 * n)])
        u = np.concatenate([rng.normal(0, 1, n), rng.normal(0, 1e-4, n),
                            rng.normal(0, 1e-3, n), rng.normal(0, 1e-4, n)])
        npl.u = u if (loop.switches.disturbance or loop.switches.noise) else np.zeros(4 * n)
        f_ref = tool_f(xi, npl.u).full().ravel()
        J_ref = tool_J(xi, npl.u).full()
        f_np, J_np = npl.rhs(0.0, xi), npl.jac(0.0, xi)
        for b in blocks:
            rows = slice(b, b + n)
            worst_f = max(worst_f, np.abs(f_np[rows] - f_ref[rows]).max()
                          / max(np.abs(f_ref[rows]).max(), 1e-300))
            scale = max(np.abs(J_ref[rows]).max(), 1e-300)
            worst_J = max(worst_J, np.abs(J_np[rows] - J_ref[rows]).max() / scale)
    npl.u = np.zeros(4 * n)
    return worst_f, worst_J


def timed(fn, repeat: int):
    """(last result, median wall time) of ``repeat`` calls of ``fn``."""
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = fn()
        walls.append(time.perf_counter() - t0)
    return res, statistics.median(walls)


def plain_cvodes(loop, t_out, rtol, atol) -> ca.Function:
    """CVODES on the tool's closed-loop ODE over the output grid, with CasADi's defaults."""
    xi, u = ca.SX.sym("xi", loop.nx), ca.SX.sym("u", loop.nu)
    dae = {"x": xi, "p": u, "ode": loop.ode(xi, u)}
    return ca.integrator("plain_cvodes", "cvodes", dae, t_out[0], list(t_out[1:]),
                         {"abstol": atol, "reltol": rtol})


def plain_cvodes_per_interval(loop, h, count, rtol, atol) -> ca.Function:
    """CVODES over one hold interval of length h, chained over ``count`` intervals."""
    xi, u = ca.SX.sym("xi", loop.nx), ca.SX.sym("u", loop.nu)
    dae = {"x": xi, "p": u, "ode": loop.ode(xi, u)}
    step = ca.integrator("plain_cvodes_step", "cvodes", dae, 0.0, h,
                         {"abstol": atol, "reltol": rtol})
    return step.mapaccum("plain_cvodes_run", count)


def scipy_continuous(npl, xi0, t_out, method, rtol, atol):
    sol = solve_ivp(npl.rhs, (t_out[0], t_out[-1]), xi0, method=method, t_eval=t_out,
                    jac=npl.jac, rtol=rtol, atol=atol)
    return sol


def scipy_sampled(npl, xi0, t_grid, U, method, rtol, atol, n_intervals):
    y = np.asarray(xi0, dtype=float)
    out = [y]
    nfev = 0
    for k in range(n_intervals):
        npl.u = U[:, k]
        sol = solve_ivp(npl.rhs, (t_grid[k], t_grid[k + 1]), y, method=method, jac=npl.jac,
                        rtol=rtol, atol=atol)
        if sol.status != 0:
            raise RuntimeError(f"SciPy {method} failed at interval {k}: {sol.message}")
        y = sol.y[:, -1]
        nfev += sol.nfev
        out.append(y)
    npl.u = np.zeros_like(npl.u)
    return np.array(out).T, nfev


def max_dq(q_a: np.ndarray, q_b: np.ndarray) -> float:
    """max |Δq| over the common points of two (k, n) trajectories."""
    k = min(q_a.shape[0], q_b.shape[0])
    return float(np.abs(q_a[:k] - q_b[:k]).max())


def line(name: str, wall: float, tool: float, dq: float, extra: str = "") -> str:
    return (f"  {name:28s} {wall:9.4f} s   tool/baseline {tool / wall:7.4f}   "
            f"(baseline/tool {wall / tool:6.1f}x)   max |Δq| vs tool {dq:.2e} rad{extra}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="one repetition per timing, sampled SciPy runs over 0.5 s")
    ap.add_argument("--sampled-seconds", type=float, default=None,
                    help="simulated seconds of the per-interval SciPy runs (default 5, "
                         "0.5 with --quick)")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else 3
    sampled_seconds = args.sampled_seconds or (0.5 if args.quick else 5.0)
    config = load_config(ROOT / "examples" / "paper_case1.toml")
    model = build_model(config)
    sim = config.simulation
    rtol, atol = sim.rtol, sim.atol
    print(f"Case 1, {SCHEME}, t_final = {sim.t_final} s, dt_output = {sim.dt_output} s, "
          f"rtol = {rtol:g}, atol = {atol:g}; times are medians of {repeat}")
    ok = True

    # 1. deterministic -------------------------------------------------------------------
    sw = PlantSwitches(friction=True)
    loop = build_closed_loop(model, config, SCHEME, sw)
    xi0 = initial_state(model, config, loop)
    npl = NumpyClosedLoop(model, config, loop)
    err_f, err_J = check_against_tool(npl, loop, config, np.random.default_rng(1))
    assert err_f < RHS_MATCH, f"NumPy RHS differs from the tool's by {err_f:.1e}"
    assert err_J < JACOBIAN_MATCH, f"NumPy Jacobian differs from the tool's by {err_J:.1e}"
    print("\n[deterministic, LuGre friction]")
    print(f"  NumPy closed loop vs tool at 200 random states: RHS {err_f:.1e}, Jacobian "
          f"{err_J:.1e} (relative to each block; limits {RHS_MATCH:g}, {JACOBIAN_MATCH:g})")
    t0 = time.perf_counter()
    simulate(model, config, SCHEME, switches=sw)                  # cold: builds CVODES
    cold = time.perf_counter() - t0
    res, tool = timed(lambda: simulate(model, config, SCHEME, switches=sw), repeat)
    integration = res.stats["wall_time"]
    print(f"  tool simulate (CVODES)       {tool:9.4f} s   (integration {integration:.4f} s, "
          f"{res.stats['nsteps']} steps; the rest {tool - integration:.4f} s: outputs, "
          f"metrics, setup; first call incl. build {cold:.3f} s)")
    t_out = res.t
    t0 = time.perf_counter()
    F = plain_cvodes(loop, t_out, rtol, atol)
    build = time.perf_counter() - t0
    zeros = np.zeros(loop.nu)
    y_c, wall = timed(lambda: F(x0=xi0, p=zeros)["xf"].full(), repeat)
    dq = max_dq(y_c[:2].T, res.q[1:])
    ok &= dq < AGREE_DETERMINISTIC
    print(line("plain CasADi cvodes", wall, tool, dq,
               f", {int(F.stats()['nsteps'])} steps (build {build:.3f} s, not timed)"))
    for method in SCIPY_METHODS:
        sol, wall = timed(lambda m=method: scipy_continuous(npl, xi0, t_out, m, rtol, atol),
                          repeat)
        if sol.status != 0:
            print(f"  SciPy {method}: failed ({sol.message})")
            ok = False
            continue
        dq = max_dq(sol.y[:2].T, res.q)
        ok &= dq < AGREE_DETERMINISTIC
        print(line(f"SciPy {method} (NumPy RHS)", wall, tool, dq,
                   f", nfev {sol.nfev}, njev {sol.njev}"))

    # 2. sampled --------------------------------------------------------------------------
    print("\n[sampled: LuGre friction, τ_d and noise at 1 kHz]")
    sw_p = PlantSwitches.for_scenario("perturbed")
    t0 = time.perf_counter()
    simulate(model, config, SCHEME, "perturbed")                   # cold: JIT build
    cold = time.perf_counter() - t0
    resp, tool = timed(lambda: simulate(model, config, SCHEME, "perturbed"), repeat)
    resc, tool_c = timed(lambda: simulate(model, config, SCHEME, "perturbed",
                                          options=SimOptions(sampled_method="cvodes")), 1)
    print(f"  tool simulate (Rodas4, jit={resp.stats['jit']}) {tool:9.4f} s   (integration "
          f"{resp.stats['wall_time']:.4f} s; first call incl. build {cold:.3f} s)")
    print(f"  tool simulate (CVODES per interval) {tool_c:.3f} s (one run); max |Δq| Rodas4 "
          f"vs CVODES {max_dq(resp.q, resc.q):.2e} rad")
    loop_p = build_closed_loop(model, config, SCHEME, sw_p)
    grid = resp.t
    h = np.diff(grid)
    rates = (sim.disturbance.sample_rate, sim.noise.sample_rate)
    assert all(abs(r * sim.dt_output - 1) < 1e-12 for r in rates) and np.ptp(h) < 1e-12, \
        "the baselines assume one hold interval per output interval"
    U = generate_inputs(config, grid[:-1], resp.seed, disturbance=True, noise=True).stacked()
    npl_p = NumpyClosedLoop(model, config, loop_p)
    err_f, err_J = check_against_tool(npl_p, loop_p, config, np.random.default_rng(2))
    assert err_f < RHS_MATCH and err_J < JACOBIAN_MATCH, (err_f, err_J)
    print(f"  NumPy closed loop (with u) vs tool: RHS {err_f:.1e}, Jacobian {err_J:.1e}")
    acc = plain_cvodes_per_interval(loop_p, float(h[0]), h.size, rtol, atol)
    y_c, wall = timed(lambda: acc(x0=xi0, p=U)["xf"].full(), repeat)
    dq = max_dq(y_c[:2].T, resp.q[1:])
    dq_c = max_dq(y_c[:2].T, resc.q[1:])
    ok &= dq < AGREE_SAMPLED
    print(line("plain CasADi cvodes/interval", wall, tool, dq,
               f" (vs tool CVODES {dq_c:.2e})"))
    n_int = min(h.size, int(round(sampled_seconds / h[0])))
    scale = h.size / n_int
    for method in SCIPY_METHODS:
        (y, nfev), wall = timed(lambda m=method: scipy_sampled(npl_p, xi0, grid, U, m, rtol,
                                                             atol, n_int), 1)
        wall_full = wall * scale
        dq = max_dq(y[:2].T, resp.q)
        dq_c = max_dq(y[:2].T, resc.q)
        ok &= dq < AGREE_SAMPLED
        note = (f" (time extrapolated from, Δq over, the first {n_int * h[0]:g} s)"
                if scale > 1 else "")
        print(line(f"SciPy {method}/interval", wall_full, tool, dq,
                   f" (vs tool CVODES {dq_c:.2e}), nfev {nfev}{note}"))
    print(f"\nall trajectories agree with the tool's (limits {AGREE_DETERMINISTIC:g} / "
          f"{AGREE_SAMPLED:g} rad): {'yes' if ok else 'NO'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
