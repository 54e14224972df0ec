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
from solvers.feasibility import SLACK
from solvers.interior_peaks import rows_with_peaks, sample_rows
from solvers.phase_plane.chain_ipm import greedy_is_exact, node_rows, polish, travel_time
from solvers.phase_plane.ra_refine import REFINE_ROUNDS, worst_points
from solvers.phase_plane.reach import STRIP_HI, STRIP_LO, controllable, forward
from solvers.problem import Problem, Solution, gauss_fractions

MARGIN = 2.0  # the bound on |f''| over a sub-interval: this times the nearby second differences
X_CAP = 1e6  # s'^2 where no joint bounds it: this times the median finite velocity-curve value


def _vel_weights(problem: Problem, dq: np.ndarray) -> np.ndarray:
    """w = (q' / v)^2 per joint, v the limit q' moves towards: w s'^2 <= 1 is the velocity row."""
    return problem.velocity_ratio(dq) ** 2


def sample_points(problem: Problem, dyn: PathDynamics, k: int, certify: bool):
    """Per segment the fractions sigma (N, J), the limit rows a, b, c over h (N, J, r), the
    velocity weights w (N, J, n), `use` (N, J) and how many leading columns are the uniform
    points (the ones with margins; 0 without certify), and the seconds the path dynamics at the
    points inside the segments took."""
    rows, end = problem.limit_rows(dyn), problem.limit_rows(dyn.end)
    N = len(dyn.s) - 1
    h = rows.h if len(rows.h) else np.ones(0)
    node = [(rows.a[:-1], rows.b[:-1], rows.c[:-1], dyn.dq[:-1]),
            (end.a[1:], end.b[1:], end.c[1:], dyn.end.dq[1:])]
    if k <= 0:
        inner, theta, t_dyn = None, np.zeros((N, 0)), 0.0
    else:
        frac = np.arange(1, k) / k if certify else gauss_fractions(k)[0]
        theta = np.tile(frac, (N, 1))
        t0 = time.perf_counter()
        theta, a, b, c, _, dq, _, peak = rows_with_peaks(problem, dyn.s[:-1], dyn.s[1:], theta)
        t_dyn = time.perf_counter() - t0
        inner = (a, b, c, dq, peak)
    cols = [(np.zeros(N), *node[0])]
    if inner is not None:
        a, b, c, dq, peak = inner
        cols += [(theta[:, j], a[:, j], b[:, j], c[:, j], dq[:, j]) for j in range(theta.shape[1])]
    nfrac = 0 if k <= 0 else (k - 1 if certify else k)
    cols.insert(1 + nfrac, (np.ones(N), *node[1]))  # [node, fractions, node, peak]
    sig = np.stack([x[0] for x in cols], axis=1)
    A, B, C, DQ = (np.stack([x[i] for x in cols], axis=1) for i in range(1, 5))
    use = np.ones(sig.shape, bool)
    if inner is not None and inner[4] is not None:
        use[:, nfrac + 2] = inner[4]  # the peak column (padding where no row peaks)
    uniform = k + 1 if certify and k > 0 else 0
    peaks = np.zeros(0, int) if inner is None or inner[4] is None else np.flatnonzero(inner[4])
    return Points(sig, A / h, B / h, C / h, _vel_weights(problem, DQ), use, uniform, t_dyn, peaks)


@dataclass
class Points:
    """Where a stage's rows are imposed: fractions sig (N, J) of each segment, the rows there
    (a, b, c over h: A, B, C (N, J, r)), the velocity weights w (N, J, n), use (N, J) (False:
    padding), the leading `uniform` columns carry margins; t_dyn: the seconds the path dynamics
    inside the segments took; peaks: the segments where a row peaks sharply."""

    sig: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    w: np.ndarray
    use: np.ndarray
    uniform: int
    t_dyn: float
    peaks: np.ndarray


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


def _margins(f: np.ndarray, k: int) -> np.ndarray:
    """Per uniform point (axis 1, k + 1 of them) the bound on how far f bows between it and its
    neighbours: MARGIN / 8 times the largest |second difference| within two points either side."""
    if k < 2:
        raise ValueError("certify needs interior >= 2 (three points a segment)")
    d2 = np.abs(f[:, :-2] - 2 * f[:, 1:-1] + f[:, 2:])  # at points 1 .. k - 1
    d2 = np.concatenate([d2[:, :1], d2, d2[:, -1:]], axis=1)  # the ends take their neighbour's
    pad = np.concatenate([d2[:, :1], d2[:, :1], d2, d2[:, -1:], d2[:, -1:]], axis=1)
    near = np.max(np.stack([pad[:, j:j + k + 1] for j in range(5)]), axis=0)
    return MARGIN / 8.0 * near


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
        mal[:, U], mbe[:, U], mga[:, U] = (_margins(f[:, U], k) for f in (al, be, ga))
        mvl[:, U], mvb[:, U] = (_margins(f[:, U], k) for f in (vl, vb))
        # the path's two ends, where a boundary speed may sit right on a limit, are imposed
        # exactly: on an interval [0, 1/k] the bow tau (1 - tau) r''/(2 k^2) is also below
        # (1 - tau) r_0 + tau (r_1 + r''/(2 k^2)), so point 0 needs no margin if point 1 takes
        # four times its own
        for m in (mal, mbe, mga, mvl, mvb):
            m[0, 1], m[-1, k - 1] = 4 * m[0, 1], 4 * m[-1, k - 1]
            m[0, 0], m[-1, k] = 0.0, 0.0
    signs = (1.0, -1.0) if uniform else (1.0,)
    P, Q, R, what = [], [], [], []
    for side in (1.0, -1.0):  # upper and lower side of every limit row
        for sg in signs:
            P.append(side * be + mbe)
            Q.append(side * al + sg * mal)
            R.append(1.0 - side * ga - mga)
            what += [("row", side, j, i) for j in range(J) for i in range(r)]
    for sg in signs:
        P.append(vb + mvb)
        Q.append(vl + sg * mvl)
        R.append(np.ones_like(vb))
        what += [("velocity", 1.0, j, i) for j in range(J) for i in range(n)]
    P = np.concatenate([x.reshape(N, -1) for x in P], axis=1)
    Q = np.concatenate([x.reshape(N, -1) for x in Q], axis=1)
    R = np.concatenate([x.reshape(N, -1) for x in R], axis=1)
    pad = np.concatenate([np.repeat(use, r, axis=1)] * (2 * len(signs))
                         + [np.repeat(use, n, axis=1)] * len(signs), axis=1)
    # a state on a limit is allowed, rounding included (a boundary speed given at the cap)
    P, Q, R = np.where(pad, P, 0.0), np.where(pad, Q, 0.0), np.where(pad, R + SLACK, 1.0)
    # s'^2 >= 0 at the segment's far end
    P = np.concatenate([P, -np.ones((N, 1))], axis=1)
    Q = np.concatenate([Q, -2 * ds[:, None]], axis=1)
    R = np.concatenate([R, np.zeros((N, 1))], axis=1)
    what.append(("rest", 1.0, J - 1, 0))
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
        for _ in range(REFINE_ROUNDS + 1):
            sol, x = self._pass(problem, dyn, pts, info, exact)
            if x is None or not (certify and pts.peaks.size):
                break
            # where a row peaks too sharply for the margins: the profile's own worst point of
            # each such segment, added while any breaks a limit (cutting planes)
            t1 = time.perf_counter()
            frac, worst = worst_points(problem, dyn, x, pts.peaks)
            bad = worst > 1 + 1e-9
            if not bad.any():
                break
            pts = with_column(problem, dyn, pts, pts.peaks[bad], frac[bad])
            info["refine_rounds"] += 1
            info["interior_dynamics_s"] += time.perf_counter() - t1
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
            x = _exact(x, (P, Q, R, box, ds), info)
        sd = np.sqrt(np.maximum(x, 0.0))
        T = float(np.sum(2 * ds / np.maximum(sd[:-1] + sd[1:], 1e-300)))
        if not np.isfinite(T):
            return Solution(self.name, "failed", info=info, message=f"travel time {T}"), None
        return Solution(self.name, "optimal", s=dyn.s, sd=sd, claimed_cost=T, info=info), x


def _exact(x: np.ndarray, rows: tuple, info: dict) -> np.ndarray:
    """The convex optimum over the same rows where a row the greedy pass is not exact for (not
    closed under the componentwise max: solvers.phase_plane.chain_ipm) binds at its profile x;
    x itself elsewhere, or where the chain method finds nothing better.  rows: the stages'
    P, Q, R, box and ds (stage_rows)."""
    P, Q, R, box, ds = rows
    X = np.concatenate([box[:, 1], box[-1:, 3] * 2 * ds[-1:]])  # the nodes' speed caps
    al, be, rho = node_rows(P, Q, R, ds, X)
    info["greedy_cost"], info["exact_iterations"], info["exact_s"] = travel_time(x, ds), 0, 0.0
    if greedy_is_exact(x, al, be, rho):
        return x
    t0 = time.perf_counter()
    y, info["exact_iterations"] = polish(x, ds, al, be, rho)
    info["exact_s"] = time.perf_counter() - t0
    return x if y is None else y
