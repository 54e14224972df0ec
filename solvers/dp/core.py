"""The Bellman recursion shared by both dynamic programmes (Singh & Leu, Shin & McKay).

Both walk the path nodes k = N-1 .. 0 with a set of candidate path speeds at each node (levels,
shape (N+1, Nv)); a transition (k, j) -> (k+1, j') has constant path acceleration
a = (sd'^2 - sd^2) / (2 ds), its limit rows are checked at both ends of the segment and (by default,
`check="interior"`) at 8 points inside it, where the referee also looks, and it costs
dt * (kappa + (1 - kappa) mean(u^2 at both ends)).
The families differ only in their levels, in the segment-time formula
dt = 2 D_k / (alpha_k sd + beta_k sd') and in which joints are checked inside the loop.

Torque feasibility is an interval test on a, because tau is linear in a for a fixed start (or end)
speed: the windows are computed once per node, vectorised, and the Nv x Nv sweep per segment is a
compiled loop (numba): numpy temporaries over 80 x 80 cost ~4x more than the arithmetic.
"""

from __future__ import annotations

import numba
import numpy as np

from robots.base import PathDynamics
from solvers.dp.interior import CHECKS, interior_rows, no_interior
from solvers.problem import LimitRows, Problem


@numba.njit(cache=True)
def _windows(m, c, g, tau, b):  # pragma: no cover -- compiled
    K, nv = b.shape
    nj = m.shape[1]
    lo = np.full((K, nv), -np.inf)
    hi = np.full((K, nv), np.inf)
    for k in range(K):
        for j in range(nv):
            for i in range(nj):
                rest = c[k, i] * b[k, j] + g[k, i]
                up, dn = tau[i] - rest, -tau[i] - rest  # m a must lie in [dn, up]
                mi = m[k, i]
                if mi > 0.0:
                    lo[k, j] = max(lo[k, j], dn / mi)
                    hi[k, j] = min(hi[k, j], up / mi)
                elif mi < 0.0:
                    lo[k, j] = max(lo[k, j], up / mi)
                    hi[k, j] = min(hi[k, j], dn / mi)
                elif up < 0.0 or dn > 0.0:  # m = 0: the speed alone breaks the limit
                    hi[k, j] = -np.inf
    return lo, hi


def accel_windows(rows: LimitRows, b: np.ndarray, sel: np.ndarray):
    """Intervals [lo, hi] (each (N+1, Nv)) of path accelerations with |a s'' + b_row s'^2 + c| <= h
    for the limit rows `sel`.

    b: squared speeds (N+1, Nv).  A row whose a is zero constrains b alone (hi = -inf marks a
    speed that breaks it whatever s'' is).
    """
    pick = np.ascontiguousarray
    return _windows(pick(rows.a[:, sel]), pick(rows.b[:, sel]), pick(rows.c[:, sel]),
                    pick(rows.h[sel], dtype=float), pick(b, dtype=float))


def u2_coeffs(dyn: PathDynamics, b: np.ndarray, inv_tau: np.ndarray):
    """sum_i u_i^2 = A a^2 + 2 B(b) a + C(b) at every node: A (N+1,), B and C (N+1, Nv)."""
    m, c, g = dyn.m * inv_tau, dyn.c * inv_tau, dyn.g * inv_tau
    rest = c[:, None, :] * b[:, :, None] + g[:, None, :]
    return (m * m).sum(1), np.einsum("kji,ki->kj", rest, m), (rest**2).sum(2)


@numba.njit(cache=True)
def _holds_inside(k, a, b0, b1, theta, Ai, Bi, Ci, h, vb):  # pragma: no cover -- compiled
    """Whether the transition with path acceleration a from b0 to b1 keeps every checked row and
    joint velocity at segment k's interior points theta[k] (b is linear in s on a segment)."""
    for m in range(theta.shape[1]):
        bm = b0 + theta[k, m] * (b1 - b0)
        if bm > vb[k, m]:
            return False
        for r in range(h.shape[0]):
            val = Ai[k, m, r] * a + Bi[k, m, r] * bm + Ci[k, m, r]
            if val > h[r] or val < -h[r]:
                return False
    return True


@numba.njit(cache=True)
def _first_level(bn, bx, inv2ds, lo):  # pragma: no cover -- compiled
    """The first j with (bn[j] - bx) * inv2ds >= lo: bn ascends, so the levels below it form a
    prefix (the same floating-point test as the sweep's, so nothing it would accept is skipped)."""
    left, right = 0, bn.shape[0]
    while left < right:
        mid = (left + right) // 2
        if (bn[mid] - bx) * inv2ds < lo:
            left = mid + 1
        else:
            right = mid
    return left


# The interior rows as an interval on the end's squared speed b1 (for a fixed start b0 every row
# is linear in b1).  The interval is computed with a margin SLACK * (size of the row's terms), far
# above the rounding error of either form (~1e-15 of it): inside the narrowed interval ("sure") a
# transition holds in `_holds_inside`'s own arithmetic, outside the widened one ("possible") it
# fails there; only the thin shell between is decided by `_holds_inside` itself, so the sweep
# accepts exactly the transitions the point-by-point check accepts.
SLACK = 1e-9


@numba.njit(cache=True)
def _segment_lines(k, inv2ds, bscale, theta, Ai, Bi, Ci, h, vb, rl, vl):  # pragma: no cover
    """Segment k's interior limits as lines in (b0, b1), computed once per segment: row (m, r) is
    ca b1 + (ci + g b0) within +-h, with margin t0 + t1 b0 (rl[n] = ca, 1 / ca, ci, g, h, t0, t1);
    the velocity at point m is b1 <= p - q b0 with margin t0 + t1 b0 (vl[m] = p, q, t0, t1, th).
    bscale bounds the end's squared speeds, so the margins bound every term the check adds."""
    n = 0
    for m in range(theta.shape[1]):
        th = theta[k, m]
        v = vb[k, m]
        if th > 0.0 and v < np.inf:
            vl[m, 0], vl[m, 1] = v / th, (1.0 - th) / th
            vl[m, 2], vl[m, 3] = SLACK * (v + bscale) / th, SLACK / th
        else:
            vl[m, 0], vl[m, 1], vl[m, 2], vl[m, 3] = np.inf, 0.0, 0.0, 0.0
        vl[m, 4] = th
        for r in range(h.shape[0]):
            ai, bi, ci = Ai[k, m, r], Bi[k, m, r], Ci[k, m, r]
            ca = ai * inv2ds + bi * th
            rl[n, 0], rl[n, 1] = ca, (1.0 / ca if ca != 0.0 else 0.0)
            rl[n, 2], rl[n, 3], rl[n, 4] = ci, bi * (1.0 - th) - ai * inv2ds, h[r]
            scale = abs(ai) * inv2ds + abs(bi)
            rl[n, 5] = SLACK * (scale * bscale + abs(ci) + h[r])
            rl[n, 6] = SLACK * scale
            n += 1


@numba.njit(cache=True)
def _inside_interval(bx, rl, vl, vb_k):  # pragma: no cover -- compiled
    """(sure_lo, sure_hi, poss_lo, poss_hi) on b1 for the start squared speed bx of the segment
    whose lines `_segment_lines` gave (vb_k: its interior velocity bounds)."""
    slo, shi, plo, phi = -np.inf, np.inf, -np.inf, np.inf
    for m in range(vl.shape[0]):
        if vl[m, 0] < np.inf:
            x = vl[m, 0] - vl[m, 1] * bx
            d = vl[m, 2] + vl[m, 3] * bx
            shi, phi = min(shi, x - d), min(phi, x + d)
        elif vl[m, 4] == 0.0 and bx > vb_k[m]:  # th = 0: the check reads bx itself, exactly
            return 1.0, 0.0, 1.0, 0.0
    for n in range(rl.shape[0]):
        ca, inv, hr = rl[n, 0], rl[n, 1], rl[n, 4]
        cst = rl[n, 2] + rl[n, 3] * bx
        tol = rl[n, 5] + rl[n, 6] * bx
        if ca != 0.0:
            e1, e2 = (-hr - cst) * inv, (hr - cst) * inv
            d = tol * abs(inv)
            lo_, hi_ = (e1, e2) if ca > 0.0 else (e2, e1)
            slo, shi = max(slo, lo_ + d), min(shi, hi_ - d)
            plo, phi = max(plo, lo_ - d), min(phi, hi_ + d)
        elif abs(cst) > hr + tol:
            return 1.0, 0.0, 1.0, 0.0
        elif abs(cst) > hr - tol:
            slo, shi = 1.0, 0.0  # undecided for every b1: the exact check decides
    return slo, shi, plo, phi


@numba.njit(cache=True)
def _last_level(bn, bx, inv2ds, hi, j0, j1):  # pragma: no cover -- compiled
    """The last j in [j0, j1) with (bn[j] - bx) * inv2ds <= hi (j0 - 1 when none), the sweep's
    own test, as `_first_level` does for the lower bound."""
    left, right = j0, j1
    while left < right:
        mid = (left + right) // 2
        if (bn[mid] - bx) * inv2ds > hi:
            right = mid
        else:
            left = mid + 1
    return left - 1


@numba.njit(cache=True)
def _sweep(levels, b, valid, lo, hi, lo_e, hi_e, ds, D, alpha, beta, kappa,
           A, B, C, Ae, Be, Ce, theta, Ai, Bi, Ci, h, vb, search):  # pragma: no cover -- compiled
    """The backward recursion.  Each start level's end levels run from the top down, so the first
    admissible one is usually the best and the rest fail `tot <= best` before any interior work;
    `<=` keeps the lowest level among equal costs, as an ascending scan with `<` would.  With
    `search`, the end levels outside the start window and outside the interior rows' possible
    interval are cut off by bisection before the scan."""
    N1, nv = levels.shape
    N = N1 - 1
    V = np.full(nv, np.inf)
    for j in range(nv):
        if valid[N, j]:  # `bellman` leaves valid only the end's level (its boundary speed)
            V[j] = 0.0
    ptr = np.zeros((N, nv), dtype=np.int32)
    Vn = np.empty(nv)
    visits, exact, sure = 0, 0, 0
    interior = theta.shape[1] > 0
    rl = np.empty((theta.shape[1] * h.shape[0], 7))
    vl = np.empty((theta.shape[1], 5))
    for k in range(N - 1, -1, -1):
        inv2ds = 0.5 / ds[k]
        bn = b[k + 1]
        if interior:
            _segment_lines(k, inv2ds, bn[nv - 1], theta, Ai, Bi, Ci, h, vb, rl, vl)
        for i in range(nv):
            best, arg = np.inf, 0
            if valid[k, i]:
                x, bx = levels[k, i], b[k, i]
                slo, shi = -np.inf, np.inf
                j0, j1 = 0, nv - 1
                if interior:
                    slo, shi, plo, phi = _inside_interval(bx, rl, vl, vb[k])
                if search:
                    lo_a = lo[k, i]
                    j0 = _first_level(bn, bx, inv2ds, lo_a)
                    j1 = _last_level(bn, bx, inv2ds, hi[k, i], j0, nv)
                    if interior:  # only the ends of the possible interval's level range
                        while j0 <= j1 and bn[j0] < plo:
                            j0 += 1
                        while j1 >= j0 and bn[j1] > phi:
                            j1 -= 1
                for j in range(j1, j0 - 1, -1):
                    visits += 1
                    a = (bn[j] - bx) * inv2ds
                    if V[j] == np.inf or a < lo[k, i] or a > hi[k, i] or a < lo_e[k + 1, j] \
                            or a > hi_e[k + 1, j]:
                        continue
                    den = alpha[k] * x + beta[k] * levels[k + 1, j]
                    if den <= 0.0:
                        continue
                    step = 2.0 * D[k] / den
                    if kappa < 1.0:
                        u2 = 0.5 * ((A[k] + Ae[k + 1]) * a * a + 2.0 * (B[k, i] + Be[k + 1, j]) * a
                                    + C[k, i] + Ce[k + 1, j])
                        step *= kappa + (1.0 - kappa) * u2
                    tot = step + V[j]
                    if tot > best:
                        continue
                    # the interior check only for a transition that would win (a loser's
                    # feasibility cannot change the min), and mostly by the interval alone
                    if interior:
                        bj = bn[j]
                        if slo <= bj <= shi:
                            sure += 1
                        else:
                            exact += 1
                            if not _holds_inside(k, a, bx, bj, theta, Ai, Bi, Ci, h, vb):
                                continue
                    best, arg = tot, j
            Vn[i] = best
            ptr[k, i] = arg
        V[:] = Vn
    return V, ptr, visits, exact, sure


# A boundary speed exactly on the velocity-limit curve is allowed with this relative slack, the
# pre-check's (solvers/feasibility.py), so the two never disagree on a speed at the cap.
BOUNDARY_SLACK = 1e-9


def boundary_levels(problem: Problem, dyn: PathDynamics, levels: np.ndarray, valid: np.ndarray):
    """The start and end level sets: at node 0 (node N) the one level the motion can have, the
    exact boundary speed sd_start (sd_end), in place of the nearest level (the row still ascends),
    valid when within the velocity limits (BOUNDARY_SLACK).  Rest to rest: level 0, as before.
    Exact, not rounded to a level, so the answer's end speeds are the problem's.  Returns copies
    (levels C-contiguous, valid)."""
    levels = np.array(levels, dtype=float, order="C")
    valid = np.array(valid, dtype=bool, order="C")
    vlc = problem.speed_limit(dyn)
    for node, v in ((0, float(problem.sd_start)), (len(levels) - 1, float(problem.sd_end))):
        row = levels[node]
        i = int(np.searchsorted(row, v))
        j = i - 1 if i == len(row) or (i > 0 and v - row[i - 1] <= row[i] - v) else i
        row[j] = v
        valid[node] = False
        valid[node, j] = v <= vlc[node] * (1 + BOUNDARY_SLACK)
    return levels, valid


def bellman(problem: Problem, dyn: PathDynamics, *, levels: np.ndarray, valid: np.ndarray,
            loop_joints: np.ndarray | None = None, D: np.ndarray | None = None,
            alpha: np.ndarray | None = None, beta: np.ndarray | None = None,
            check: str = "interior", interior_velocity: bool = True, search: bool = True,
            stats: dict | None = None, inside=None):
    """Backward DP; returns (cost, node speeds sd (N+1,)) or (inf, None).

    levels (N+1, Nv) candidate speeds, valid (N+1, Nv) mask (velocity limits already applied),
    D, alpha, beta (N,) the segment-time coefficients (dt = D / (alpha sd_k + beta sd_k+1); by
    default ds, 1, 1: the exact time of constant s''), loop_joints the joints whose limit rows
    (torque, acceleration) are checked per step (by default every joint).  check = "interior":
    every transition also holds at INTERIOR_POINTS inside its segment (rows of the loop joints
    and, with interior_velocity, their velocities); "nodes": at the segment's two end nodes only
    (the papers' DP).
    search: binary-search each start level's first admissible end level (else scan from level 0;
    the answer is the same); `stats`, when given, receives the number of transitions visited.
    `inside`: `interior_rows` already evaluated for these loop joints (a caller that runs several
    DPs on one grid evaluates the interior dynamics once).
    """
    if check not in CHECKS:
        raise ValueError(f"check must be one of {', '.join(CHECKS)}, got {check!r}")
    ds = np.diff(dyn.s)
    D = ds if D is None else D
    alpha = np.ones_like(ds) if alpha is None else alpha
    beta = np.ones_like(ds) if beta is None else beta
    if loop_joints is None:
        loop_joints = np.arange(problem.robot.n_joints)
    levels, valid = boundary_levels(problem, dyn, levels, valid)
    if np.any(np.diff(levels, axis=1) < 0):
        raise ValueError("speed levels must ascend at every node")  # the sweep's early exit
    b = levels**2
    rows = problem.limit_rows(dyn)
    sel = np.flatnonzero(np.isin(np.asarray(rows.joint, dtype=int), loop_joints))
    # segment starts see the node dynamics, segment ends their left limits (== at C2 paths)
    lo, hi = accel_windows(rows, b, sel)
    lo_e, hi_e = (lo, hi) if rows.left is None else accel_windows(rows.end, b, sel)
    if problem.kappa < 1:
        cs = u2_coeffs(dyn, b, 1.0 / problem.tau_max)
        ce = cs if dyn.left is None else u2_coeffs(dyn.end, b, 1.0 / problem.tau_max)
    else:
        cs = ce = (np.zeros(len(b)), np.zeros_like(b), np.zeros_like(b))
    if check == "nodes":
        inside = no_interior(len(dyn.s) - 1)
    elif inside is None:
        inside = interior_rows(problem, dyn.s, loop_joints, interior_velocity)
    theta, Ai, Bi, Ci, h, vb = inside
    V, ptr, visits, exact, sure = _sweep(
        levels=levels, b=b, valid=np.ascontiguousarray(valid), lo=lo, hi=hi, lo_e=lo_e, hi_e=hi_e,
        ds=ds, D=np.asarray(D, float), alpha=np.asarray(alpha, float), beta=np.asarray(beta, float),
        kappa=float(problem.kappa), A=cs[0], B=cs[1], C=cs[2], Ae=ce[0], Be=ce[1], Ce=ce[2],
        theta=theta, Ai=Ai, Bi=Bi, Ci=Ci, h=h, vb=vb, search=bool(search))
    if stats is not None:
        stats["transitions"] = int(visits)  # transitions whose s'' was tested
        stats["interior_exact"] = int(exact)  # point-by-point interior checks
        stats["interior_sure"] = int(sure)  # interior checks the interval settled alone
    start = np.flatnonzero(valid[0])
    if len(start) == 0 or not np.isfinite(V[start[0]]):
        return np.inf, None
    j = [int(start[0])]
    for k in range(len(ptr)):
        j.append(int(ptr[k, j[-1]]))
    return float(V[start[0]]), levels[np.arange(len(levels)), np.array(j)]


def check_profile(problem: Problem, dyn: PathDynamics, sd: np.ndarray):
    """The DP's own node check of a finished profile (Singh's Step 17): ratios per limit row and
    per joint velocity.

    Returns the rows (LimitRows), their ratios |row| / h (N, r) (worst of each segment's two ends),
    and velocity ratios (N+1, n).
    """
    rows = problem.limit_rows(dyn)
    b = sd**2
    a = np.diff(b) / (2 * np.diff(dyn.s))
    t0 = rows.a[:-1] * a[:, None] + rows.b[:-1] * b[:-1, None] + rows.c[:-1]
    e = rows.end
    t1 = e.a[1:] * a[:, None] + e.b[1:] * b[1:, None] + e.c[1:]
    tr = np.maximum(np.abs(t0), np.abs(t1)) / rows.h
    return rows, tr, problem.velocity_ratio(dyn.dq * sd[:, None])


def warm_up() -> None:
    """Load (or compile) the sweep's machine code now, on a 3-node toy problem with the argument
    types of every real call: the runner's forkserver calls this once, so no row pays numba's
    cache load (90-230 ms) inside its timing or its time limit."""
    b = np.ascontiguousarray(np.tile([0.0, 1.0], (3, 1)))
    z1, z2 = np.zeros(3), np.zeros_like(b)
    lo, hi = _windows(np.ones((3, 1)), np.zeros((3, 1)), np.zeros((3, 1)), np.ones(1), b)
    for inside in (no_interior(2), (np.full((2, 1), 0.5), np.zeros((2, 1, 1)), np.zeros((2, 1, 1)),
                                    np.zeros((2, 1, 1)), np.ones(1), np.full((2, 1), np.inf))):
        _sweep(np.sqrt(b), b, np.ones_like(b, dtype=np.bool_), lo, hi, lo, hi, np.full(2, 0.5),
               np.full(2, 0.5), np.ones(2), np.ones(2), 1.0, z1, z2, z2, z1, z2, z2, *inside, True)
