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
- rest to rest is not a constraint: b_0 = b_N = 0 are constants, so no cone is pinned to its
  boundary (a cone c_0^2 <= b_0 = 0 has no interior);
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
from solvers.deadline import below_minimum, time_optimal
from solvers.problem import Problem, Solution
from solvers.status_map import map_status

# Clarabel's settings that matter, in one place (both the direct and the cvxpy adapter use them).
# The duality-gap tolerances are 1e-6, not Clarabel's 1e-8.  The gap is the sum of s_i z_i over a
# barrier of degree ~1e4 at N = 800 (two per cone, one per linear row), so a relative gap of 1e-8
# needs every complementarity product near 1e-12 of the objective -- where the primal residual
# of these problems jumps from 1e-10 to 1e-7 within one iteration.  At 1e-8, 11 of 48 fixture x
# kappa x N problems ended "AlmostSolved" or not depending on rounding; at 1e-6 they stop two
# iterations before that edge.  1e-6 of the cost is far below the 1e-4 that any gap in this suite
# is read at; tests/test_robustness.py perturbs every problem by 1e-9 to show the margin.  An
# answer that meets only Clarabel's reduced tolerances ("AlmostSolved") is `inaccurate`, never
# `optimal`.
CLARABEL_SETTINGS = {
    "tol_gap_abs": 1e-6,  # duality gap, absolute (the objective is O(1) by construction) ...
    "tol_gap_rel": 1e-6,  # ... and relative
    "tol_feas": 1e-8,  # primal / dual residuals (relative): the default
    "max_iter": 200,  # converged problems take 15-40 iterations; a stall ends as `failed`
    "equilibrate_enable": True,  # Ruiz scaling of A on top of ours: rows mix 1/ds and O(1) entries
    # The KKT system's static regularisation, 1e-8 by default: near the optimum some scaled cone
    # entries fall below it and iterative refinement no longer recovers the step, which is where
    # the residual jumped; 1e-10 moved that edge out of reach (deadline set: 92 -> 94 of 94).
    "static_regularization_constant": 1e-10,
}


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


def b_upper(problem: Problem, dyn: PathDynamics) -> np.ndarray:
    """The velocity-limit curve squared (inf where no joint moves), zero at both ends."""
    vlc = problem.speed_limit(dyn)
    ub = vlc**2
    ub[0] = ub[-1] = 0.0  # rest to rest
    return ub


def speed_guess(problem: Problem, dyn: PathDynamics, ub: np.ndarray) -> np.ndarray:
    """A rough b(s) known before solving, for scaling only: the lower of the velocity-limit curve,
    the speed the torque limits allow at zero path acceleration (|c b + g| <= tau_max), and the
    ramps 2 a s, 2 a (1 - s) that the torque limits allow leaving and reaching rest."""
    rows = problem.limit_rows(dyn)
    tau = rows.h

    def bound(coef, g):  # the largest x >= 0 with |coef x + g| <= h for every row
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (tau - np.abs(g)) / np.abs(coef)
        return np.where((coef != 0) & (x > 0), x, np.inf).min(axis=-1, initial=np.inf)

    s = dyn.s
    with np.errstate(invalid="ignore"):  # inf * 0 at an end where no row holds s'' (q' = 0)
        ramp = 2 * np.fmin(bound(rows.a[0], rows.c[0]) * s, bound(rows.a[-1], rows.c[-1]) * (1 - s))
    guess = np.fmin(np.minimum(ub, bound(rows.b, rows.c)), ramp)
    inner = guess[1:-1]
    fallback = np.median(inner[np.isfinite(inner) & (inner > 0)]) if np.any(
        np.isfinite(inner) & (inner > 0)) else 1.0
    guess = np.where(np.isfinite(guess) & (guess > 0), guess, fallback)
    guess[0] = guess[-1] = 0.0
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

    def squared_speeds(self, x: np.ndarray) -> np.ndarray:
        """b at every node (rest at both ends) from a solution vector."""
        return np.concatenate([[0.0], np.maximum(x[: self.n_inner], 0.0) * self.B, [0.0]])

    def objective_to_cost(self, value: float) -> float:
        """The solver's objective in the units of J (seconds)."""
        return value * self.J0 / np.sqrt(self.B)


def _rows(entries, shape):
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


def build_conic(problem: Problem, dyn: PathDynamics, deadline: str = "le",
                scale: tuple[np.ndarray, float] | None = None) -> Conic:
    """The problem's rows.  `deadline`: "le" T <= tf, "eq" T = tf (where it is known to bind),
    "none" no final time; `scale` = (b guess, J0) replaces the a-priori guesses (`solve_socp`)."""
    N = len(dyn.s) - 1
    if N < 2:
        raise ValueError("an SOCP needs at least 2 segments")
    n = problem.robot.n_joints
    ds = np.diff(dyn.s)
    ub = b_upper(problem, dyn)
    guess, J0 = scale or (speed_guess(problem, dyn, ub), None)
    B = float(np.median(guess[1:-1]))
    # every cone is balanced for the guess: its two legs of one size (a leg 1e-3 beside one of
    # 1e2 -- the rest segments' long times -- made residuals jump near the optimum)
    mu = np.maximum(guess / B, 1e-6)  # ~ bt at the nodes
    mu[0] = mu[-1] = 0.0
    lam = np.sqrt(mu[:-1]) + np.sqrt(mu[1:])  # ~ sigma per segment
    kappa = problem.kappa
    tf = problem.tf if deadline != "none" else None
    # a separate time variable only where a deadline must see time apart from the cost
    timed = tf is not None and kappa < 1
    # columns: bt_1..bt_N-1 | c_1..c_N-1 | f_0..f_N-1 | d_0..d_N-1 if timed (node k -> column k-1)
    ni = N - 1
    col_bt = lambda k: k - 1  # noqa: E731
    col_c = lambda k: ni + k - 1  # noqa: E731
    col_f, col_d = 2 * ni + np.arange(N), 2 * ni + N + np.arange(N)
    nx = 2 * ni + N * (2 if timed else 1)
    k = np.arange(N)
    inner_start, inner_end = k >= 1, k + 1 <= N - 1  # segment k starts / ends at an interior node

    def affine(Ms, Cs, Gs, Me, Ce, Ge):
        """Rows w = W x + w0 (segment k, end e in {start, end}, row i): (N, 2, r) flattened."""
        r = Ms.shape[1]
        alpha = np.stack([Ms, Me], 1) * (B / (2 * ds))[:, None, None]  # times (bt_k+1 - bt_k)
        beta = np.stack([Cs, Ce], 1) * B  # times bt_k (start) or bt_k+1 (end)
        w0 = np.stack([Gs, Ge], 1).ravel()
        row = np.arange(N * 2 * r).reshape(N, 2, r)
        ent = [(np.zeros(0, int), np.zeros(0, int), np.zeros(0))]
        for kk, sign in ((k, -1.0), (k + 1, 1.0)):  # the two nodes of each segment carry alpha
            inner = (kk >= 1) & (kk <= N - 1)
            ent.append((row[inner].ravel(), np.repeat(col_bt(kk[inner]), 2 * r),
                        sign * alpha[inner].ravel()))
        ent.append((row[inner_start, 0].ravel(), np.repeat(col_bt(k[inner_start]), r),
                    beta[inner_start, 0].ravel()))
        ent.append((row[inner_end, 1].ravel(), np.repeat(col_bt(k[inner_end] + 1), r),
                    beta[inner_end, 1].ravel()))
        return _rows(ent, (N * 2 * r, nx)), w0

    # the limit rows, scaled to -1 <= w <= 1; with symmetric torque limits alone the energy's
    # torques u are the same rows, built once
    limits = limit_rows(problem, dyn)
    W, w0 = affine(*limits)
    if kappa < 1:
        energy = torque_rows(problem, dyn)
        same = all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(limits, energy,
                                                                               strict=True))
        U, u0 = (W, w0) if same else affine(*energy)

    # nonnegative block: -1 <= w <= 1, bt <= ub / B where finite, c >= 0, deadline
    nn_A, nn_b = [W, -W], [1.0 - w0, 1.0 + w0]
    fin = np.flatnonzero(np.isfinite(ub[1:-1]))
    nn_A.append(sp.csr_matrix((np.ones(len(fin)), (np.arange(len(fin)), fin)), shape=(len(fin), nx)))
    nn_b.append(ub[1:-1][fin] / B)
    nn_A.append(sp.csr_matrix((-np.ones(ni), (np.arange(ni), ni + np.arange(ni))), shape=(ni, nx)))
    nn_b.append(np.zeros(ni))
    zero_A, zero_b = sp.csr_matrix((0, nx)), np.zeros(0)
    if tf is not None:  # sum 2 ds dt_k <= tf sqrt(B), divided through by its right-hand side
        w = 2 * ds / (tf * np.sqrt(B))
        row_tf = sp.csr_matrix((w, (np.zeros(N, int), col_d if timed else col_f)), shape=(1, nx))
        if deadline == "eq":
            zero_A, zero_b = row_tf, np.ones(1)
        else:
            nn_A.append(row_tf)
            nn_b.append(np.ones(1))

    # second-order cones, each written s = b - A x with s_0 >= |s_1:|
    # (1) c_k^2 <= bt_k:  (bt + 1, 2 c, bt - 1), interior nodes
    kn = np.arange(1, N)
    r3 = 3 * np.arange(ni)
    # c^2 <= (bt / mu) mu:  (bt / mu + mu, 2 c, bt / mu - mu)
    m_in = mu[1:-1]
    sq_A = _rows([(r3, col_bt(kn), -1 / m_in), (r3 + 1, col_c(kn), -2 * np.ones(ni)),
                  (r3 + 2, col_bt(kn), -1 / m_in)], (3 * ni, nx))
    sq_b = np.stack([m_in, np.zeros(ni), -m_in], 1).ravel()
    blocks_A, blocks_b, soc = [sq_A], [sq_b], [(3, ni)]

    def sigma(rows, w):  # entries of -w_k sigma_k, sigma_k = c_k + c_k+1 (c_0 = c_N = 0)
        return [(rows[inner_start], col_c(k[inner_start]), -w[inner_start]),
                (rows[inner_end], col_c(k[inner_end] + 1), -w[inner_end])]

    def rotated(col, vec_A, vec_b, dim):
        """x_k sigma_k >= |v_k|^2 per segment, balanced as (lam x) (sigma / lam):
        (lam x + sigma / lam, 2 v, lam x - sigma / lam), v = vec_b - vec_A x."""
        base = dim * k
        A_ = _rows([(base, col, -lam), *sigma(base, 1 / lam), *vec_A(base),
                    (base + dim - 1, col, -lam), *sigma(base + dim - 1, -1 / lam)], (dim * N, nx))
        b_ = np.zeros((N, dim))
        b_[:, 1:-1] = vec_b
        blocks_A.append(A_)
        blocks_b.append(b_.ravel())
        soc.append((dim, N))

    # (2) the cost of segment k is 2 ds_k J0 f_k / sqrt(B) with J0 f_k sigma_k >= kappa +
    # (1 - kappa) |w_k|^2 / 2, w_k its 2n scaled torques: time and energy in ONE cone, so no
    # variable is without cost (a costless time variable leaves a face of optimal solutions at
    # kappa = 0), and J0, the typical cost rate, keeps f O(1): an energy-only f of 1e-3 beside
    # sigma ~ 1 makes a thin cone whose residuals blew up near the optimum.
    J0 = J0 or cost_scale(problem, dyn, B)
    cols = 1 + (2 * n if kappa < 1 else 0)
    wscale = np.sqrt(2 * (1 - kappa) / J0)  # 2 * sqrt((1 - kappa) / (2 J0))
    vec_b = np.zeros((N, cols))
    vec_b[:, 0] = 2 * np.sqrt(kappa / J0)
    if kappa < 1:
        vec_b[:, 1:] = wscale * u0.reshape(N, 2 * n)

    def torques_in(base):
        if kappa == 1:
            return []
        Ur = U.tocoo()
        return [(base[Ur.row // (2 * n)] + 2 + Ur.row % (2 * n), Ur.col, -wscale * Ur.data)]

    rotated(col_f, torques_in, vec_b, cols + 2)
    if timed:  # (3) d_k sigma_k >= 1: the segment times, for the deadline alone
        rotated(col_d, lambda base: [], np.full((N, 1), 2.0), 3)
    q = np.zeros(nx)
    q[col_f] = 2 * ds
    nn_A = sp.vstack(nn_A)
    A = sp.vstack([zero_A, nn_A, *blocks_A]).tocsc()
    b = np.concatenate([zero_b, *nn_b, *blocks_b])
    return Conic(q=q, A=A, b=b, n_zero=zero_A.shape[0], n_nonneg=nn_A.shape[0], soc_blocks=soc,
                 B=B, n_inner=ni, J0=J0)


def cost_from_b(problem: Problem, dyn: PathDynamics, b: np.ndarray) -> tuple[float, float]:
    """(J, T) of the discretised problem for squared speeds b, recomputed from b alone."""
    b = np.maximum(np.asarray(b, float), 0.0)
    b[0] = b[-1] = 0.0
    ds = np.diff(dyn.s)
    sq = np.sqrt(b)
    dt = 2 * ds / np.maximum(sq[:-1] + sq[1:], 1e-300)
    T = float(dt.sum())
    if problem.kappa == 1:
        return T, T
    a = np.diff(b) / (2 * ds)
    Ms, Cs, Gs, Me, Ce, Ge = torque_rows(problem, dyn)
    us = Ms * a[:, None] + Cs * b[:-1, None] + Gs
    ue = Me * a[:, None] + Ce * b[1:, None] + Ge
    E = float((dt * 0.5 * ((us**2).sum(1) + (ue**2).sum(1))).sum())
    return problem.kappa * T + (1 - problem.kappa) * E, T


# Every clarabel.SolverStatus member -> the suite's status (tests/test_hostile_input.py walks the
# enum; a status missing here is `failed`, never `optimal`: solvers/status_map.py).
CLARABEL_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "inaccurate",  # only the reduced tolerances were met: judged, never optimal
    "PrimalInfeasible": "infeasible", "AlmostPrimalInfeasible": "infeasible",  # no profile either
    # dual infeasible = unbounded: impossible for a cost >= 0, so numerics; MaxIterations a stall
    "DualInfeasible": "failed", "AlmostDualInfeasible": "failed", "MaxIterations": "failed",
    "MaxTime": "timeout", "NumericalError": "failed", "InsufficientProgress": "failed",
    "CallbackTerminated": "failed", "Unsolved": "failed",
}


def clarabel_status(raw) -> str:
    """The suite's status for a Clarabel outcome (a `clarabel.SolverStatus` or its name)."""
    return map_status(CLARABEL_STATUS, raw)


def solve_socp(name: str, problem: Problem, dyn: PathDynamics, run,
               status_of=clarabel_status) -> Solution:
    """Build, solve with `run(conic) -> (raw status, x, objective)`, and read the answer
    (`status_of` maps the raw status through the backend's table).

    Two things the a-priori scales cannot know, each settled by one more solve:
    - the speed of a kappa < 1 optimum: an energy-optimal motion is 3-6x slower than the
      time-optimal one, so B can be off 10-60x.  An answer that is not `optimal` is solved once
      more, scaled from its own iterate (that re-solve converged on every problem tried).
    - whether a deadline binds.  With kappa < 1 a deadline needs segment times apart from the
      cost: variables that cost nothing and so, where it does not bind, leave a whole face of
      optimal solutions (Clarabel then ended "AlmostSolved" on 20 of 94 deadline problems).  So
      the free problem is solved first: if it meets tf it is the answer (convexity); otherwise the
      deadline binds, prices every segment time, and is solved with it, scaled from the free
      answer sped up to tf.  Should that end short of `optimal`, the deadline is stated once more
      as an equality T = tf (it binds): the two forms stall on different problems (measured on
      the kappa = 0, N = 800 deadline set under 8 perturbations: 2 and 5 of 96, never both).
    """
    if problem.tf is not None and problem.kappa == 1:  # solvers/deadline.py
        sol = _solve_rescaled(name, time_optimal(problem), dyn, run, "none", None, status_of)
        return below_minimum(name, problem.tf, sol) or sol
    two_phase = problem.tf is not None and problem.kappa < 1
    sol = _solve_rescaled(name, problem, dyn, run, "none" if two_phase else "le", None,
                          status_of)
    if two_phase and sol.has_profile and sol.info["claimed_time"] > problem.tf:
        fastest = _solve_rescaled(name, time_optimal(problem), dyn, run, "none", None, status_of)
        verdict = below_minimum(name, problem.tf, fastest)
        if verdict is not None or fastest.status != "optimal":
            return verdict or fastest
        speedup = (sol.info["claimed_time"] / problem.tf) ** 2
        free = sol
        sol = _solve_rescaled(name, problem, dyn, run, "le", _scale_of(free, speedup), status_of)
        if sol.status != "optimal":
            sol = _solve_rescaled(name, problem, dyn, run, "eq", _scale_of(free, speedup),
                                  status_of)
            sol.info["deadline_as_equality"] = True
        sol.info["deadline_binds"] = True
    return sol


def _scale_of(sol: Solution, speedup: float = 1.0) -> tuple[np.ndarray, float]:
    """(b guess, J0) read off an answer: its own squared speeds, and its cost per second."""
    guess = sol.sd**2 * speedup
    return guess, max(sol.claimed_cost, 1e-300) / max(sol.info["claimed_time"], 1e-300)


def _solve_rescaled(name, problem, dyn, run, deadline, scale, status_of=clarabel_status
                    ) -> Solution:
    conic = build_conic(problem, dyn, deadline, scale)
    raw, x, obj = run(conic)
    sol = socp_solution(name, problem, dyn, conic, status_of(raw), raw, x, obj)
    if sol.status != "optimal" and x is not None and np.all(np.isfinite(x)):
        iterate = socp_solution(name, problem, dyn, conic, "inaccurate", raw, x, obj)
        conic = build_conic(problem, dyn, deadline, _scale_of(iterate))
        raw, x, obj = run(conic)
        sol = socp_solution(name, problem, dyn, conic, status_of(raw), raw, x, obj)
        sol.info["rescaled"] = True
    return sol


def socp_solution(name: str, problem: Problem, dyn: PathDynamics, conic: Conic, status: str,
                  raw: str, x, objective: float) -> Solution:
    """A Solution from a solver's vector x (b rebuilt, cost recomputed from b, never trusted)."""
    if status not in ("optimal", "inaccurate") or x is None:
        return Solution(name, status, message=f"clarabel: {raw}")
    b = conic.squared_speeds(np.asarray(x, float))
    J, T = cost_from_b(problem, dyn, b)
    return Solution(name, status, s=dyn.s, sd=np.sqrt(b), claimed_cost=J,
                    message="" if status == "optimal" else f"clarabel: {raw}",
                    info={"solver_objective": conic.objective_to_cost(objective), "claimed_time": T})
