"""socp3-clarabel: time-optimal under joint jerk limits, a sequence of convex restrictions.

Variables at the nodes: b = s'^2 and a = s'' (scaled by B, a typical b), the profile being the one
third-order representation (docs/third_order.md): s'' linear in s between moving nodes, so
b_k+1 - b_k = ds_k (a_k + a_k+1); on the two rest segments constant path jerk in time, so
b_1 = 3/2 ds_0 a_1 (and mirrored at the end), rest to rest with a = 0 at both ends.

Between nodes: at a fixed fraction of a segment (in s on a moving segment, in time on a rest
one) s'' and s'^2 are affine in the segment's node values, so every torque, acceleration and
velocity row is imposed exactly at the referee's own points (both ends + 8 Gauss-Legendre points
per segment; `interior=False`: ends only), as linear rows.

Jerk.  At every such point the joint jerk is sqrt(B) g with B a squared speed and g affine
(q' s''' / s' + 3 q'' s'' + q''' s'^2, see bench.judge.third): nonlinear.  g <= j / sqrt(B) is a
convex bound in B, so its tangent at a reference B_ref lies below it:
    g <= j / (2 sqrt(B_ref)) (3 - B / B_ref)   implies   sqrt(B) g <= j  (and likewise for j_lo),
a linear row that is *conservative* (every answer keeps the jerk limit wherever it is imposed)
and exact at B = B_ref.  Pass 1 takes B_ref from the second-order optimum (socp-clarabel on the
same grid); each next pass re-linearises at the previous answer, which stays feasible, so the
time never increases (a convex-concave sequence; it stops at a stationary point of the nonconvex
problem, not necessarily its global optimum).  Passes stop when the time changes by less than
1e-7 relative, or after `passes`.

Time: 2 ds / (s'_k + s'_k+1) per moving segment and 3 ds / s'_1 on a rest segment (exact there),
through cones c_k^2 <= b_k and d sigma >= w^2 as in socp_common; the claimed time is then
recomputed in the representation itself (Gauss-Legendre in s), never read off the objective.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.problem import BREAK_EPS, Problem, Solution
from solvers.socp_clarabel import solve_conic
from solvers.socp_common import clarabel_status, solve_socp
from solvers.socp_conic import Conic

POINTS = 8  # Gauss-Legendre points per segment: the referee's
REL_STOP = 1e-7


def fractions(interior: bool) -> np.ndarray:
    if not interior:
        return np.array([0.0, 1.0])
    x = 0.5 * (np.polynomial.legendre.leggauss(POINTS)[0] + 1)
    return np.concatenate([[0.0], x, [1.0]])


def point_maps(s: np.ndarray, frac: np.ndarray):
    """Per segment k and point p: its s, and the coefficients on (b_k, a_k, b_k+1, a_k+1), each
    (K, F, 4), of s'' (S), s'^2 (Bq), the squared speed Bj that the jerk is sqrt(Bj) g with, and
    of the three parts of g = q' J + 3 q'' G2 + q''' G3."""
    ds = np.diff(s)
    K = len(ds)
    xi, d = frac[None, :], ds[:, None]
    S, Bq, J = (np.zeros((K, len(frac), 4)) for _ in range(3))
    S[:, :, 1], S[:, :, 3] = 1 - xi, xi
    Bq[:, :, 0], Bq[:, :, 1], Bq[:, :, 3] = 1.0, d * (2 * xi - xi**2), d * xi**2
    J[:, :, 1], J[:, :, 3] = -1 / d, 1 / d  # ds''/ds: the jerk's s''' / s'
    Bj, G2, G3 = Bq.copy(), S.copy(), Bq.copy()
    sp_ = s[:-1, None] + d * xi
    for k, start in ((0, True), (K - 1, False)):  # rest segments: constant path jerk in time
        u = frac if start else 1 - frac  # time fraction from the rest node
        ib, ia = (2, 3) if start else (0, 1)  # the moving node's b and a
        for X in (S, Bq, Bj, J, G2, G3):
            X[k] = 0.0
        S[k, :, ia], Bq[k, :, ib], Bj[k, :, ib] = u, u**4, 1.0
        # jerk = s'_node (q' a / (3 ds) + 3 q'' u^3 a + q''' u^6 b), mirrored at the end
        J[k, :, ia] = (1 if start else -1) / (3 * ds[k])
        G2[k, :, ia], G3[k, :, ib] = u**3, u**6
        sp_[k] = s[0] + ds[0] * u**3 if start else s[-1] - ds[-1] * u**3
    sp_[:, 0], sp_[:, -1] = s[:-1], s[1:]
    return sp_, dict(S=S, Bq=Bq, Bj=Bj, J=J, G2=G2, G3=G3)


def _entries(coef: np.ndarray, per_row: np.ndarray, row0: int):
    """(rows, local index, values) of rows r = row0 + (k, p, i) flattened with value
    sum_l coef[k, p, l] per_row[k, p, i] x_l; zeros dropped."""
    K, F, m = per_row.shape
    val = coef[:, :, None, :] * per_row[..., None]  # (K, F, m, 4)
    row = row0 + np.broadcast_to(np.arange(K * F * m).reshape(K, F, m, 1), val.shape)
    loc = np.broadcast_to(np.arange(4), val.shape)
    seg = np.broadcast_to(np.arange(K).reshape(K, 1, 1, 1), val.shape)
    keep = val != 0
    return row[keep], seg[keep], loc[keep], val[keep]


class Rows:
    """Linear rows A x <= rhs on x = (b_1..b_N-1, a_1..a_N-1) (unscaled), built block by block."""

    def __init__(self, N: int):
        self.N, self.ni, self.parts, self.rhs, self.n = N, N - 1, [], [], 0

    def add(self, terms, rhs: np.ndarray):
        """terms: list of (coef (K, F, 4), per_row (K, F, m)) summed; rhs (K, F, m)."""
        for coef, per_row in terms:
            row, seg, loc, val = _entries(coef, per_row, self.n)
            node = seg + loc // 2  # locals: b_k, a_k, b_k+1, a_k+1
            inner = (node >= 1) & (node <= self.N - 1)  # b and a are zero at the two rest nodes
            col = np.where(loc % 2 == 0, node - 1, self.ni + node - 1)
            self.parts.append((row[inner], col[inner], val[inner]))
        self.rhs.append(np.asarray(rhs, float).ravel())
        self.n += self.rhs[-1].size

    def matrix(self, nx: int) -> sp.csr_matrix:
        r, c, v = (np.concatenate([p[i] for p in self.parts]) for i in range(3))
        return sp.csr_matrix((v, (r, c)), shape=(self.n, nx))


def limit_block(problem: Problem, dyn: PathDynamics, maps, K: int, F: int, cap: float,
                B_ref=None):
    """All point rows <= rhs: torque/acceleration rows both ways, velocities, b >= 0 and, with a
    reference Bj (K, F), the tangent jerk rows."""
    rows = Rows(K)
    lim = problem.limit_rows(dyn)
    S, Bq = maps["S"], maps["Bq"]
    if len(lim.h):
        r = len(lim.h)
        A, Bc, C = (x.reshape(K, F, r) / lim.h for x in (lim.a, lim.b, lim.c))
        rows.add([(S, A), (Bq, Bc)], 1 - C)
        rows.add([(S, -A), (Bq, -Bc)], 1 + C)
    vlc = problem.speed_limit(dyn).reshape(K, F, 1)
    # rows that cannot bind are dropped: near an end where q' -> 0 a speed cap of 1e15 beside
    # rows of O(1) stalled Clarabel (a third-order b stays below the second-order optimum, the
    # pointwise largest feasible b, so a cap 100x above its largest value never binds)
    fin = np.isfinite(vlc) & (vlc**2 <= cap)
    rows.add([(Bq, fin.astype(float))], np.where(fin, vlc**2, 0.0))
    rows.add([(Bq, -np.ones((K, F, 1)))], np.zeros((K, F, 1)))
    if B_ref is not None and problem.j_hi is not None:
        n = problem.robot.n_joints
        sh = (K, F, n)
        dq, ddq, dddq = (x.reshape(sh) for x in (dyn.dq, dyn.ddq, dyn.dddq))
        Bb = B_ref[..., None]
        for jl, sign in ((problem.j_hi, 1.0), (-problem.j_lo, -1.0)):
            w = sign * 2 * np.sqrt(Bb) / jl  # (2 sqrt(B_ref) / j) g + Bj / B_ref <= 3
            rows.add([(maps["J"], w * dq), (maps["G2"], 3 * w * ddq), (maps["G3"], w * dddq),
                      (maps["Bj"], np.broadcast_to(1 / Bb, sh))], np.full(sh, 3.0))
    return rows


def equalities(s: np.ndarray) -> Rows:
    """The representation: b_k+1 - b_k - ds (a_k + a_k+1) = 0, and the rest segments' laws."""
    ds = np.diff(s)
    K = len(ds)
    c = np.zeros((K, 1, 4))
    c[:, 0] = np.stack([-np.ones(K), -ds, np.ones(K), -ds], 1)
    c[0, 0] = [0.0, 0.0, 1.0, -1.5 * ds[0]]
    c[-1, 0] = [1.0, 1.5 * ds[-1], 0.0, 0.0]
    rows = Rows(K)
    rows.add([(c, np.ones((K, 1, 1)))], np.zeros((K, 1, 1)))
    return rows


def build(problem: Problem, s: np.ndarray, dyn: PathDynamics, maps, B: float, b_guess,
          B_ref) -> Conic:
    """min sum d_k  s.t. the equalities, the point rows, c_k^2 <= bt_k and d_k sigma_k >= w_k^2;
    columns bt (N-1) | at (N-1) | c (N-1) | d (N); bt = b / B, at = a / B."""
    K, F = maps["S"].shape[:2]
    ni = K - 1
    nx = 3 * ni + K
    eq = equalities(s).matrix(nx) * B
    blk = limit_block(problem, dyn, maps, K, F, 100 * float(b_guess.max()), B_ref)
    ineq, rhs = blk.matrix(nx) * B, np.concatenate(blk.rhs)
    mu = np.maximum(b_guess[1:-1] / B, 1e-6)
    kn = np.arange(ni)
    r3 = 3 * kn
    cone_c = sp.csr_matrix((np.concatenate([-1 / mu, -2 * np.ones(ni), -1 / mu]),
                            (np.concatenate([r3, r3 + 1, r3 + 2]),
                             np.concatenate([kn, 2 * ni + kn, kn]))), shape=(3 * ni, nx))
    b_c = np.stack([mu, np.zeros(ni), -mu], 1).ravel()
    # d_k sigma_k >= w_k^2, balanced as (lam d)(sigma / lam): (lam d + sigma/lam, lam d -
    # sigma/lam, 2 w); sigma = c_k + c_k+1 (one node on a rest segment, where w^2 = 3 ds)
    ds = np.diff(s)
    w2 = 2 * ds
    w2[0], w2[-1] = 3 * ds[0], 3 * ds[-1]
    sq = np.sqrt(np.maximum(b_guess / B, 1e-6))
    sig = sq[:-1] + sq[1:]
    sig[0], sig[-1] = sq[1], sq[-2]
    lam = np.sqrt(sig / (w2 / sig))
    r, c, v = [], [], []
    for k in range(K):
        base = 3 * k
        for node in (k, k + 1):
            if 1 <= node <= K - 1:
                r += [base, base + 1]
                c += [2 * ni + node - 1] * 2
                v += [-1 / lam[k], 1 / lam[k]]
        r += [base, base + 1]
        c += [3 * ni + k] * 2
        v += [-lam[k], -lam[k]]
    cone_t = sp.csr_matrix((v, (r, c)), shape=(3 * K, nx))
    b_t = np.stack([np.zeros(K), np.zeros(K), 2 * np.sqrt(w2)], 1).ravel()
    q = np.zeros(nx)
    q[3 * ni:] = 1.0 / np.sqrt(B)
    A = sp.vstack([eq, ineq, cone_c, cone_t]).tocsc()
    bvec = np.concatenate([np.zeros(eq.shape[0]), rhs, b_c, b_t])
    return Conic(q=q, A=A, b=bvec, n_zero=eq.shape[0], n_nonneg=ineq.shape[0],
                 soc_blocks=[(3, ni + K)], B=B, J0=1.0, n_inner=ni)


def profile_time(s: np.ndarray, b: np.ndarray, a: np.ndarray) -> float:
    """Travel time in the representation: 24-point Gauss-Legendre of 1/s' on moving segments,
    3 ds / s' on the rest segments."""
    ds = np.diff(s)
    xt, wt = np.polynomial.legendre.leggauss(24)
    xt, wt = 0.5 * (xt + 1), 0.5 * wt
    bx = b[:-1, None] + ds[:, None] * (a[:-1, None] * (2 * xt - xt**2) + a[1:, None] * xt**2)
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = ds * (wt / np.sqrt(np.maximum(bx, 0.0))).sum(1)
    dt[0], dt[-1] = 3 * ds[0] / np.sqrt(b[1]), 3 * ds[-1] / np.sqrt(b[-2])
    return float(dt.sum())


def _at_points(maps, b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Bj at every point (K, F) for node values b, a."""
    loc = np.stack([b[:-1], a[:-1], b[1:], a[1:]], 1)  # (K, 4)
    return np.einsum("kpl,kl->kp", maps["Bj"], loc)


class SocpThird(Solver):
    name = "socp3-clarabel"
    backends = ("clarabel",)
    family = "socp"
    description = ("jerk-limited time-optimal SOCP in (b, a): limits at the referee's points, jerk "
                   "by conservative tangents, re-linearised to a fixed point (Clarabel)")
    supports = Supports(mixed_cost=False, final_time=False, jerk_limits=True)
    params = {"grid": 400, "passes": 12, "interior": True}
    bytes_per_node = 2e5

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, passes, interior) -> Solution:
        if not (isinstance(passes, int) and passes >= 1):
            raise ValueError(f"{self.name}: passes must be an integer >= 1, got {passes!r}")
        s = dyn.s
        if len(s) < 4:
            raise ValueError(f"{self.name}: needs at least 3 segments")
        frac = fractions(bool(interior))
        sp_, maps = point_maps(s, frac)
        s_eval = sp_.copy()
        if problem.path.breakpoints:
            s_eval[:, 0] += BREAK_EPS
            s_eval[:, -1] -= BREAK_EPS
        pdyn = problem.dynamics(np.clip(s_eval.ravel(), 0.0, 1.0))
        second = solve_socp("socp-clarabel", replace(problem, j_lo=None, j_hi=None), dyn,
                            solve_conic)
        if second.status != "optimal":
            return Solution(self.name, second.status,
                            message=f"second-order seed: {second.message}")
        b_ref = second.sd**2
        B = float(np.median(b_ref[1:-1]))
        # the seed's b linear in s per segment (its own representation), at the points
        Bj_ref = b_ref[:-1, None] + (b_ref[1:] - b_ref[:-1])[:, None] * frac[None]
        Bj_ref[0], Bj_ref[-1] = b_ref[1], b_ref[-2]
        history, best, raw = [], None, ""
        jerk = problem.j_hi is not None
        for _ in range(passes if jerk else 1):
            floor = 1e-9 * float(Bj_ref.max())
            conic = build(problem, s, pdyn, maps, B, b_ref, np.maximum(Bj_ref, floor))
            raw, x = self._run(conic)
            if clarabel_status(raw) not in ("optimal", "inaccurate") or x is None:
                break
            ni = len(s) - 2
            b = np.concatenate([[0.0], np.maximum(x[:ni], 0.0) * B, [0.0]])
            a = np.concatenate([[0.0], x[ni: 2 * ni] * B, [0.0]])
            T = profile_time(s, b, a)
            history.append(T)
            best = (b, a, clarabel_status(raw))
            if len(history) > 1 and abs(history[-2] - T) <= REL_STOP * T:
                break
            b_ref, Bj_ref = b, _at_points(maps, b, a)
        if best is None:
            return Solution(self.name, clarabel_status(raw), message=f"clarabel: {raw}",
                            info={"passes": len(history)})
        b, a, status = best
        converged = not jerk or (len(history) > 1 and abs(history[-2] - history[-1])
                                 <= REL_STOP * history[-1])
        if status == "optimal" and not converged:
            status = "inaccurate"
        msg = "" if converged else f"no fixed point after {len(history)} pass(es)"
        return Solution(self.name, status, s=s, sd=np.sqrt(b), sdd=a, claimed_cost=history[-1],
                        message=msg, info={"passes": len(history), "pass_times": history,
                                           "claimed_time": history[-1], "converged": converged,
                                           "interior": bool(interior)})

    @staticmethod
    def _run(conic: Conic):
        raw, x, _ = solve_conic(conic)
        return raw, None if x is None else np.asarray(x, float)
