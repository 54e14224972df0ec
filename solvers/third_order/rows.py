"""socp3-clarabel's rows: the representation's equalities and every limit at the referee's points,
as sparse rows on the node variables x = (b_1..b_N-1, a_1..a_N-1) (unscaled; the conic scales
them), and the scaled torques at each segment's ends for the energy term.

At a fixed fraction of a segment (in s on a moving segment, in time on a rest one) s'' and s'^2
are affine in the segment's node values, so every torque, acceleration and velocity row is linear
there; the jerk is sqrt(Bj) g with g affine, bounded by its conservative tangent at a reference
Bj (solvers/third_order/socp3_clarabel.py says why that is safe).

The end nodes are not variables: b_0 = sd_start^2 and b_N = sd_end^2 are constants (`ends`), and
s'' = 0 at both ends, at rest or moving.  A row's terms in b_0 or b_N go to its constant (`Rows.
const`).  A segment at a rest end follows the rest law; a segment at a moving end is a moving one.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from robots.base import PathDynamics
from solvers.problem import Problem

POINTS = 8  # Gauss-Legendre points per segment: the referee's


def fractions(interior: bool) -> np.ndarray:
    if not interior:
        return np.array([0.0, 1.0])
    x = 0.5 * (np.polynomial.legendre.leggauss(POINTS)[0] + 1)
    return np.concatenate([[0.0], x, [1.0]])


def point_maps(s: np.ndarray, frac: np.ndarray, rest=(True, True)):
    """Per segment k and point p: its s, and the coefficients on (b_k, a_k, b_k+1, a_k+1), each
    (K, F, 4), of s'' (S), s'^2 (Bq), the squared speed Bj that the jerk is sqrt(Bj) g with, and
    of the three parts of g = q' J + 3 q'' G2 + q''' G3.  rest: whether the start / end is at rest
    (its segment then follows the rest law)."""
    ds = np.diff(s)
    K = len(ds)
    xi, d = frac[None, :], ds[:, None]
    S, Bq, J = (np.zeros((K, len(frac), 4)) for _ in range(3))
    S[:, :, 1], S[:, :, 3] = 1 - xi, xi
    Bq[:, :, 0], Bq[:, :, 1], Bq[:, :, 3] = 1.0, d * (2 * xi - xi**2), d * xi**2
    J[:, :, 1], J[:, :, 3] = -1 / d, 1 / d  # ds''/ds: the jerk's s''' / s'
    Bj, G2, G3 = Bq.copy(), S.copy(), Bq.copy()
    sp_ = s[:-1, None] + d * xi
    for k, start in [(k, st) for k, st, r in ((0, True, rest[0]), (K - 1, False, rest[1])) if r]:
        # rest segments: constant path jerk in time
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
    """Linear rows A x + const <= rhs on x = (b_1..b_N-1, a_1..a_N-1) (unscaled), built block
    by block; const holds the terms in the end nodes' b (ends = (b_0, b_N)); s'' is 0 there."""

    def __init__(self, N: int, ends=(0.0, 0.0)):
        self.N, self.ni, self.parts, self.rhs, self.n = N, N - 1, [], [], 0
        self.ends, self.consts = (float(ends[0]), float(ends[1])), []

    def add(self, terms, rhs: np.ndarray):
        """terms: list of (coef (K, F, 4), per_row (K, F, m)) summed; rhs (K, F, m)."""
        const = np.zeros(np.asarray(rhs).size)
        for coef, per_row in terms:
            row, seg, loc, val = _entries(coef, per_row, self.n)
            node = seg + loc // 2  # locals: b_k, a_k, b_k+1, a_k+1
            inner = (node >= 1) & (node <= self.N - 1)  # the end nodes are constants
            col = np.where(loc % 2 == 0, node - 1, self.ni + node - 1)
            self.parts.append((row[inner], col[inner], val[inner]))
            for end, b_end in ((0, self.ends[0]), (self.N, self.ends[1])):
                at = (node == end) & (loc % 2 == 0)  # the end's b (its s'' is 0)
                if b_end and at.any():
                    const[row[at] - self.n] += val[at] * b_end
        self.rhs.append(np.asarray(rhs, float).ravel())
        self.consts.append(const)
        self.n += self.rhs[-1].size

    @property
    def const(self) -> np.ndarray:
        return np.concatenate(self.consts) if self.consts else np.zeros(0)

    def empty(self, nx: int) -> np.ndarray:
        """Rows without a variable (at an end node, on the end's constants alone)."""
        return np.diff(self.matrix(nx).indptr) == 0

    def matrix(self, nx: int) -> sp.csr_matrix:
        r, c, v = (np.concatenate([p[i] for p in self.parts]) for i in range(3))
        return sp.csr_matrix((v, (r, c)), shape=(self.n, nx))


def limit_block(problem: Problem, dyn: PathDynamics, maps, *, K: int, F: int, cap: float,
                ends=(0.0, 0.0)) -> Rows:
    """The point rows that do not depend on the linearisation, <= rhs: torque/acceleration rows
    both ways, velocities and b >= 0 (built once per solve)."""
    rows = Rows(K, ends)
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
    return rows


class JerkRows:
    """The tangent jerk rows, both sides, every joint, every point: sign (2 sqrt(B_ref) / j) g +
    Bj / B_ref <= 3.  Their sparsity and the parts that do not depend on the reference B_ref (g's
    coefficients, Bj's) are built once; `at` only scales rows (a pass's cost was mostly rebuilding
    them)."""

    def __init__(self, problem: Problem, dyn: PathDynamics, maps, *, K: int, F: int, nx: int,
                 ends=(0.0, 0.0)):
        n = problem.robot.n_joints
        sh = (K, F, n)
        dq, ddq, dddq = (x.reshape(sh) for x in (dyn.dq, dyn.ddq, dyn.dddq))
        g, bj = Rows(K, ends), Rows(K, ends)
        g.add([(maps["J"], dq), (maps["G2"], 3 * ddq), (maps["G3"], dddq)], np.zeros(sh))
        bj.add([(maps["Bj"], np.ones(sh))], np.zeros(sh))
        self.Mg, self.MB, self.n = g.matrix(nx), bj.matrix(nx), n
        self.g0, self.B0 = g.const, bj.const  # g = Mg x + g0, Bj = MB x + B0
        self.j = [(np.tile(problem.j_hi, K * F), 1.0), (np.tile(-problem.j_lo, K * F), -1.0)]

    def at(self, B_ref: np.ndarray):
        """(matrix, rhs) of the rows linearised at Bj = B_ref (K, F)."""
        Bb = np.repeat(B_ref.ravel(), self.n)
        inv = sp.diags(1 / Bb)
        parts = [sp.diags(sign * 2 * np.sqrt(Bb) / jl) @ self.Mg + inv @ self.MB
                 for jl, sign in self.j]
        rhs = [3.0 - sign * 2 * np.sqrt(Bb) / jl * self.g0 - self.B0 / Bb for jl, sign in self.j]
        return sp.vstack(parts).tocsr(), np.concatenate(rhs)


def end_torques(problem: Problem, dyn: PathDynamics, maps, K: int, F: int,
                ends=(0.0, 0.0)) -> Rows:
    """The scaled torques u = tau / tau_max at both ends of every segment (K, 2, n) as rows
    u = A x + g + const (g in `rhs`): the energy term's, linear in the segment's node values."""
    n = problem.robot.n_joints
    sh = (K, F, n)
    m, c, g = (x.reshape(sh)[:, [0, F - 1]] / problem.tau_max for x in (dyn.m, dyn.c, dyn.g))
    rows = Rows(K, ends)
    rows.add([(maps["S"][:, [0, F - 1]], m), (maps["Bq"][:, [0, F - 1]], c)], g)
    return rows


def equalities(s: np.ndarray, ends=(0.0, 0.0)) -> Rows:
    """The representation: b_k+1 - b_k - ds (a_k + a_k+1) = 0 (+ const: b_0 or b_N at a moving
    end), and the rest laws at a rest end."""
    ds = np.diff(s)
    K = len(ds)
    c = np.zeros((K, 1, 4))
    c[:, 0] = np.stack([-np.ones(K), -ds, np.ones(K), -ds], 1)
    if not ends[0]:
        c[0, 0] = [0.0, 0.0, 1.0, -1.5 * ds[0]]
    if not ends[1]:
        c[-1, 0] = [1.0, 1.5 * ds[-1], 0.0, 0.0]
    rows = Rows(K, ends)
    rows.add([(c, np.ones((K, 1, 1)))], np.zeros((K, 1, 1)))
    return rows
