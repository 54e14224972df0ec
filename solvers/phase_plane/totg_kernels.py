"""totg's integration loop, compiled (numba), with the path's q' and q'' evaluated exactly at
every step.

The path reaches the loop as its own piecewise polynomial (`GeometricPath.pieces`: the
coefficients of q' and q'' on each knot interval, the same polynomials as the spline, so Horner's
rule gives the spline's values up to rounding).  `path_at` is the one place the loop reads the
path: compiled, it evaluates those coefficients; called from Python (`integrate.py_func`, for a
path with no polynomial form) it asks the evaluator object passed instead.  One loop, two ways to
run it, the same arithmetic.

The loop is the algorithm of `solvers.phase_plane.totg` (its docstring): forward in time with
the largest s'' (step dt), following the velocity-limit curve (VLC) where it can, backward with
the smallest s'' from each switching point until the backward curve meets the trajectory.  Every
helper below takes arrays only, so that the Python run of the loop can call their compiled form.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import overload

# outcomes
OK, BUDGET, AT_REST, STALL_FWD, STALL_BACK, BRAKE_START, CROSSES, NO_BOUND = range(8)
TOL = 1e-7
MARGIN = 1e-6  # a switching point's x is taken this much (relative) under the curve it touches
GEO = 0.05  # near an end where every q' vanishes a step moves s by at most 5 % of its distance
TINY = 1e-300  # |q'| below this: the joint's rows do not involve s''
ITERS = 60  # bisection halvings: far below rounding of s in [0, 1]


def path_at(P, s, dq, ddq):
    """q'(s), q''(s) into dq, ddq: from Python, P is an evaluator with an `at` method."""
    P.at(s, dq, ddq)


@overload(path_at)
def _path_at_compiled(P, s, dq, ddq):
    def impl(P, s, dq, ddq):  # P = (breaks, coefficients of q', of q''), PPoly layout
        brk, c1, c2 = P
        s = min(max(s, brk[0]), brk[-1])
        i = min(max(np.searchsorted(brk, s, side="right") - 1, 0), len(brk) - 2)
        d = s - brk[i]
        for j in range(dq.shape[0]):
            v = 0.0
            for k in range(c1.shape[0]):
                v = v * d + c1[k, i, j]
            dq[j] = v
            v = 0.0
            for k in range(c2.shape[0]):
                v = v * d + c2[k, i, j]
            ddq[j] = v
    return impl


@numba.njit(cache=True)
def bounds(dq, ddq, alo, ahi, acc, x):
    """The s'' interval of the rows alo <= q' s'' + q'' x <= ahi at x (lo > hi: none)."""
    lo, hi = -np.inf, np.inf
    if not acc:
        return lo, hi
    for i in range(dq.shape[0]):
        r = ddq[i] * x
        if abs(dq[i]) <= TINY:  # a joint at rest in q': its q'' x alone must keep the limit
            if r < alo[i] or r > ahi[i]:
                return np.inf, -np.inf
            continue
        e1, e2 = (alo[i] - r) / dq[i], (ahi[i] - r) / dq[i]
        if dq[i] < 0:
            e1, e2 = e2, e1
        lo, hi = max(lo, e1), min(hi, e2)
    return lo, hi


@numba.njit(cache=True)
def alc(dq, ddq, alo, ahi, acc):
    """The acceleration-limit curve: the largest x with a non-empty s'' interval.  Each pair of
    a lower bound (joint i) and an upper bound (joint j) of s'' meets at x = N / D; the bound
    lines are multiplied out by q'_i q'_j so that no ratio of small numbers is formed."""
    x = np.inf
    if not acc:
        return x
    n = dq.shape[0]
    for i in range(n):
        if abs(dq[i]) <= TINY:
            if ddq[i] > 0:
                x = min(x, ahi[i] / ddq[i])
            elif ddq[i] < 0:
                x = min(x, alo[i] / ddq[i])
            continue
        a_i = alo[i] if dq[i] > 0 else ahi[i]  # the limit that bounds s'' from below
        for j in range(n):
            if j == i or abs(dq[j]) <= TINY:
                continue
            A_j = ahi[j] if dq[j] > 0 else alo[j]  # the limit that bounds s'' from above
            sg = 1.0 if dq[i] * dq[j] > 0 else -1.0
            D = sg * (ddq[j] * dq[i] - ddq[i] * dq[j])
            if D > 0:
                x = min(x, sg * (A_j * dq[i] - a_i * dq[j]) / D)
    return max(x, 0.0)


@numba.njit(cache=True)
def vlc(dq, vlo, vhi):
    """The velocity-limit curve x = s'^2 (inf where every q' is zero)."""
    x = np.inf
    for i in range(dq.shape[0]):
        if dq[i] > TINY:
            x = min(x, (vhi[i] / dq[i]) ** 2)
        elif dq[i] < -TINY:
            x = min(x, (vlo[i] / dq[i]) ** 2)
    return x


@numba.njit(cache=True)
def excess(dq, ddq, alo, ahi, vlo, vhi, acc, x):
    """> 0 where (s, x) is above the maximum-velocity curve: relatively how far above the ALC
    (where no s'' keeps the rows), else past the VLC."""
    lo, hi = bounds(dq, ddq, alo, ahi, acc, x)
    if lo > hi + TOL * (1 + abs(hi)):
        xa = alc(dq, ddq, alo, ahi, acc)
        return x / xa - 1 if xa > 0 else 1.0
    xv = vlc(dq, vlo, vhi)
    return x / xv - 1 - TOL if np.isfinite(xv) else -1.0


@numba.njit(cache=True)
def _grow(a, k):
    if k < a.shape[0]:
        return a
    b = np.empty(2 * a.shape[0])
    b[:a.shape[0]] = a
    return b


@numba.njit(cache=True)
def traj_x(S, X, k, q):
    """The trajectory's x at q (linear between its points; S[:k] ascending)."""
    j = min(max(np.searchsorted(S[:k], q, side="right") - 1, 0), k - 2)
    f = (q - S[j]) / (S[j + 1] - S[j]) if S[j + 1] > S[j] else 1.0
    return X[j] + f * (X[j + 1] - X[j])


@numba.njit(cache=True)
def lower_to_segment_law(s, dq, ddq, alo, ahi, x, which):
    """One pass along the samples x at nodes s (either direction): each x_i is lowered to the
    largest value that keeps the acceleration rows at both nodes of the segment from the previous
    sample with the segment's constant s'' u = (x_i - x_{i-1}) / (2 (s_i - s_{i-1})) (every row
    is linear in x_i): the rows at node i (which = 0), at node i - 1 (1) or both (2).  Returns
    how many samples were lowered."""
    changed = 0
    n = dq.shape[1]
    for i in range(1, x.shape[0]):
        w = 1.0 / (2 * (s[i] - s[i - 1]))
        top = x[i]
        for j in range(n):
            for node in range(2):
                if which != 2 and node != which:
                    continue
                if node == 0:  # the row at node i: (q'_i w + q''_i) x_i - q'_i w x_{i-1}
                    c, r = dq[i, j] * w + ddq[i, j], -dq[i, j] * w * x[i - 1]
                else:  # at node i - 1: q'_{i-1} w x_i + (q''_{i-1} - q'_{i-1} w) x_{i-1}
                    c = dq[i - 1, j] * w
                    r = (ddq[i - 1, j] - dq[i - 1, j] * w) * x[i - 1]
                if c > 0:
                    top = min(top, (ahi[j] - r) / c)
                elif c < 0:
                    top = min(top, (alo[j] - r) / c)
        if top < x[i]:
            x[i] = max(top, 0.0)
            changed += 1
    return changed
