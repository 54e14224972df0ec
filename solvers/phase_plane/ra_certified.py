"""ra-certified: reachability analysis whose limits hold on the whole of every segment.

TOPP-RA's backward controllable sets and greedy forward pass (solvers.phase_plane.reach) over the
exact two-variable LP of solvers.phase_plane.lp2d.  On segment i the path acceleration u_i is
constant, so at fraction sigma of it s'^2 = x_i + 2 sigma ds_i u_i and every limit row
a u + b s'^2 + c (a, b, c at that s) is linear in the stage's (x_i, u_i):

    r(sigma) = alpha(sigma) u + beta(sigma) x + gamma(sigma),   alpha = a + 2 sigma ds b,
    beta = b, gamma = c  (each over the row's half-width h, so |r| <= 1),

and so is a joint velocity, w(sigma) s'^2 <= 1 with w = (q' / v)^2 for the limit q' moves
towards.  `certify=True`: the rows are imposed at the k + 1 points sigma_j = j / k (the segment's two
nodes among them), each tightened by how far the row can bow between two points: on a sub-interval
of width 1 / k, |r - its chord| <= max|r''| / (8 k^2), and r'' <= |u| |alpha''| + x |beta''| + |gamma''|
(x >= 0), the second derivatives taken as MARGIN times the largest second difference of the
samples within two points either side.  The margin is linear in (x, |u|), so each side of a row
stays two half-planes (u >= 0, u <= 0).  Where a row peaks too sharply for the points to see
(solvers.interior_peaks) its peak is one more point.  `certify=False`: the rows at the referee's
k Gauss-Legendre fractions (and the peaks) without margin, the rows socp-clarabel imposes with
`interior=k`; `interior=0`: the nodes only (TOPP-RA with the interpolation discretisation).
`exact=True`: where a row the greedy pass is not exact for binds at its profile (a joint velocity
inside a segment: solvers.phase_plane.chain_ipm), the convex optimum over the same rows instead.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.chord_bound import MARGIN, chord_margins, exact_path_ends  # noqa: F401 (MARGIN: read here too)
from solvers.feasibility import SLACK
from solvers.interior_peaks import bumpy, knot_segments, peak_fractions, sample_rows
from solvers.phase_plane.chain_ipm import NEAR, greedy_is_exact, node_rows, polish, travel_time, worst_excess
from solvers.phase_plane.ra_rows import Labels, assemble
from solvers.phase_plane.reach import STRIP_HI, STRIP_LO, controllable, forward, polygon_rows
from solvers.problem import Problem, Solution, gauss_fractions
from solvers.worst_point import worst_points

REFINE_ROUNDS = 12  # worst-point rounds at most (each one more solve): the out-and-back CSV takes 5
# a worst point is imposed while it breaks a limit by more than this: ten times the rows' SLACK, so
# a point on its limit (an imposed one among them) is not added again
REFINE_TOL = 10 * SLACK
X_CAP = 1e6  # s'^2 where no joint bounds it: this times the median finite velocity-curve value


def _vel_weights(problem: Problem, dq: np.ndarray) -> np.ndarray:
    """w = (q' / v)^2 per joint, v the limit q' moves towards: w s'^2 <= 1 is the velocity row."""
    return problem.velocity_ratio(dq) ** 2


def sample_points(problem: Problem, dyn: PathDynamics, k: int, certify: bool):
    """Per segment the fractions sigma (N, J), the limit rows a, b, c over h (N, J, r), the
    velocity weights w (N, J, n), `use` (N, J) and how many leading columns are the uniform
    points (the ones with margins; 0 without certify), the seconds the path dynamics at the
    points inside the segments took, and the segments refined at the profile's worst point."""
    rows, end = problem.limit_rows(dyn), problem.limit_rows(dyn.end)
    N = len(dyn.s) - 1
    s0, s1 = dyn.s[:-1], dyn.s[1:]
    h = rows.h if len(rows.h) else np.ones(0)
    frac = (np.arange(1, k) / k if certify else gauss_fractions(k)[0]) if k > 0 else np.zeros(0)
    t_dyn = 0.0  # seconds of the path dynamics inside the segments and of the peak search
    if k > 0:
        t0 = time.perf_counter()
        a, b, c, _, dq, _ = sample_rows(problem, s0, s1, np.tile(frac, (N, 1)))
        t_dyn = time.perf_counter() - t0
    else:  # the nodes only
        a = b = c = np.zeros((N, 0, len(rows.h)))
        dq = np.zeros((N, 0, dyn.dq.shape[1]))
    cat = lambda x0, x, x1: np.concatenate([x0[:, None], x, x1[:, None]], axis=1)  # noqa: E731
    sig = cat(np.zeros(N), np.tile(frac, (N, 1)), np.ones(N))  # [node, fractions, node]
    A, B, C = (cat(x0[:-1] / h, x / h, x1[1:] / h) for x0, x, x1 in
               ((rows.a, a, end.a), (rows.b, b, end.b), (rows.c, c, end.c)))
    DQ = cat(dyn.dq[:-1], dq, dyn.end.dq[1:])
    use = np.ones(sig.shape, bool)
    refine, fine = np.zeros(0, int), np.zeros(0, bool)
    if k > 0 and len(rows.h):
        t0 = time.perf_counter()
        # bumps are looked for among the nodes' samples too (a cusp right beside a node stands
        # out of no line through the points inside alone), and such a segment is refined even
        # where its sharpest point is the node: the row s'^2 mixes in can still peak inside it.
        # Without certify the Gauss points have no uniform spacing: the points inside only.
        inner = slice(None) if certify else slice(1, -1)
        got = peak_fractions(problem, s0, s1, sig[:, inner], B[:, inner])
        peak = np.isfinite(got)
        if certify:
            rough, knots = bumpy(B), knot_segments(problem, dyn.s)
            refine = np.flatnonzero(rough | knots)
            fine = rough[refine]
        if peak.any():  # one more column: the sharp peak (padding where no row peaks)
            na, nb, nc, _, ndq, _ = sample_rows(problem, s0[peak], s1[peak], got[peak][:, None])
            extra = [np.zeros((N, 1) + x.shape[2:]) for x in (sig, A, B, C, DQ)]
            extra[0][peak, 0] = got[peak]
            for x, y in zip(extra[1:], (na / h, nb / h, nc / h, ndq), strict=True):
                x[peak] = y
            sig, A, B, C, DQ = (np.concatenate([x, y], axis=1) for x, y in
                                zip((sig, A, B, C, DQ), extra, strict=True))
            use = np.concatenate([use, peak[:, None]], axis=1)
        t_dyn += time.perf_counter() - t0
    uniform = k + 1 if certify and k > 0 else 0
    return Points(sig, A, B, C, _vel_weights(problem, DQ), use, uniform, t_dyn, refine, fine)


@dataclass
class Points:
    """Where a stage's rows are imposed: fractions sig (N, J) of each segment, the rows there
    (a, b, c over h: A, B, C (N, J, r)), the velocity weights w (N, J, n), use (N, J) (False:
    padding), the leading `uniform` columns carry margins; t_dyn: the seconds the path dynamics
    inside the segments took; peaks: the segments refined (whose samples are bumpy, or with a path
    knot inside); fine: which of them are bumpy (solvers.worst_point scans those finer)."""

    sig: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    w: np.ndarray
    use: np.ndarray
    uniform: int
    t_dyn: float
    peaks: np.ndarray
    fine: np.ndarray


def with_column(problem: Problem, dyn: PathDynamics, pts: Points, segs, frac) -> Points:
    """`pts` and one more point, at fraction frac[i] of segment segs[i] (padding elsewhere)."""
    N = len(dyn.s) - 1
    a, b, c, h, dq, _ = sample_rows(problem, dyn.s[:-1][segs], dyn.s[1:][segs], frac[:, None])
    h = h if len(h) else np.ones(0)
    col = [np.zeros((N, 1) + x.shape[2:]) for x in (a, a, a, dq)]
    for x, y in zip(col, (a / h, b / h, c / h, _vel_weights(problem, dq)), strict=True):
        x[segs] = y
    sig, use = np.zeros((N, 1)), np.zeros((N, 1), bool)
    sig[segs, 0], use[segs, 0] = frac, True
    cat = lambda x, y: np.concatenate([x, y], axis=1)  # noqa: E731
    return replace(pts, sig=cat(pts.sig, sig), A=cat(pts.A, col[0]), B=cat(pts.B, col[1]),
                   C=cat(pts.C, col[2]), w=cat(pts.w, col[3]), use=cat(pts.use, use))


def stage_rows(problem: Problem, dyn: PathDynamics, pts: Points):
    """Every stage's half-planes P x + Q u <= R (S, m) and its box, and a label table
    (what each row is, its point) for the reasons."""
    s = dyn.s
    ds = np.diff(s)
    sig, A, B, C, w, use, uniform = pts.sig, pts.A, pts.B, pts.C, pts.w, pts.use, pts.uniform
    k = uniform - 1
    N, J, r = A.shape
    n = w.shape[2]
    g = 2 * sig * ds[:, None]  # s'^2 at sigma is x + g u
    al, be, ga = A + B * g[:, :, None], B, C
    vl, vb = w * g[:, :, None], w
    zero = np.zeros_like
    mal, mbe, mga, mvl, mvb = zero(al), zero(be), zero(ga), zero(vl), zero(vb)
    if uniform:
        U = slice(0, uniform)
        mal[:, U], mbe[:, U], mga[:, U] = (chord_margins(f[:, U], k) for f in (al, be, ga))
        mvl[:, U], mvb[:, U] = (chord_margins(f[:, U], k) for f in (vl, vb))
        for m in (mal, mbe, mga, mvl, mvb):  # the path's two ends exactly (boundary speeds)
            exact_path_ends(m, k)
    c3 = np.ascontiguousarray
    P, Q, R = assemble(c3(al), c3(be), c3(ga), c3(vl), c3(vb),
                       tuple(c3(x) for x in (mal, mbe, mga, mvl, mvb)), c3(use), bool(uniform),
                       ds, SLACK)
    what = Labels(J, r, n, bool(uniform))
    X = problem.speed_limit(dyn) ** 2
    fin = np.isfinite(X)
    cap = X_CAP * (np.median(X[fin]) if fin.any() else 1.0)
    X = np.minimum(X, cap) * (1 + 2 * SLACK)
    box = np.stack([np.zeros(N), X[:-1], -X[:-1] / (2 * ds), X[1:] / (2 * ds)], axis=1)
    return (np.ascontiguousarray(P), np.ascontiguousarray(Q), np.ascontiguousarray(R),
            np.ascontiguousarray(box), ds, sig, what, cap)


def describe(problem: Problem, label: int, what, sig, dyn: PathDynamics, i: int) -> str:
    """One row of stage i in words."""
    if label == STRIP_HI:
        return "the fastest speeds from which the end can still be reached"
    if label == STRIP_LO:
        return "the slowest speeds from which the end can still be reached"
    if label < 0:
        return "the joint velocity limits at a node"
    kind, side, j, idx = what[label]
    at = dyn.s[i] + sig[i, j] * (dyn.s[i + 1] - dyn.s[i])
    if kind == "velocity":
        return f"joint {idx + 1}'s velocity limit at s = {at:.6g}"
    if kind == "rest":
        return f"s' >= 0 at s = {dyn.s[i + 1]:.6g}"
    rows = problem.limit_rows(dyn)
    return (f"joint {rows.joint[idx] + 1}'s {'upper' if side > 0 else 'lower'} "
            f"{rows.kind[idx]} limit at s = {at:.6g}")


class RaCertified(Solver):
    name = "ra-certified"
    family = "phase-plane"
    description = "TOPP-RA over an exact compiled 2-D LP, every limit certified on the whole segment"
    supports = Supports(mixed_cost=False, final_time=False, boundary_speeds=True)
    params = {"grid": 400, "interior": 8, "certify": True, "exact": True}
    bytes_per_node = 2e4

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, interior, certify,
               exact) -> Solution:
        t0 = time.perf_counter()
        pts = sample_points(problem, dyn, interior, certify)
        t_rows = time.perf_counter() - t0
        info = {"interior_dynamics_s": pts.t_dyn, "refine_rounds": 0}
        while True:
            sol, x = self._pass(problem, dyn, pts, info, exact)
            if x is None or not (certify and pts.peaks.size) or info["refine_rounds"] == REFINE_ROUNDS:
                break
            # where a row's samples are too bumpy for the margins: the profile's own worst point
            # of each such segment, added while any breaks a limit (cutting planes)
            t1 = time.perf_counter()
            frac, worst = worst_points(problem, dyn, x, pts.peaks, pts.fine)
            bad = worst > 1 + REFINE_TOL
            info["interior_dynamics_s"] += time.perf_counter() - t1
            if not bad.any():
                break
            pts = with_column(problem, dyn, pts, pts.peaks[bad], frac[bad])
            info["refine_rounds"] += 1
        info["rows_s"] = t_rows
        return sol

    def _pass(self, problem: Problem, dyn: PathDynamics, pts: Points, info: dict, exact: bool):
        """Both passes over the rows at `pts`: (Solution, s'^2 at the nodes or None)."""
        P, Q, R, box, ds, sig, what, cap = stage_rows(problem, dyn, pts)
        S, m = P.shape
        V, L = np.empty((S, m + 7, 2)), np.empty((S, m + 7), np.int64)
        nv = np.zeros(S, np.int64)
        x_end, x_start = problem.sd_end**2, problem.sd_start**2
        K, stage, why = controllable(P, Q, R, box, ds, x_end, V, L, nv)
        info["rows_per_stage"] = int(m)
        if stage >= 0:
            words = [describe(problem, int(x), what, sig, dyn, stage) for x in why]
            return Solution(self.name, "infeasible", info=info | {"empty_at": float(dyn.s[stage])},
                            message=f"the controllable set is empty at s = {dyn.s[stage]:.6g}: "
                                    f"{words[0]} cannot be met with {words[1]} and "
                                    f"{words[2]}"), None
        lo, hi = K[0]
        if not lo * (1 - 1e-9) - 1e-12 <= x_start <= hi * (1 + 1e-9) + 1e-12:
            return Solution(self.name, "infeasible", info=info | {"empty_at": 0.0},
                            message=f"the start speed sd_start = {problem.sd_start:.6g} is outside "
                                    f"the speeds from which the end can be reached, s' in "
                                    f"[{np.sqrt(lo):.6g}, {np.sqrt(hi):.6g}] at s = 0"), None
        x = forward(V, nv, K, ds, x_start)
        if np.any(x >= cap * (1 - 1e-9)):
            return Solution(self.name, "failed", info=info,
                            message="no limit bounds the path speed somewhere (s'^2 at its cap)"), None
        if exact:
            x = _exact(x, (P, Q, R, box, ds), (L, nv), info)
        sd = np.sqrt(np.maximum(x, 0.0))
        stop = np.flatnonzero(sd[:-1] + sd[1:] <= 0.0)
        if stop.size:  # standing still on a whole segment: no finite travel time
            i = int(stop[0])
            return Solution(self.name, "failed", info=info,
                            message=f"the profile stops on the segment [{dyn.s[i]:.6g}, "
                                    f"{dyn.s[i + 1]:.6g}] ({stop.size} such segments): s' = 0 at "
                                    f"both its nodes, so no finite travel time"), None
        T = float(np.sum(2 * ds / (sd[:-1] + sd[1:])))
        if not np.isfinite(T):
            return Solution(self.name, "failed", info=info, message=f"travel time {T}"), None
        return Solution(self.name, "optimal", s=dyn.s, sd=sd, claimed_cost=T, info=info), x


def _exact(x: np.ndarray, rows: tuple, edges: tuple, info: dict) -> np.ndarray:
    """The convex optimum over the same rows where a row the greedy pass is not exact for (not
    closed under the componentwise max: solvers.phase_plane.chain_ipm) binds at its profile x;
    x itself elsewhere, or where the chain method finds nothing better.  rows: the stages'
    P, Q, R, box and ds (stage_rows); edges: the stage polygons' edge labels and counts.  Only
    the rows on a polygon edge enter (the same set: the rest are implied), and the answer is
    taken only where every row holds at it, to rounding."""
    P, Q, R, box, ds = rows
    X = np.concatenate([box[:, 1], box[-1:, 3] * 2 * ds[-1:]])  # the nodes' speed caps
    al, be, rho = node_rows(*polygon_rows(P, Q, R, *edges), ds, X)
    info["greedy_cost"], info["exact_iterations"], info["exact_s"] = travel_time(x, ds), 0, 0.0
    if greedy_is_exact(x, al, be, rho):
        return x
    t0 = time.perf_counter()
    y, info["exact_iterations"], converged = polish(x, ds, al, be, rho)
    # the method is sensitive to its rows (a restart after a cut can fail): then these rows all at
    # once, and failing that every row, cut in as before
    for rows, near in ((lambda: (al, be, rho), None), (lambda: node_rows(P, Q, R, ds, X), NEAR)):
        if converged:
            break
        y, steps, converged = polish(x, ds, *rows(), near=near)  # every row: built only if needed
        info["exact_iterations"] += steps
    info["exact_s"] = time.perf_counter() - t0
    if y is None or worst_excess(y, P, Q, R, ds) > 1e-12:
        return x
    return y
