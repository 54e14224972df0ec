"""socp3-clarabel: J(kappa) under joint jerk limits, a sequence of convex restrictions.

Variables at the nodes: b = s'^2 and a = s'' (scaled by B, a typical b), the profile being the one
third-order representation (docs/third_order.md): s'' linear in s between moving nodes, so
b_k+1 - b_k = ds_k (a_k + a_k+1); on the two rest segments constant path jerk in time, so
b_1 = 3/2 ds_0 a_1 (and mirrored at the end), with a = 0 at both ends.  A moving end (sd_start or
sd_end > 0) is the state (s' = sd, s'' = 0): its b is a constant, its segment a moving one
(solvers/third_order/boundary.py says which limits forbid such a state: `infeasible`).

Between nodes: every torque, acceleration and velocity row is imposed exactly at the referee's own
points (both ends + 8 Gauss-Legendre points per segment; `interior=False`: ends only), as linear
rows (solvers/third_order/rows.py).

Jerk.  At every such point the joint jerk is sqrt(B) g with B a squared speed and g affine
(q' s''' / s' + 3 q'' s'' + q''' s'^2, see bench.judge.third): nonlinear.  g <= j / sqrt(B) is a
convex bound in B, so its tangent at a reference B_ref lies below it:
    g <= j / (2 sqrt(B_ref)) (3 - B / B_ref)   implies   sqrt(B) g <= j  (and likewise for j_lo),
a linear row that is *conservative* (every answer keeps the jerk limit wherever it is imposed)
and exact at B = B_ref.  Pass 1 takes B_ref from the second-order optimum (socp-clarabel on the
same grid and kappa); each next pass re-linearises at the previous answer, which stays feasible,
so the cost never increases (a convex-concave sequence; it stops at a stationary point of the
nonconvex problem, not necessarily its global optimum).  Passes stop when the cost changes by
less than 1e-7 relative, or after `passes`.

Cost: per segment dt (kappa + (1 - kappa) mean of sum u^2 at its two ends), dt = 2 ds / (s'_k +
s'_k+1) on moving segments and 3 ds / s'_1 on a rest segment, through one rotated cone per
segment as in socp/conic.py (time and energy share it).  The claimed cost is then recomputed in the
representation itself (Gauss-Legendre), never read off the objective.

Solves.  At kappa = 1 (`kkt="banded"`, the default) each solve is solvers/third_order/
banded_ipm.py's: the same problem (the same rows, the cones' time), by a primal-dual interior-point
method whose Newton systems are banded, since every row and equality ties two neighbouring nodes;
about a seventh of Clarabel's time on copp-spline3 at 1000 segments, where Clarabel's general
KKT factorisations were most of a solve.  A solve it does not converge on goes to Clarabel, and
`info["screening"]` records each solve's method.  With an energy term (kappa < 1), or with
`kkt="clarabel"`, every solve is Clarabel's.  The second-order seed is always socp-clarabel's.

Row screening (speed: a solve's time grows with the rows, ~30 per point).  Each pass first
solves with only the rows whose slack at the reference profile is below SCREEN of their size;
the answer is then checked against *every* row, and rows it breaks are added and the pass is
solved again.  A relaxation's optimum that keeps every row is the full problem's optimum, so the
answer is the same; `screen=False` solves with every row.  A pass starts from the rows the
previous one ended with, plus those with little slack at its reference.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.problem import BREAK_EPS, Problem, Solution
from solvers.socp import (
    CLARABEL_SETTINGS,
    Conic,
    clarabel_status,
    cost_scale,
    solve_conic,
    solve_socp,
)
from solvers.third_order import banded_ipm
from solvers.third_order.boundary import boundary_reason
from solvers.third_order.conic3 import cones, solve_clarabel, time_weights
from solvers.third_order.rows import JerkRows, end_torques, equalities, fractions, limit_block, point_maps

REL_STOP = 1e-7
# rows with slack below this fraction of their terms' size enter a pass: 16-20 k of 300 k rows at
# 1000 segments on copp-spline3, of which ~1.3 k bind.  Most of them are velocity rows the answer
# rides within 0.1 % of.  0.03 imposed 13-14 k but needed 7 rounds on the DELTA line at kappa = 0.5
# (100 segments) where 0.1 needs one; 0.01 and below needed more rounds, each a whole solve.
SCREEN = 0.1
VIOLATION = 1e-9  # relative: a screened-out row broken by more than this enters, and it re-solves
MAX_ROUNDS = 6  # screening rounds per pass before every row is imposed


class _Fixed:
    """What one solve's passes share: the equalities, the rows that do not depend on the
    linearisation (scaled by B), the end torques and the cost scale J0."""

    def __init__(self, problem: Problem, s, dyn: PathDynamics, *, pdyn: PathDynamics, maps, B, cap):
        K, F = maps["S"].shape[:2]
        self.K, self.F, self.ni, self.B = K, F, K - 1, B
        self.nx = 3 * self.ni + K
        self.ends = ends = (problem.sd_start**2, problem.sd_end**2)
        eq = equalities(s, ends)
        self.eq, self.eq_rhs = eq.matrix(self.nx) * B, -eq.const
        blk = limit_block(problem, pdyn, maps, K=K, F=F, cap=cap, ends=ends)
        self.G, self.h = blk.matrix(self.nx) * B, np.concatenate(blk.rhs) - blk.const
        # a row on an end's constants alone holds there (boundary_reason proved it before the
        # solve): kept within rounding, it cannot make the problem infeasible
        empty = blk.empty(self.nx)
        self.h[empty] = np.maximum(self.h[empty], 0.0)
        # the velocity rows at the nodes (the second last block, points 0 and F - 1 of each
        # segment) stay in every screened solve: they bound every b, and the equalities with
        # s'' = 0 at both ends then fix every a from the b, so a relaxation is never unbounded
        # however far its answer moves from the reference.  The velocity rows between nodes are
        # screened like the others (on copp-spline3 at 1000 segments 1.6 k of their 8 k have
        # room and are left out).  A segment with a node that has no velocity row (no finite
        # limit, or an end's constant) keeps all its velocity rows, as every segment did before.
        cuts = np.cumsum([0] + [len(r) for r in blk.rhs])
        self.always = np.zeros(len(self.h), bool)
        vel = slice(cuts[-3], cuts[-2])
        node = np.zeros((K, F), bool)
        node[:, [0, F - 1]] = True
        missing = (empty[vel].reshape(K, F) & node).any(1)
        node[missing] = True
        self.always[vel] = node.ravel()
        self.kappa = float(problem.kappa)
        self.J0 = cost_scale(problem, dyn, B)
        self.torq = None
        if self.kappa < 1:
            tq = end_torques(problem, pdyn, maps, K, F, self.ends)
            self.torq = (tq.matrix(self.nx), np.concatenate(tq.rhs) + tq.const)


def _solve_pass(fx: _Fixed, s, b_guess, *, G, h, x_ref, screen: bool, imposed=None,
                kkt: str = "banded"):
    """One linearised problem, min J s.t. G x <= h and the rest, with row screening around x_ref
    and the rows `imposed` at the end of the previous pass (G's first rows are fx.G's): (raw
    status, x or None, {"rows": imposed rows, "rounds": solves, "objective", "solves": each
    solve's method and its iterations or Clarabel's status}, the imposed rows' mask).
    At kappa = 1 with kkt = "banded" each solve is banded_ipm's, and Clarabel's where that does
    not converge; otherwise Clarabel's.  A screened solve that does not end `optimal` or
    `inaccurate` is solved again with every row, so screening never changes a status."""
    absG = abs(G)
    built = []  # on the first conic solve: (A_c, b_c, soc blocks, q)

    def loose(x):  # rows with room: slack above SCREEN of the size of their terms
        return h - G @ x > SCREEN * (np.abs(h) + absG @ np.abs(x))

    def conic_solve(keep):
        if not built:
            q = np.zeros(fx.nx)
            q[3 * fx.ni:] = fx.J0 / np.sqrt(fx.B)
            built.extend([*cones(s, b_guess, fx), q])
        A_c, b_c, socs, q = built
        A = sp.vstack([fx.eq, G[keep], A_c]).tocsc()
        return solve_clarabel(Conic(q=q, A=A, b=np.concatenate([fx.eq_rhs, h[keep], b_c]),
                                  n_zero=fx.eq.shape[0], n_nonneg=int(keep.sum()),
                                  soc_blocks=socs, B=fx.B, J0=fx.J0, n_inner=fx.ni))

    keep = ~loose(x_ref) if screen else np.ones(len(h), bool)
    keep[: len(fx.always)] |= fx.always
    if imposed is not None:
        # the rows the previous pass ended with (the same rows, the jerk ones re-linearised):
        # without them the second pass's first solve broke ~1.6 k rows and solved again (copp-
        # spline3, 1000 segments), and a round is a whole solve
        keep |= imposed
    raw, x, obj, rounds = "", None, np.nan, 0
    banded, start, solves = fx.kappa == 1 and kkt == "banded", x_ref, []
    for rounds in range(1, MAX_ROUNDS + 2):
        if rounds == MAX_ROUNDS + 1:
            keep[:] = True  # screening did not settle: every row
        x = None
        if banded:
            x, obj, iterations = _solve_banded(fx, s, b_guess, G[keep], h[keep], start)
            solves.append(("banded" if x is not None else "banded, not converged", iterations))
            raw = "Solved"  # the status Clarabel gives a converged solve
        if x is None:
            raw, x, obj = conic_solve(keep)
            solves.append(("clarabel", str(raw)))
        if clarabel_status(raw) not in ("optimal", "inaccurate") or x is None:
            x = None
            if keep.all():
                break
            keep[:] = True  # a screened solve that failed: every row, once
            continue
        x = start = np.asarray(x, float)
        broken = (G @ x - h > VIOLATION * (np.abs(h) + absG @ np.abs(x))) & ~keep
        if not broken.any():
            break
        keep |= broken | ~loose(x)
    return raw, x, {"rows": int(keep.sum()), "rounds": rounds, "objective": obj,
                    "solves": solves}, keep


def _solve_banded(fx: _Fixed, s, b_guess, G, h, start):
    """(x, T, iterations) of the pass by solvers/third_order/banded_ipm.py from `start`; x None
    where it does not apply or converge (the pass then goes to Clarabel)."""
    w, rest = time_weights(s, b_guess)
    c_end = tuple(0.0 if r else float(np.sqrt(b_guess[i] / fx.B))
                  for r, i in zip(rest, (0, -1), strict=True))
    ch = banded_ipm.chain(G, h, fx.eq, fx.eq_rhs, ni=fx.ni, w=w, c_end=c_end)
    if ch is None:
        return None, np.nan, 0
    xi, ok, iterations, f = banded_ipm.solve(ch, start[: 2 * fx.ni])
    if not ok:
        return None, np.nan, iterations
    x = np.zeros(fx.nx)
    x[: 2 * fx.ni] = xi
    return x, f / np.sqrt(fx.B), iterations


def profile_time(s: np.ndarray, b: np.ndarray, a: np.ndarray) -> float:
    """Travel time in the representation: 24-point Gauss-Legendre of 1/s' on moving segments,
    3 ds / s' on the rest segments (those at an end with b = 0)."""
    ds = np.diff(s)
    xt, wt = np.polynomial.legendre.leggauss(24)
    xt, wt = 0.5 * (xt + 1), 0.5 * wt
    bx = b[:-1, None] + ds[:, None] * (a[:-1, None] * (2 * xt - xt**2) + a[1:, None] * xt**2)
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = ds * (wt / np.sqrt(np.maximum(bx, 0.0))).sum(1)
    if b[0] == 0:
        dt[0] = 3 * ds[0] / np.sqrt(b[1])
    if b[-1] == 0:
        dt[-1] = 3 * ds[-1] / np.sqrt(b[-2])
    return float(dt.sum())


def profile_energy(problem: Problem, s, b, a, maps, pdyn: PathDynamics) -> float:
    """The integral of sum (tau / tau_max)^2 dt in the representation: 8-point Gauss-Legendre in s
    (dt = ds / s') on moving segments, in time on the rest segments; maps and pdyn at
    `fractions(True)`, whose inner points are those Gauss points."""
    K, F = maps["S"].shape[:2]
    n = problem.robot.n_joints
    loc = np.stack([b[:-1], a[:-1], b[1:], a[1:]], 1)
    acc, sq = (np.einsum("kpl,kl->kp", maps[m], loc)[:, 1:-1, None] for m in ("S", "Bq"))
    m, c, g = (x.reshape(K, F, n)[:, 1:-1] for x in (pdyn.m, pdyn.c, pdyn.g))
    u2 = (((m * acc + c * sq + g) / problem.tau_max) ** 2).sum(2)  # (K, 8)
    w = 0.5 * np.polynomial.legendre.leggauss(F - 2)[1]
    ds = np.diff(s)
    with np.errstate(divide="ignore", invalid="ignore"):
        e = ds * (w * u2 / np.sqrt(np.maximum(sq[..., 0], 1e-300))).sum(1)
    for k, node, end in ((0, 1, 0), (K - 1, K - 1, K)):  # rest: dt = 3 ds / s'_node
        if b[end] == 0:
            e[k] = 3 * ds[k] / np.sqrt(b[node]) * (w * u2[k]).sum()
    return float(e.sum())


def _at_points(maps, b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Bj at every point (K, F) for node values b, a."""
    loc = np.stack([b[:-1], a[:-1], b[1:], a[1:]], 1)  # (K, 4)
    return np.einsum("kpl,kl->kp", maps["Bj"], loc)


def _settled(history, screening, kappa: float) -> bool:
    """The fixed point: the cost changed by less than REL_STOP; with an energy term also when the
    solver's own objective changed by less than its relative gap tolerance -- near an energy
    optimum (flat in the speed) the recomputed cost of two answers equal to that tolerance
    differs by ~1e-5, so it would never settle to 1e-7 (measured on arch, kappa = 0)."""
    if abs(history[-2] - history[-1]) <= REL_STOP * history[-1]:
        return True
    o1, o2 = screening[-2]["objective"], screening[-1]["objective"]
    return kappa < 1 and abs(o1 - o2) <= CLARABEL_SETTINGS["tol_gap_rel"] * abs(o2)


def _pack(fx: _Fixed, b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The variable vector of node values b, a (the cone columns left at 0: no row reads them)."""
    x = np.zeros(fx.nx)
    x[: fx.ni], x[fx.ni: 2 * fx.ni] = b[1:-1] / fx.B, a[1:-1] / fx.B
    return x


class Socp3Clarabel(Solver):
    name = "socp3-clarabel"
    backends = ("clarabel",)
    family = "socp"
    description = ("jerk-limited J(kappa) SOCP in (b, a): limits at the referee's points, jerk by "
                   "conservative tangents, re-linearised to a fixed point (Clarabel; at kappa = 1 "
                   "a banded interior-point method)")
    supports = Supports(mixed_cost=True, final_time=False, jerk_limits=True, boundary_speeds=True)
    params = {"grid": 400, "passes": 12, "interior": True, "screen": True, "kkt": "banded"}
    bytes_per_node = 2e5

    def _solve(self, problem: Problem, dyn: PathDynamics, *, grid, passes, interior,
               screen=True, kkt="banded") -> Solution:
        if not (isinstance(passes, int) and passes >= 1):
            raise ValueError(f"{self.name}: passes must be an integer >= 1, got {passes!r}")
        s = dyn.s
        if len(s) < 4:
            raise ValueError(f"{self.name}: needs at least 3 segments")
        why = boundary_reason(problem)
        if why:
            return Solution(self.name, "infeasible", message=why)
        second = solve_socp("socp-clarabel", replace(problem, j_lo=None, j_hi=None), dyn,
                            solve_conic)
        if second.status != "optimal":
            return Solution(self.name, second.status,
                            message=f"second-order seed: {second.message}")
        frac = fractions(bool(interior))
        b_ref = second.sd**2
        b_ref[0], b_ref[-1] = problem.sd_start**2, problem.sd_end**2  # exactly the constants
        rest = (b_ref[0] == 0, b_ref[-1] == 0)
        maps, pdyn = self._points(problem, s, frac, rest)
        B = float(np.median(b_ref[1:-1]))
        fx = _Fixed(problem, s, dyn, pdyn=pdyn, maps=maps, B=B, cap=100 * float(b_ref.max()))
        energy = (maps, pdyn) if interior else self._points(problem, s, fractions(True), rest)
        # the seed: b linear in s per segment (its own representation), a its mean slope at a node
        slope = np.diff(b_ref) / (2 * np.diff(s))
        x_ref = _pack(fx, b_ref, np.r_[0.0, 0.5 * (slope[:-1] + slope[1:]), 0.0])
        Bj_ref = b_ref[:-1, None] + (b_ref[1:] - b_ref[:-1])[:, None] * frac[None]
        if rest[0]:
            Bj_ref[0] = b_ref[1]
        if rest[1]:
            Bj_ref[-1] = b_ref[-2]
        history, times, screening, best, raw, imposed = [], [], [], None, "", None
        jerk = problem.j_hi is not None
        rows3 = JerkRows(problem, pdyn, maps, K=fx.K, F=fx.F, nx=fx.nx, ends=fx.ends) if jerk else None
        for _ in range(passes if jerk else 1):
            G, h = fx.G, fx.h
            if jerk:
                Mj, hj = rows3.at(np.maximum(Bj_ref, 1e-9 * float(Bj_ref.max())))
                G, h = sp.vstack([G, Mj * B]).tocsr(), np.r_[h, hj]
            raw, x, st, imposed = _solve_pass(fx, s, b_ref, G=G, h=h, x_ref=x_ref,
                                              screen=bool(screen), imposed=imposed, kkt=kkt)
            imposed = None if x is None or imposed.all() else imposed  # all: screening gave up
            screening.append(st)
            if x is None:
                break
            ni = fx.ni
            b = np.concatenate([[fx.ends[0]], np.maximum(x[:ni], 0.0) * B, [fx.ends[1]]])
            a = np.concatenate([[0.0], x[ni: 2 * ni] * B, [0.0]])
            T = profile_time(s, b, a)
            J = T if fx.kappa == 1 else fx.kappa * T + (1 - fx.kappa) * profile_energy(
                problem, s, b, a, *energy)
            history.append(J)
            times.append(T)
            best = (b, a, clarabel_status(raw))
            if len(history) > 1 and _settled(history, screening, fx.kappa):
                break
            b_ref, Bj_ref, x_ref = b, _at_points(maps, b, a), _pack(fx, b, a)
        if best is None:
            return Solution(self.name, clarabel_status(raw), message=f"clarabel: {raw}",
                            info={"passes": len(history), "screening": screening})
        b, a, status = best
        converged = not jerk or (len(history) > 1 and _settled(history, screening, fx.kappa))
        if status == "optimal" and not converged:
            status = "inaccurate"
        msg = "" if converged else f"no fixed point after {len(history)} pass(es)"
        return Solution(self.name, status, s=s, sd=np.sqrt(b), sdd=a, claimed_cost=history[-1],
                        message=msg, info={"passes": len(history), "pass_costs": history,
                                           "pass_times": times, "claimed_time": times[-1],
                                           "converged": converged, "interior": bool(interior),
                                           "screening": screening})

    @staticmethod
    def _points(problem: Problem, s: np.ndarray, frac: np.ndarray, rest=(True, True)):
        """(maps, dynamics) at the fractions frac of every segment (just inside a breakpoint)."""
        sp_, maps = point_maps(s, frac, rest)
        s_eval = sp_.copy()
        if problem.path.breakpoints:
            s_eval[:, 0] += BREAK_EPS
            s_eval[:, -1] -= BREAK_EPS
        return maps, problem.dynamics(np.clip(s_eval.ravel(), 0.0, 1.0))
