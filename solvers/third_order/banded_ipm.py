"""socp3-clarabel's time-optimal passes without a general conic solver: min T over a pass's linear
rows by Mehrotra's primal-dual interior-point method, whose Newton systems are banded.

Why: a pass at 1000 segments is ~19 k linear rows on 2 x 999 node variables, and Clarabel's
solves were ~70 % of socp3-clarabel's time (about 9 ms an iteration, 30 iterations a pass, on
copp-spline3; its KKT factorisations and solves ~80 % of an iteration).  But every row ties the (b, a) of two
neighbouring nodes, so does every equality of the representation, and the travel time
    f(x) = sum_k w_k / (c_k + c_k+1),  c = sqrt(x_b)   (= T sqrt(B); w = 2 ds, 3 ds on a rest
                                                       segment; an end's c is its constant)
couples neighbours only.  Ordered (lam_0, b_1, a_1, lam_1, b_2, a_2, ..., lam_N-1), with lam_k the
multiplier of segment k's equality, the Newton system [[H + G' W G, E'], [E, 0]] is banded with
half-bandwidth 4: a banded LU with partial pivoting (LAPACK's dgbtf2, written here in numba;
pivoting, since the matrix is a saddle point) factors it in O(N), once an iteration for both the
predictor's and the corrector's right-hand side.  The pass's problem is unchanged (the same
rows, the same cost as the conic's cones), so its optimum is the same; a solve that does not
converge is left to Clarabel (solvers/third_order/socp3_clarabel.py).

Variables are scaled as the conic's: x = (b, a) / B at the interior nodes.  Each row is scaled to
unit norm (its feasible set is unchanged), as Clarabel's equilibration would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp

from solvers.mehrotra import corrector, to_boundary

KL = KU = 4  # half-bandwidths of the Newton matrix in the interleaved order
DIAG = KL + KU  # the band row of the diagonal in LAPACK's storage (A[i, j] at [DIAG + i - j, j])
GAP = 1e-10  # stop when s . z is below this share of f ...
FEAS = 1e-10  # ... every row holds to this share of its terms, every equality to this ...
STAT = 1e-9  # ... and the dual residual is below this share of |grad f|
ITERATIONS = 80  # predictor-corrector steps at most (15-55 measured: jerk cases, copp-spline3)
START = 1e-2  # the first slacks (after Mehrotra's shift): at least this share of the row's terms
ZSTART = 10.0  # the first complementarity s z: this times f over the rows
STEP = 0.99  # share of the step to the boundary of s, z and b > 0


@dataclass(frozen=True)
class Chain:
    """A pass's problem in band positions: rows G y <= h and equalities E y = e, each as up to 4
    (position, value) pairs padded with zeros, and the cost's weights per segment."""

    n3: int  # length of the interleaved vector y
    Pg: np.ndarray  # (m, 4) positions of each row's entries
    Vg: np.ndarray  # (m, 4) their values (rows scaled to unit norm)
    h: np.ndarray
    Pe: np.ndarray  # (K, 4), the equalities' entries; equality r's multiplier sits at 3 r
    Ve: np.ndarray
    e: np.ndarray
    w: np.ndarray  # (K,) the cost's weights
    c_end: tuple  # the end nodes' constant c (0 at rest)


def _position(cols: np.ndarray, ni: int) -> np.ndarray:
    """Band position of a column of x = (b_1..b_ni, a_1..a_ni): node i's b at 3 i - 2, a at 3 i - 1."""
    node = np.where(cols < ni, cols + 1, cols - ni + 1)
    return 3 * node - 2 + (cols >= ni)


def _entries(M: sp.csr_matrix, ni: int):
    """(positions, values) (m, 4) of M's rows, padded with value 0 at the row's first position;
    None if a row has more than 4 entries (not a two-node row)."""
    M = sp.csr_matrix(M)
    M.sum_duplicates()
    counts = np.diff(M.indptr)
    if counts.max(initial=0) > 4:
        return None
    m = M.shape[0]
    P = np.zeros((m, 4), np.int64)
    V = np.zeros((m, 4))
    row = np.repeat(np.arange(m), counts)
    slot = np.arange(M.nnz) - M.indptr[row]
    P[row, slot] = _position(M.indices, ni)
    V[row, slot] = M.data
    first = P[:, 0].copy()
    P[V == 0] = np.broadcast_to(first[:, None], P.shape)[V == 0]
    return P, V


def chain(G: sp.csr_matrix, h: np.ndarray, E: sp.csr_matrix, e: np.ndarray, *, ni: int,
          w: np.ndarray, c_end=(0.0, 0.0)) -> Chain | None:
    """The pass's problem (G, E on the columns of x = (b, a) / B and maybe more, all zero) in band
    form; rows without a variable are left out (they hold on the ends' constants alone); None if
    a row is not a two-node row."""
    G, E = sp.csr_matrix(G)[:, : 2 * ni], sp.csr_matrix(E)[:, : 2 * ni]
    on = np.diff(G.indptr) > 0
    g, eq = _entries(G[on], ni), _entries(E, ni)
    if g is None or eq is None:
        return None
    (Pg, Vg), (Pe, Ve) = g, eq
    n3 = 3 * ni + 1
    lam = 3 * np.arange(E.shape[0])
    if E.shape[0] != ni + 1 or np.abs(Pe - lam[:, None]).max() > KL or \
            (Pg.max(1) - Pg.min(1)).max(initial=0) > KL:
        return None
    norm, enorm = np.sqrt((Vg**2).sum(1)), np.sqrt((Ve**2).sum(1))
    return Chain(n3=n3, Pg=Pg, Vg=Vg / norm[:, None], h=h[on] / norm, Pe=Pe,
                 Ve=Ve / enorm[:, None], e=e / enorm, w=np.asarray(w, float), c_end=tuple(c_end))


def solve(ch: Chain, x0: np.ndarray):
    """Mehrotra's predictor-corrector method from x0 = (b, a) / B at the interior nodes (the rows
    and equalities need not hold there): (x, ok, iterations, f).  ok: converged to GAP, FEAS and
    STAT."""
    ni = (ch.n3 - 1) // 3
    pb = 3 * np.arange(1, ni + 1) - 2  # b's positions; a's are pb + 1
    y = np.zeros(ch.n3)
    y[pb] = np.maximum(x0[:ni], 1e-6 * max(float(x0[:ni].max()), 1e-12))
    y[pb + 1] = x0[ni: 2 * ni]
    ok, it, f = _ipm(y=y, Pg=ch.Pg, Vg=ch.Vg, h=ch.h, Pe=ch.Pe, Ve=ch.Ve, e=ch.e, w=ch.w,
                     c0=float(ch.c_end[0]), c1=float(ch.c_end[1]))
    return np.concatenate([y[pb], y[pb + 1]]), bool(ok), int(it), float(f)


@numba.njit(cache=True, error_model="numpy")
def _cost(y, w, c0, c1, grad, d, o):
    """f at y, its gradient (grad), Hessian diagonal (d) and off-diagonal (o: nodes i, i + 1) in
    the interior nodes' b (at y[3 i - 2], i = 1..ni)."""
    ni = len(grad)
    f = 0.0
    grad[:], d[:], o[:] = 0.0, 0.0, 0.0
    for k in range(ni + 1):  # segment k: nodes k, k + 1
        p = c0 if k == 0 else np.sqrt(y[3 * k - 2])
        q = c1 if k == ni else np.sqrt(y[3 * k + 1])
        sig = p + q
        f += w[k] / sig
        t1, t2 = w[k] / sig**2, w[k] / sig**3
        if k >= 1:
            grad[k - 1] -= t1 / (2 * p)
            d[k - 1] += t2 / (2 * p * p) + t1 / (4 * p**3)
        if k < ni:
            grad[k] -= t1 / (2 * q)
            d[k] += t2 / (2 * q * q) + t1 / (4 * q**3)
        if 1 <= k < ni:
            o[k - 1] += t2 / (2 * p * q)
    return f


@numba.njit(cache=True, error_model="numpy")
def _band_lu(ab, piv):
    """LAPACK's dgbtf2 in place: A = P L U of the banded matrix in ab (A[i, j] at
    ab[DIAG + i - j, j], KL more rows for U's fill-in), partial pivoting; False if singular."""
    n = ab.shape[1]
    ju = 0
    for j in range(n):
        km = min(KL, n - 1 - j)
        p, best = 0, abs(ab[DIAG, j])
        for i in range(1, km + 1):
            if abs(ab[DIAG + i, j]) > best:
                p, best = i, abs(ab[DIAG + i, j])
        piv[j] = j + p
        if best == 0.0:
            return False
        ju = max(ju, min(j + KU + p, n - 1))
        if p != 0:
            for c in range(j, ju + 1):
                r1, r2 = DIAG + j - c, DIAG + j + p - c
                ab[r1, c], ab[r2, c] = ab[r2, c], ab[r1, c]
        inv = 1.0 / ab[DIAG, j]
        for i in range(1, km + 1):
            ab[DIAG + i, j] *= inv
        for c in range(j + 1, ju + 1):
            u = ab[DIAG + j - c, c]  # U[j, c]
            if u != 0.0:
                for i in range(1, km + 1):
                    ab[DIAG + j + i - c, c] -= ab[DIAG + i, j] * u
    return True


@numba.njit(cache=True, error_model="numpy")
def _band_solve(ab, piv, b):
    """b = A^-1 b from _band_lu's factors (LAPACK's dgbtrs)."""
    n = ab.shape[1]
    for j in range(n):
        p = piv[j]
        if p != j:
            b[j], b[p] = b[p], b[j]
        for i in range(1, min(KL, n - 1 - j) + 1):
            b[j + i] -= ab[DIAG + i, j] * b[j]
    for j in range(n - 1, -1, -1):
        b[j] /= ab[DIAG, j]
        for r in range(max(0, j - DIAG), j):
            b[r] -= ab[DIAG + r - j, j] * b[j]


@numba.njit(cache=True, error_model="numpy")
def _direction(ab, piv, Pg, Vg, Pe, s, z, rc, rp, rd, re, dy, dsl, dz):
    """The Newton step for the complementarity residual rc (s z - sigma mu): the banded system
    [[H + G' Z/S G, E'], [E, 0]] (dx, dlam) = (-rd + G' S^-1 (rc - Z rp), -re), then
    ds = -rp - G dx, dz = S^-1 (-rc - Z ds)."""
    for j in range(len(dy)):
        dy[j] = -rd[j]
    for r in range(len(Pe)):
        dy[3 * r] = -re[r]
    for r in range(len(s)):
        f = (rc[r] - z[r] * rp[r]) / s[r]
        for k in range(4):
            dy[Pg[r, k]] += f * Vg[r, k]
    _band_solve(ab, piv, dy)
    for r in range(len(s)):
        g = 0.0
        for k in range(4):
            g += Vg[r, k] * dy[Pg[r, k]]
        dsl[r] = -rp[r] - g
        dz[r] = (-rc[r] - z[r] * dsl[r]) / s[r]


@numba.njit(cache=True, error_model="numpy")
def _start(y, Pg, Vg, h, f, s, z):
    """The first slacks and multipliers.  Mehrotra's start: every slack shifted by 1.5 times the
    worst row's excess.  Slacks of START share alone at rows the start breaks far (a pass's first
    start, from the second-order seed) gave steps of 1e-3 and diverged on the robustness suite's
    jerk-sparse-20."""
    m = len(h)
    shift = 0.0
    for r in range(m):
        g = 0.0
        for k in range(4):
            g += Vg[r, k] * y[Pg[r, k]]
        s[r] = h[r] - g
        shift = max(shift, -1.5 * s[r])
    for r in range(m):
        sz = abs(h[r])
        for k in range(4):
            sz += abs(Vg[r, k] * y[Pg[r, k]])
        s[r] = max(s[r] + shift, START * sz + 1e-300)
        z[r] = ZSTART * f / (max(m, 1) * s[r])


@numba.njit(cache=True, error_model="numpy")
def _residuals(y, s, z, Pg, Vg, h, Pe, Ve, e, grad, rp, re, rd):
    """The primal residuals rp = G x + s - h and re = E x - e, the dual one rd = grad f + E' lam
    + G' z (at x's positions); returns (gap, row excess, |re|, |rd|, |grad f|)."""
    excess, gap = -np.inf, 0.0
    rd[:] = 0.0
    for r in range(len(h)):
        g, sz = 0.0, abs(h[r])
        for k in range(4):
            v = Vg[r, k] * y[Pg[r, k]]
            g += v
            sz += abs(v)
            rd[Pg[r, k]] += Vg[r, k] * z[r]
        rp[r] = g + s[r] - h[r]
        excess = max(excess, (g - h[r]) / sz)
        gap += s[r] * z[r]
    rmax = 0.0
    for r in range(len(e)):
        g = -e[r]
        for k in range(4):
            g += Ve[r, k] * y[Pe[r, k]]
            rd[Pe[r, k]] += Ve[r, k] * y[3 * r]
        re[r] = g
        rmax = max(rmax, abs(g))
    gmax, stat = 0.0, 0.0
    for i in range(len(grad)):
        rd[3 * i + 1] += grad[i]
        gmax = max(gmax, abs(grad[i]))
    for j in range(len(rd)):
        if j % 3 != 0:
            stat = max(stat, abs(rd[j]))
    return gap, excess, rmax, stat, gmax


@numba.njit(cache=True, error_model="numpy")
def _newton_matrix(ab, s, z, Pg, Vg, Pe, Ve, d, o):
    """[[H + G' Z/S G, E'], [E, 0]] in LAPACK's band storage (ab)."""
    ab[:, :] = 0.0
    for r in range(len(Pe)):  # E and E'
        lam = 3 * r
        for k in range(4):
            c = Pe[r, k]
            ab[DIAG + lam - c, c] += Ve[r, k]
            ab[DIAG + c - lam, lam] += Ve[r, k]
    for r in range(len(s)):  # G' Z/S G
        wr = z[r] / s[r]
        for p in range(4):
            for q in range(4):
                ab[DIAG + Pg[r, p] - Pg[r, q], Pg[r, q]] += wr * Vg[r, p] * Vg[r, q]
    for i in range(len(d)):  # the cost's Hessian, on the b's
        ab[DIAG, 3 * i + 1] += d[i]
    for i in range(len(o)):
        ab[DIAG - 3, 3 * i + 4] += o[i]
        ab[DIAG + 3, 3 * i + 1] += o[i]


@numba.njit(cache=True, error_model="numpy")
def _ipm(y, Pg, Vg, h, Pe, Ve, e, w, c0, c1):
    """Mehrotra's method on y (updated in place): (ok, iterations, f)."""
    n3, m, K = len(y), len(h), len(e)
    ni = K - 1
    grad, d, o = np.zeros(ni), np.zeros(ni), np.zeros(max(ni - 1, 0))
    s, z, rp, rc, dsl, dz = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    re, rd, dy = np.empty(K), np.empty(n3), np.empty(n3)
    ab = np.empty((2 * KL + KU + 1, n3))
    piv = np.empty(n3, np.int64)
    f = _cost(y, w, c0, c1, grad, d, o)
    _start(y, Pg, Vg, h, f, s, z)
    for it in range(ITERATIONS):
        f = _cost(y, w, c0, c1, grad, d, o)
        gap, excess, rmax, stat, gmax = _residuals(y, s, z, Pg, Vg, h, Pe, Ve, e, grad, rp, re,
                                                   rd)
        if gap <= GAP * f and excess <= FEAS and rmax <= FEAS and stat <= STAT * gmax:
            return True, it, f
        if not (np.isfinite(gap) and np.isfinite(f)):
            return False, it, f
        mu = gap / max(m, 1)
        _newton_matrix(ab, s, z, Pg, Vg, Pe, Ve, d, o)
        if not _band_lu(ab, piv):
            return False, it, f
        for r in range(m):  # predictor: the affine step
            rc[r] = s[r] * z[r]
        _direction(ab, piv, Pg, Vg, Pe, s, z, rc, rp, rd, re, dy, dsl, dz)
        tp = min(to_boundary(s, dsl, 1.0), _b_boundary(y, dy, ni, 1.0))
        td = to_boundary(z, dz, 1.0)
        corrector(s, z, dsl, dz, tp, td, mu, rc)
        _direction(ab, piv, Pg, Vg, Pe, s, z, rc, rp, rd, re, dy, dsl, dz)
        # one step for primal and dual: the dual residual has grad f(x) in it, so it follows the
        # primal step (with an LP's separate steps it stalled at a dual residual ~1 on
        # jerk-sparse-20 and copp-spline3 for some START)
        t = min(to_boundary(s, dsl, STEP), _b_boundary(y, dy, ni, STEP),
                to_boundary(z, dz, STEP))
        if not np.isfinite(t):
            return False, it, f
        for j in range(n3):
            y[j] += t * dy[j]
        for r in range(m):
            s[r] += t * dsl[r]
            z[r] += t * dz[r]
    return False, ITERATIONS, f


@numba.njit(cache=True, error_model="numpy")
def _b_boundary(y, dy, ni, frac):
    """to_boundary for the interior nodes' b (kept > 0: the cost has sqrt b)."""
    t = 1.0
    for i in range(ni):
        j = 3 * i + 1
        if dy[j] < 0.0:
            t = min(t, -frac * y[j] / dy[j])
    return t


def warm_up() -> None:
    """Compile the kernels on a two-segment toy (the forkserver's compile-ahead run)."""
    G = sp.csr_matrix(np.array([[1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]))
    E = sp.csr_matrix(np.array([[1.0, -0.75], [-1.0, -0.75]]))
    ch = chain(G, np.array([1.0, 2.0, 2.0]), E, np.zeros(2), ni=1, w=np.array([1.5, 1.5]))
    solve(ch, np.array([0.5, 0.0]))


