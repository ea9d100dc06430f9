"""(33) over a map: the affine structure in the gains and its refinement by branch and bound.

For saturation with ``verify.T_s_set = "decoupled"``, write K_p = a·K̂_p, K_v = b·K̂_v,
ρ = r·ρ̂ and T̂ = diag(ρ̂). The matrix of (33) (:func:`rnpid_verify.theorem1.q33_combine`) is
then Q = r[aP̂ + κbŴ(q) − μ̄T̂ − α²rĜ(q)] with the parts P̂ = sym(K̂_pT̂),
Ŵ = sym(Ĵ⁻ᵀK̂_vĴ⁻¹T̂), Ĝ = T̂Ĵ⁻ᵀMĴ⁻¹T̂ of :func:`rnpid_verify.theorem1.q33_parts`, so

    inf_q λ_min(Q/r) ≥ λ_min(aP̂ − μ̄T̂) + κb·φ(α²r/(κb)),  φ(t) = inf_Ω λ_min(Ŵ − tĜ),

exact when aP̂ − μ̄T̂ is a multiple of I (scalar K_p and ρ). φ is concave and non-increasing
in t (Ĝ ⪰ 0 once λ_m{M} > 0 is proved): rigorous lower bounds of it come from
φ(0) ≥ λ_min(K̂_v)/sup‖Ĵ‖² (ρ̂ = 1) and sup λ_max(Ĝ) (Weyl), and from branch and bound at a
few t (chords between them); upper bounds from witness pairs (q, v) in Ω, vᵀ(Ŵ − tĜ)v
(affine in t). Every number is an outward-rounded :class:`~rnpid_verify.verify.interval.
Interval`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sympy as sp
from flint import arb

from .. import theorem1 as t1
from ..derivations.codegen import to_arb, to_numpy
from ..derivations.model import exact
from ..derivations.quantities import Quantities
from ..verify.boxes import point_balls
from ..verify.enclosure import SymmetricMatrixFunction
from ..verify.interval import Interval
from ..verify.rigorous_linalg import lambda_min_lower

__all__ = ["Shape33", "Affine33", "spread_picks", "rayleigh", "ball_rows", "WITNESS_GRID"]

# The t of φ(t) in the compiled Ŵ − tĜ.
_T = sp.Symbol("t_phi", real=True)
# Samples of Ω per dimension for witness pairs of (33).
WITNESS_GRID = {1: 401, 2: 41, 3: 13}


def exact_matrix(A: np.ndarray) -> sp.Matrix:
    return sp.Matrix([[exact(v) for v in row] for row in np.asarray(A, float)])


def ball_rows(A: np.ndarray) -> list[list[arb]]:
    return [[arb(repr(float(x))) for x in row] for row in np.asarray(A, float)]


def rayleigh(A: list[list], v: np.ndarray) -> arb:
    """vᵀAv / vᵀv in ball arithmetic for a float vector v (A a list of lists of balls or
    floats)."""
    vb = [arb(float(x)) for x in v]
    n = len(vb)
    num = sum((vb[i] * (A[i][j] if isinstance(A[i][j], arb) else arb(float(A[i][j]))) * vb[j]
               for i in range(n) for j in range(n)), arb(0))
    return num / sum((x * x for x in vb), arb(0))


class Shape33:
    """Ŵ(q) and Ĝ(q) of (33) for K̂_v and T̂ = diag(ρ̂) (:func:`rnpid_verify.theorem1.
    q33_parts`), compiled for NumPy and ball arithmetic."""

    def __init__(self, quantities: Quantities, q, K_v_hat: np.ndarray, rho_hat: np.ndarray):
        T = sp.diag(*[exact(x) for x in rho_hat])
        n = T.rows
        KvJ = quantities.Jhat_invT * exact_matrix(K_v_hat) * quantities.Jhat_inv
        _, self.W, _, self.G = t1.q33_parts(sp.zeros(n), KvJ, T,
                                            quantities.Jhat_invT_M_Jhat_inv)
        self.q = q
        self._G_fn = None
        self._W_minus = None
        self._tri = [(i, j) for i in range(n) for j in range(i + 1)]
        self.W_np, self.G_np = to_numpy(q, self.W), to_numpy(q, self.G)
        self.W_arb = to_arb(q, [self.W[i, j] for i, j in self._tri])
        self.G_arb = to_arb(q, [self.G[i, j] for i, j in self._tri])

    @property
    def G_fn(self) -> SymmetricMatrixFunction:
        if self._G_fn is None:
            self._G_fn = SymmetricMatrixFunction(self.G, self.q)
        return self._G_fn

    def W_minus(self, t: float) -> SymmetricMatrixFunction:
        """Ŵ − tĜ, for the branch and bound of φ(t) (t a parameter of one compiled
        function)."""
        if self._W_minus is None:
            self._W_minus = self.W - _T * self.G
        return SymmetricMatrixFunction(self._W_minus, self.q, {_T: float(t)})

    def values(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ŵ and Ĝ at the rows of Z, arrays (N, n, n)."""
        n = self.W.rows
        with np.errstate(all="ignore"):
            W = np.broadcast_to(self.W_np(*Z.T), (n, n, Z.shape[0]))
            G = np.broadcast_to(self.G_np(*Z.T), (n, n, Z.shape[0]))
        return np.moveaxis(W, -1, 0), np.moveaxis(G, -1, 0)

    def balls(self, z) -> tuple[list[list[arb]], list[list[arb]]]:
        n = self.W.rows
        pb = point_balls(z)
        out = []
        for f in (self.W_arb, self.G_arb):
            tri = f(*pb)
            full = [[arb(0)] * n for _ in range(n)]
            for k, (i, j) in enumerate(self._tri):
                full[i][j] = full[j][i] = tri[k]
            out.append(full)
        return out[0], out[1]


class Affine33:
    """(33), saturation and the decoupled reading, at fixed K̂_p, K̂_v, ρ̂ (see the module
    notes): the bounds of φ and of inf_q λ_min(Q/r) at every map point.

    ``run(kind, payloads)`` computes branch-and-bound answers ("g_sup": sup λ_max(Ĝ);
    "phi": φ(t), each a :class:`~.maps.BBAnswer`) through the map's executor."""

    def __init__(self, run, shape: Shape33, region, K_p_hat, K_v_hat, rho_hat,
                 sup_norm_Jhat_T: float | None, lam_min_M_positive: bool):
        self.run, self.shape, self.region = run, shape, region
        n = len(rho_hat)
        self.Kp, self.Kv, self.rho = (np.asarray(K_p_hat, float), np.asarray(K_v_hat, float),
                                      np.asarray(rho_hat, float))
        self.key_v = tuple(tuple(float(x) for x in row) for row in self.Kv)
        self.key_r = tuple(float(x) for x in self.rho)
        self.key_p = tuple(tuple(float(x) for x in row) for row in self.Kp)
        T = np.diag(self.rho)
        P, _, _, _ = t1.q33_parts(self.Kp, np.zeros((n, n)), T, np.zeros((n, n)))
        self.P = P
        self.scalar = bool(np.array_equal(self.Kp, np.eye(n)) and np.all(self.rho == 1.0))
        self.diagonal = bool(np.count_nonzero(P - np.diag(np.diag(P))) == 0)
        self.lam_min_M_pos = lam_min_M_positive
        # sup λ_max(Ĝ): one branch and bound (fast: Ĝ has an isolated maximiser).
        (g,) = run("g_sup", [(self.key_v, self.key_r)])
        self.g_up = Interval(np.inf if g.bound is None else g.bound)
        # φ(0) = inf λ_min(Ŵ): for ρ̂ = 1, Ŵ = Ĵ⁻ᵀK̂_vĴ⁻¹ ⪰ λ_min(K̂_v)/‖Ĵ‖² I, from the
        # constant sup‖Ĵᵀ‖; otherwise one branch and bound.
        self.points: dict[float, float] = {}
        self.witnesses: list[tuple[Interval, Interval, Interval, Interval]] = []
        if np.all(self.rho == 1.0):
            kv_lo = float(lambda_min_lower(ball_rows(self.Kv)))
            JT = sup_norm_Jhat_T
            w0 = (Interval(kv_lo) / (Interval(JT).sq() if JT is not None
                                     else Interval(np.nan))).lo
            self.points[0.0] = float(w0) if np.isfinite(w0) else -np.inf
        else:
            (w,) = run("phi", [(self.key_v, self.key_r, 0.0)])
            self.points[0.0] = -np.inf if w.bound is None else float(w.bound)
            self._add_witness_from(w, 0.0)
        self._add_witness_from(g, None)
        # the (33) λ_min of the constant part: exact per axis for diagonal P̂, Weyl otherwise
        self.P_diag = Interval.config(np.diag(P))
        self.T_diag = Interval.config(self.rho)
        self.P_lmin = Interval(Interval.config(float(lambda_min_lower(ball_rows(P)))).lo)
        self.runs = 0
        self._samples = None

    # -- witnesses ------------------------------------------------------------------------
    def coefficients(self, z: np.ndarray, v: np.ndarray
                     ) -> tuple[Interval, Interval, Interval, Interval]:
        """vᵀP̂v, vᵀT̂v, vᵀŴ(z)v, vᵀĜ(z)v over vᵀv, as intervals."""
        W, G = self.shape.balls(z)
        T = [[float(self.rho[i]) if i == j else 0.0 for j in range(len(v))]
             for i in range(len(v))]
        cW, cG = Interval.ball(rayleigh(W, v)), Interval.ball(rayleigh(G, v))
        cP = Interval.ball(rayleigh(self.P.tolist(), v)).widen()
        cT = Interval.ball(rayleigh(T, v)).widen()
        return cP, cT, cW, cG

    def _add_witness(self, z, v) -> None:
        z = np.asarray(z, float)
        if not self.region.contains_point(z):
            return
        v = np.asarray(v, float)
        if not np.all(np.isfinite(v)) or np.linalg.norm(v) == 0:
            return
        self.witnesses.append(self.coefficients(z, v))

    def _add_witness_from(self, res, t: float | None) -> None:
        if res.witness is None:
            return
        z = np.asarray(res.witness)
        W, G = self.shape.values(z[None, :])
        M = W[0] - (t or 0.0) * G[0] if t is not None else G[0]
        if not np.all(np.isfinite(M)):
            return
        w, V = np.linalg.eigh(M)
        self._add_witness(z, V[:, 0] if t is not None else V[:, -1])

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._samples is None:
            region = self.region
            k = WITNESS_GRID.get(region.dim, 9)
            axes = [np.linspace(lo, hi, k) for lo, hi in zip(region.box.lower,
                                                             region.box.upper)]
            Z = np.stack(np.meshgrid(*axes, indexing="ij")).reshape(region.dim, -1).T
            Z = Z[region.feasible_mask(Z)]
            W, G = self.shape.values(Z) if Z.shape[0] else (np.zeros((0, 1, 1)),) * 2
            ok = np.all(np.isfinite(W), axis=(1, 2)) & np.all(np.isfinite(G), axis=(1, 2))
            self._samples = (Z[ok], W[ok], G[ok])
        return self._samples

    def add_sample_witnesses(self, ts: np.ndarray, combos=()) -> None:
        """Witness pairs (q, v): the sampled minimiser of λ_min(Ŵ − tĜ) for each t (and of
        the full aP̂ − μ̄T̂ + b(Ŵ − tĜ) for a few (a, b, μ̄, t) when P̂, T̂ are not scalar)."""
        Z, W, G = self.samples()
        if Z.shape[0] == 0:
            return
        for t in ts:
            M = W - t * G
            ev, V = np.linalg.eigh(M)
            k = int(np.argmin(ev[:, 0]))
            self._add_witness(Z[k], V[k][:, 0])
        T = np.diag(self.rho)
        for a, b, mu, t in combos:
            M = a * self.P - mu * T + b * (W - t * G)
            ev, V = np.linalg.eigh(M)
            k = int(np.argmin(ev[:, 0]))
            self._add_witness(Z[k], V[k][:, 0])

    # -- φ ----------------------------------------------------------------------------------
    def add_phi(self, ts: Sequence[float]) -> None:
        ts = [float(t) for t in ts if float(t) not in self.points]
        if not ts:
            return
        res = self.run("phi", [(self.key_v, self.key_r, t) for t in ts])
        self.runs += len(ts)
        for t, r in zip(ts, res):
            self.points[t] = -np.inf if r.bound is None else float(r.bound)
            self._add_witness_from(r, t)

    def phi_lower(self, t: Interval) -> np.ndarray:
        """Rigorous lower bounds of φ over the intervals ``t`` (t > 0).

        With Ĝ ⪰ 0 (λ_m{M} > 0 proved) φ is non-increasing, so φ(t) ≥ φ(t.hi), bounded at
        the float point t.hi by the largest of: Weyl from the computed point t_j ≤ t.hi
        (φ(t_j) − (t − t_j) sup λ_max(Ĝ)), the chord to the next computed point t_{j+1}
        (φ is concave) and φ(t_{j+1}) (monotone). Without that proof only the Weyl bound
        from the left of t.lo, over the whole interval, is used."""
        ts = np.array(sorted(self.points))
        lows = np.array([self.points[x] for x in ts])
        if not self.lam_min_M_pos:
            j = np.clip(np.searchsorted(ts, t.lo, side="right") - 1, 0, len(ts) - 1)
            out = (Interval(lows[j]) - (t - ts[j]) * self.g_up).lo
            return np.where(np.isnan(out), -np.inf, out)
        x = t.hi
        j = np.clip(np.searchsorted(ts, x, side="right") - 1, 0, len(ts) - 1)
        tj, lj = ts[j], lows[j]
        best = (Interval(lj) - (Interval(x) - tj) * self.g_up).lo
        has_right = j + 1 < len(ts)
        jr = np.minimum(j + 1, len(ts) - 1)
        tr, lr = ts[jr], lows[jr]
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = (Interval(lr) - lj) / (Interval(tr) - tj)
            chord = (Interval(lj) + (Interval(x) - tj) * slope).lo
        chord = np.where(has_right & np.isfinite(lj) & np.isfinite(lr), chord, -np.inf)
        mono = np.where(has_right, lr, -np.inf)
        out = np.fmax(np.fmax(best, chord), mono)
        return np.where(np.isnan(out), -np.inf, out)

    def phi_upper(self, t: Interval) -> np.ndarray:
        """Upper bounds of φ over the intervals ``t``: min over the witness pairs of
        vᵀ(Ŵ(q) − tĜ(q))v (each an upper bound of λ_min at q, q ∈ Ω)."""
        if not self.witnesses:
            return np.full(np.shape(t.hi), np.inf)
        vals = [(cW - t * cG).hi for cP, cT, cW, cG in self.witnesses]
        return np.min(np.stack(np.broadcast_arrays(*vals)), axis=0)

    # -- the bounds of inf_q λ_min(Q/r) -------------------------------------------------------
    def bounds(self, a: Interval, b: Interval, mu_up: Interval, mu_lo: Interval, t: Interval
               ) -> tuple[np.ndarray, np.ndarray]:
        """Lower (rigorous constants) and upper (attained μ̄, witnesses) bounds of
        inf_Ω λ_min(Q/r) at every point; ``b`` is κ·b (the K_v term's weight) and t = α²r/b.
        The upper bound is Q = aP̂ + bŴ − μ̄T̂ − tbĜ (:func:`rnpid_verify.theorem1.
        q33_combine`) evaluated on the witness pairs."""
        phi_lo = self.phi_lower(t)
        if self.scalar:
            const_lo = (a - mu_up).lo
        elif self.diagonal:
            parts = [(a * Interval(self.P_diag.lo[i], self.P_diag.hi[i])
                      - mu_up * Interval(self.T_diag.lo[i], self.T_diag.hi[i])).lo
                     for i in range(len(self.rho))]
            const_lo = np.min(np.stack(np.broadcast_arrays(*parts)), axis=0)
        else:
            const_lo = (a * self.P_lmin - mu_up * Interval.config(float(np.max(self.rho)))).lo
        lower = (Interval(const_lo) + b * Interval(phi_lo)).lo
        if self.scalar:
            upper = ((a - mu_lo) + b * Interval(self.phi_upper(t))).hi
        elif self.witnesses:
            vals = [t1.q33_combine(a * cP, b * cW, cT, b * cG, mu_lo, t).hi
                    for cP, cT, cW, cG in self.witnesses]
            upper = np.min(np.stack(np.broadcast_arrays(*vals)), axis=0)
        else:
            upper = np.full(np.shape(lower), np.inf)
        return (np.where(np.isnan(lower), -np.inf, lower),
                np.where(np.isnan(upper), np.inf, upper))


def spread_picks(cand: np.ndarray, known: np.ndarray, k: int) -> np.ndarray:
    """Up to k of the candidate t (> 0), each the farthest in log t from the values of φ
    already known and from the earlier picks (the chords between known values are then
    as short as the budget allows)."""
    cand = np.unique(cand[np.isfinite(cand) & (cand > 0)])
    if cand.size <= k:
        return cand
    lc = np.log(cand)
    ref = [np.log(x) for x in known if x > 0]
    picks: list[int] = []
    for _ in range(k):
        if ref:
            dist = np.min(np.abs(lc[:, None] - np.array(ref)[None, :]), axis=1)
            dist[picks] = -1.0
            j = int(np.argmax(dist))
        else:
            j = len(cand) - 1  # the largest t first: its Weyl bound from 0 is the loosest
        picks.append(j)
        ref.append(lc[j])
    return cand[sorted(set(picks))]
