"""Verscheure et al. 2009: the convex problem in b = s'^2, a = s'', one formulation for every SOCP.

Discretisation (the one the referee is strict about): b on the nodes, a constant per segment
(a_k = (b_k+1 - b_k) / (2 ds_k), eliminated), each segment's a imposed at *both* of its ends, torque
rows divided by tau_max (unscaled rows made solvers stop 0.4-1 % short on fine grids, REFERENCE.md
section 3), joint velocities at the nodes as an upper bound on b.  The segment time is exact for
constant a: dt_k = 2 ds_k / (sqrt b_k + sqrt b_k+1).  Cost and time are always recomputed from b.

Conditioning -- an interior-point solver's outcome must not hang on rounding (issue 8):
- b is modelled as bt = b / B and time as t sqrt(B), B a typical squared speed of *this* problem
  (`speed_guess`), and the cost rate in units J0 (`cost_scale`), so variables, objective and the
  deadline row are O(1) whatever the path's length, the limits and kappa;
- every cone is balanced for a guessed profile, its two legs of one size (the rest segments' long
  times otherwise put a leg of 1e2 beside one of 1e-1);
- the boundary speeds are not constraints: b_0 = sd_start^2 and b_N = sd_end^2 (0 at rest) are
  constants, folded into the rows' constant terms, so no cone is pinned to its boundary (a cone
  c_0^2 <= b_0 = 0 has no interior);
- time and energy share one cone per segment, so no variable is without cost;
- the torque rows are two-sided linear bounds -1 <= u <= 1 (the abs() form adds 6N variables).
`solve_socp` adds the two re-solves that the a-priori guesses cannot replace.

`build_conic` writes the problem in Clarabel's standard form  min q'x  s.t.  b - A x in K, with K a
product of one nonnegative cone and blocks of equal second-order cones.  The Clarabel adapter hands
it over as it is; the cvxpy adapter states the very same rows through cvxpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from robots.base import PathDynamics
from solvers.problem import Problem
from solvers.socp.interior import Interior, interior_block


def torque_rows(problem: Problem, dyn: PathDynamics):
    """The energy's scaled torques: u_start = Ms a + Cs b_k + Gs, u_end = Me a + Ce b_k+1 + Ge,
    each (N, n), u = tau / tau_max."""
    inv = 1.0 / problem.tau_max
    e = dyn.end
    return (dyn.m[:-1] * inv, dyn.c[:-1] * inv, dyn.g[:-1] * inv,
            e.m[1:] * inv, e.c[1:] * inv, e.g[1:] * inv)


def limit_rows(problem: Problem, dyn: PathDynamics):
    """Every limit row scaled to |w| <= 1 (w = row / h), in the layout of `torque_rows`, (N, r)
    each.  With symmetric torque limits alone these are the energy's torques themselves."""
    rows = problem.limit_rows(dyn)
    inv = 1.0 / rows.h
    e = rows.end
    return (rows.a[:-1] * inv, rows.b[:-1] * inv, rows.c[:-1] * inv,
            e.a[1:] * inv, e.b[1:] * inv, e.c[1:] * inv)


def boundary_b(problem: Problem) -> tuple[float, float]:
    """b = s'^2 at s = 0 and s = 1: the problem's boundary speeds squared (0 at rest)."""
    return problem.sd_start**2, problem.sd_end**2


def b_upper(problem: Problem, dyn: PathDynamics) -> np.ndarray:
    """The velocity-limit curve squared (inf where no joint moves), the fixed b at both ends."""
    vlc = problem.speed_limit(dyn)
    ub = vlc**2
    ub[0], ub[-1] = boundary_b(problem)
    return ub


def speed_guess(problem: Problem, dyn: PathDynamics, ub: np.ndarray) -> np.ndarray:
    """A rough b(s) known before solving, for scaling only: the lower of the velocity-limit curve,
    the speed the torque limits allow at zero path acceleration (|c b + g| <= tau_max), and the
    ramps b_0 + 2 a s, b_N + 2 a (1 - s) the torque limits allow from and to the boundary speeds."""
    rows = problem.limit_rows(dyn)
    tau = rows.h

    def bound(coef, g):  # the largest x >= 0 with |coef x + g| <= h for every row
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (tau - np.abs(g)) / np.abs(coef)
        return np.where((coef != 0) & (x > 0), x, np.inf).min(axis=-1, initial=np.inf)

    s = dyn.s
    b0, bN = boundary_b(problem)
    with np.errstate(invalid="ignore"):  # inf * 0 at an end where no row holds s'' (q' = 0)
        ramp = np.fmin(b0 + 2 * bound(rows.a[0], rows.c[0]) * s,
                       bN + 2 * bound(rows.a[-1], rows.c[-1]) * (1 - s))
    guess = np.fmin(np.minimum(ub, bound(rows.b, rows.c)), ramp)
    inner = guess[1:-1]
    fallback = np.median(inner[np.isfinite(inner) & (inner > 0)]) if np.any(
        np.isfinite(inner) & (inner > 0)) else 1.0
    guess = np.where(np.isfinite(guess) & (guess > 0), guess, fallback)
    guess[0], guess[-1] = b0, bN
    return guess


@dataclass
class Conic:
    """min q'x  s.t.  b - A x in K;  K = zero(n_zero) x nonneg(n_nonneg) x blocks of SOC(dim)
    (count cones each), rows in that order."""

    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    n_zero: int
    n_nonneg: int
    soc_blocks: list[tuple[int, int]]  # (dim, count), rows cone after cone
    B: float  # b = B * bt
    J0: float  # the cost rate f is measured in: the objective is J sqrt(B) / J0
    n_inner: int  # bt and c at the N - 1 interior nodes come first
    b_ends: tuple[float, float] = (0.0, 0.0)  # the constants b_0 and b_N (boundary speeds^2)

    def squared_speeds(self, x: np.ndarray) -> np.ndarray:
        """b at every node (the fixed boundary values at both ends) from a solution vector."""
        return np.r_[self.b_ends[0], np.maximum(x[: self.n_inner], 0.0) * self.B, self.b_ends[1]]

    def objective_to_cost(self, value: float) -> float:
        """The solver's objective in the units of J (seconds)."""
        return value * self.J0 / np.sqrt(self.B)


def sparse_rows(entries, shape):
    """A sparse matrix from (rows, cols, values) array triples (duplicates are summed)."""
    r, c, v = (np.concatenate(x) for x in zip(*entries, strict=True))
    return sp.csr_matrix((v, (r, c)), shape=shape)


def cost_scale(problem: Problem, dyn: PathDynamics, B: float) -> float:
    """A typical cost rate of this problem in the scaled units (J sqrt(B) per unit of scaled time):
    kappa + (1 - kappa) E0, E0 the sum of u_i^2 that holding the path against gravity costs (what a
    slow, energy-optimal motion pays), or where gravity is absent the sum at the typical speed.
    Clarabel stops on an *absolute* or relative gap, so an objective of 1e-3 (kappa = 0) was
    otherwise solved to 1e-4 relative."""
    if problem.kappa == 1:
        return 1.0
    E0 = float(((dyn.g / problem.tau_max) ** 2).sum(1).mean())
    if not E0 > 0:
        E0 = float(((dyn.c * B / problem.tau_max) ** 2).sum(1).mean()) or 1.0
    return problem.kappa + (1 - problem.kappa) * E0


@dataclass
class _Frame:
    """One build's layout: columns bt_1..bt_N-1 | c_1..c_N-1 | f_0..f_N-1 | d_0..d_N-1 if `timed`
    (node k -> column k - 1), and the guess every cone is balanced for."""

    N: int
    ds: np.ndarray
    B: float  # b = B bt
    mu: np.ndarray  # ~ bt at the nodes (the fixed ends at both ends)
    bt_fix: np.ndarray  # the constant bt_0, bt_N; 0 inside
    timed: bool  # a separate time variable d: only where a deadline must see time apart from J

    @property
    def ni(self) -> int:
        return self.N - 1

    @property
    def nx(self) -> int:
        return 2 * self.ni + self.N * (2 if self.timed else 1)

    @property
    def k(self) -> np.ndarray:  # segment indices
        return np.arange(self.N)

    @property
    def inner_start(self) -> np.ndarray:  # segment k starts at an interior node
        return self.k >= 1

    @property
    def inner_end(self) -> np.ndarray:  # segment k ends at an interior node
        return self.k + 1 <= self.N - 1

    @property
    def lam(self) -> np.ndarray:  # ~ sigma per segment
        return np.sqrt(self.mu[:-1]) + np.sqrt(self.mu[1:])

    @property
    def sigma_fix(self) -> np.ndarray:  # the constant part of c_k + c_k+1
        return np.sqrt(self.bt_fix[:-1]) + np.sqrt(self.bt_fix[1:])

    def col_bt(self, kk):
        return kk - 1

    def col_c(self, kk):
        return self.ni + kk - 1

    @property
    def col_f(self) -> np.ndarray:
        return 2 * self.ni + np.arange(self.N)

    @property
    def col_d(self) -> np.ndarray:
        return 2 * self.ni + self.N + np.arange(self.N)


def _frame(problem: Problem, dyn: PathDynamics, guess: np.ndarray, timed: bool) -> _Frame:
    N = len(dyn.s) - 1
    B = float(np.median(guess[1:-1]))
    # every cone is balanced for the guess: its two legs of one size (a leg 1e-3 beside one of
    # 1e2 -- the rest segments' long times -- made residuals jump near the optimum)
    mu = np.maximum(guess / B, 1e-6)
    b_ends = boundary_b(problem)
    bt_fix = np.r_[b_ends[0], np.zeros(N - 1), b_ends[1]] / B
    mu[0], mu[-1] = bt_fix[0], bt_fix[-1]
    return _Frame(N, np.diff(dyn.s), B, mu, bt_fix, timed)


def _affine(fr: _Frame, rows: tuple):
    """Rows w = W x + w0 (segment k, end e in {start, end}, row i): (N, 2, r) flattened, from the
    row coefficients at the segments' starts and ends, rows = (Ms, Cs, Gs, Me, Ce, Ge)."""
    Ms, Cs, Gs, Me, Ce, Ge = rows
    N, k, r = fr.N, fr.k, Ms.shape[1]
    alpha = np.stack([Ms, Me], 1) * (fr.B / (2 * fr.ds))[:, None, None]  # times (bt_k+1 - bt_k)
    beta = np.stack([Cs, Ce], 1) * fr.B  # times bt_k (start) or bt_k+1 (end)
    # the fixed bt_0, bt_N enter the constant term (they are zero at rest)
    fixed = alpha * np.diff(fr.bt_fix)[:, None, None] + beta * np.stack(
        [fr.bt_fix[:-1], fr.bt_fix[1:]], 1)[:, :, None]
    w0 = (np.stack([Gs, Ge], 1) + fixed).ravel()
    row = np.arange(N * 2 * r).reshape(N, 2, r)
    ent = [(np.zeros(0, int), np.zeros(0, int), np.zeros(0))]
    for kk, sign in ((k, -1.0), (k + 1, 1.0)):  # the two nodes of each segment carry alpha
        inner = (kk >= 1) & (kk <= N - 1)
        ent.append((row[inner].ravel(), np.repeat(fr.col_bt(kk[inner]), 2 * r),
                    sign * alpha[inner].ravel()))
    st, en = fr.inner_start, fr.inner_end
    ent.append((row[st, 0].ravel(), np.repeat(fr.col_bt(k[st]), r), beta[st, 0].ravel()))
    ent.append((row[en, 1].ravel(), np.repeat(fr.col_bt(k[en] + 1), r), beta[en, 1].ravel()))
    return sparse_rows(ent, (N * 2 * r, fr.nx)), w0


def _linear_rows(fr: _Frame, W, w0, *, ub: np.ndarray, tf: float | None, deadline: str,
                 it: Interior | None = None):
    """The zero block (a binding deadline) and the nonnegative one: -1 <= w <= 1, bt <= ub / B
    where finite, c >= 0, the deadline; with `it` the rows and velocities inside the segments."""
    ni, nx, N = fr.ni, fr.nx, fr.N
    nn_A, nn_b = [W, -W], [1.0 - w0, 1.0 + w0]
    if it is not None:
        Gi, gi = interior_block(fr, it)
        nn_A.append(Gi)
        nn_b.append(gi)
    fin = np.flatnonzero(np.isfinite(ub[1:-1]))
    nn_A.append(sp.csr_matrix((np.ones(len(fin)), (np.arange(len(fin)), fin)), shape=(len(fin), nx)))
    nn_b.append(ub[1:-1][fin] / fr.B)
    nn_A.append(sp.csr_matrix((-np.ones(ni), (np.arange(ni), ni + np.arange(ni))), shape=(ni, nx)))
    nn_b.append(np.zeros(ni))
    zero_A, zero_b = sp.csr_matrix((0, nx)), np.zeros(0)
    if tf is not None:  # sum 2 ds dt_k <= tf sqrt(B), divided through by its right-hand side
        w = 2 * fr.ds / (tf * np.sqrt(fr.B))
        row_tf = sp.csr_matrix((w, (np.zeros(N, int), fr.col_d if fr.timed else fr.col_f)),
                               shape=(1, nx))
        if deadline == "eq":
            zero_A, zero_b = row_tf, np.ones(1)
        else:
            nn_A.append(row_tf)
            nn_b.append(np.ones(1))
    return zero_A, zero_b, sp.vstack(nn_A), np.concatenate(nn_b)


def _speed_cones(fr: _Frame):
    """c_k^2 <= bt_k at the interior nodes, balanced as (bt / mu) mu:
    (bt / mu + mu, 2 c, bt / mu - mu)."""
    ni, kn = fr.ni, np.arange(1, fr.N)
    r3, m_in = 3 * np.arange(ni), fr.mu[1:-1]
    A = sparse_rows([(r3, fr.col_bt(kn), -1 / m_in), (r3 + 1, fr.col_c(kn), -2 * np.ones(ni)),
               (r3 + 2, fr.col_bt(kn), -1 / m_in)], (3 * ni, fr.nx))
    return A, np.stack([m_in, np.zeros(ni), -m_in], 1).ravel(), (3, ni)


def _rotated_cones(fr: _Frame, col, vec_entries, vec_b, dim):
    """x_k sigma_k >= |v_k|^2 per segment, balanced as (lam x) (sigma / lam):
    (lam x + sigma / lam, 2 v, lam x - sigma / lam), v = vec_b - vec_A x; `vec_entries(base)`
    gives vec_A's entries for the cones starting at rows `base`."""
    k, st, en, lam = fr.k, fr.inner_start, fr.inner_end, fr.lam

    def sigma(rows, w):  # entries of -w_k sigma_k over the variable c (interior nodes)
        return [(rows[st], fr.col_c(k[st]), -w[st]), (rows[en], fr.col_c(k[en] + 1), -w[en])]

    base = dim * k
    A = sparse_rows([(base, col, -lam), *sigma(base, 1 / lam), *vec_entries(base),
               (base + dim - 1, col, -lam), *sigma(base + dim - 1, -1 / lam)], (dim * fr.N, fr.nx))
    b = np.zeros((fr.N, dim))
    b[:, 1:-1] = vec_b
    b[:, 0] += fr.sigma_fix / lam  # the constant part of (.. + sigma / lam, .., .. - sigma / lam)
    b[:, -1] -= fr.sigma_fix / lam
    return A, b.ravel(), (dim, fr.N)


def _cost_cones(fr: _Frame, kappa: float, n: int, U, u0, J0: float):
    """The cost of segment k is 2 ds_k J0 f_k / sqrt(B) with J0 f_k sigma_k >= kappa +
    (1 - kappa) |w_k|^2 / 2, w_k its 2n scaled torques: time and energy in ONE cone, so no
    variable is without cost (a costless time variable leaves a face of optimal solutions at
    kappa = 0), and J0, the typical cost rate, keeps f O(1): an energy-only f of 1e-3 beside
    sigma ~ 1 makes a thin cone whose residuals blew up near the optimum."""
    cols = 1 + (2 * n if kappa < 1 else 0)
    wscale = np.sqrt(2 * (1 - kappa) / J0)  # 2 * sqrt((1 - kappa) / (2 J0))
    vec_b = np.zeros((fr.N, cols))
    vec_b[:, 0] = 2 * np.sqrt(kappa / J0)
    if kappa < 1:
        vec_b[:, 1:] = wscale * u0.reshape(fr.N, 2 * n)

    def torques_in(base):
        if kappa == 1:
            return []
        Ur = U.tocoo()
        return [(base[Ur.row // (2 * n)] + 2 + Ur.row % (2 * n), Ur.col, -wscale * Ur.data)]

    return _rotated_cones(fr, fr.col_f, torques_in, vec_b, cols + 2)


def build_conic(problem: Problem, dyn: PathDynamics, deadline: str = "le",
                scale: tuple[np.ndarray, float] | None = None,
                interior: Interior | None = None) -> Conic:
    """The problem's rows.  `deadline`: "le" T <= tf, "eq" T = tf (where it is known to bind),
    "none" no final time; `scale` = (b guess, J0) replaces the a-priori guesses (`solve_socp`);
    `interior` adds every limit inside the segments (solvers.socp.interior)."""
    if len(dyn.s) - 1 < 2:
        raise ValueError("an SOCP needs at least 2 segments")
    ub = b_upper(problem, dyn)
    guess, J0 = scale or (speed_guess(problem, dyn, ub), None)
    kappa = problem.kappa
    tf = problem.tf if deadline != "none" else None
    fr = _frame(problem, dyn, guess, timed=tf is not None and kappa < 1)
    # the limit rows, scaled to -1 <= w <= 1; with symmetric torque limits alone the energy's
    # torques u are the same rows, built once
    limits = limit_rows(problem, dyn)
    W, w0 = _affine(fr, limits)
    U = u0 = None
    if kappa < 1:
        energy = torque_rows(problem, dyn)
        same = all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(limits, energy,
                                                                               strict=True))
        U, u0 = (W, w0) if same else _affine(fr, energy)
    zero_A, zero_b, nn_A, nn_b = _linear_rows(fr, W, w0, ub=ub, tf=tf, deadline=deadline, it=interior)
    # second-order cones, each written s = b - A x with s_0 >= |s_1:|
    J0 = J0 or cost_scale(problem, dyn, fr.B)
    cones = [_speed_cones(fr), _cost_cones(fr, kappa, problem.robot.n_joints, U, u0, J0)]
    if fr.timed:  # d_k sigma_k >= 1: the segment times, for the deadline alone
        cones.append(_rotated_cones(fr, fr.col_d, lambda base: [], np.full((fr.N, 1), 2.0), 3))
    q = np.zeros(fr.nx)
    q[fr.col_f] = 2 * fr.ds
    A = sp.vstack([zero_A, nn_A, *(c[0] for c in cones)]).tocsc()
    b = np.concatenate([zero_b, nn_b, *(c[1] for c in cones)])
    return Conic(q=q, A=A, b=b, n_zero=zero_A.shape[0], n_nonneg=nn_A.shape[0],
                 soc_blocks=[c[2] for c in cones], B=fr.B, n_inner=fr.ni, J0=J0,
                 b_ends=boundary_b(problem))


