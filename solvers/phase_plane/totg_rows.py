"""totg's compiled helpers: the path read at one s (`path_at`), the limit curves and the s''
interval at one state, and `dual`, which lets the loop's parts (`totg_kernels`) run compiled or,
for a path with no polynomial pieces, as written in Python with the same arithmetic.

The path comes as its own piecewise polynomial (`GeometricPath.pieces`: the spline's polynomials
on each knot interval, evaluated by Horner's rule: the spline's values up to rounding).  Helpers
take arrays only, so that the Python run calls their compiled form.  numba's cache is keyed on
the file of the function it compiles: `totg_kernels`' cache does not see an edit here, so clear
numba's cache (the __pycache__ *.nbi / *.nbc files of totg_rows, totg_kernels and totg_scan)
after editing this file.
"""

from __future__ import annotations

import inspect

import numba
import numpy as np
from numba.extending import overload

# outcomes
OK, BUDGET, AT_REST, STALL_FWD, STALL_BACK, BRAKE_START, CROSSES, NO_BOUND = range(8)
TOL = 1e-7
MARGIN = 1e-6  # a switching point's x is taken this much (relative) under the curve it touches
GEO = 0.005  # near an end where every q' vanishes a step moves s by at most 0.5 % of its distance
TINY = 1e-300  # |q'| below this: the joint's rows do not involve s''
ITERS = 60  # bisection halvings: far below rounding of s in [0, 1]
CANCEL = 1e-12  # a pair's D below this share of its terms is rounding: parallel bounds


def dual(f):
    """f from Python as written, and compiled where compiled code calls it (an overload whose
    implementation is f itself): the loop's parts that read the path run both ways."""
    params = ", ".join(inspect.signature(f).parameters)
    ns = {}
    exec(f"def typer({params}):\n    return impl", {"impl": f}, ns)  # noqa: S102 -- a signature
    overload(f)(ns["typer"])
    return f


@numba.njit(cache=True)
def piece(brk, s):
    """The piece holding s: the last i <= len(brk) - 2 with brk[i] <= s (as searchsorted(brk, s,
    "right") - 1, clipped, by bisection written out: numba's searchsorted costs twice as much)."""
    lo, hi = 0, brk.shape[0]
    while lo < hi:
        m = (lo + hi) >> 1
        if brk[m] <= s:
            lo = m + 1
        else:
            hi = m
    return min(max(lo - 1, 0), brk.shape[0] - 2)


def path_at(P, s, dq, ddq):
    """q'(s), q''(s) into dq, ddq: from Python, P is an evaluator with an `at` method."""
    P.at(s, dq, ddq)


@overload(path_at)
def _path_at_compiled(P, s, dq, ddq):
    def impl(P, s, dq, ddq):  # P = (breaks, coefficients of q', of q''), PPoly layout
        brk, c1, c2 = P
        s = min(max(s, brk[0]), brk[-1])
        i = piece(brk, s)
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
    """The acceleration-limit curve: the largest x with a non-empty s'' interval, where a lower
    bound (joint i) meets an upper one (joint j): x = N / D, both multiplied out by q'_i q'_j
    (no ratio of small numbers); joints moving in proportion give D = 0 up to rounding."""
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
            if D > CANCEL * (abs(ddq[j] * dq[i]) + abs(ddq[i] * dq[j])):  # else parallel lines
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
    """> 0 where (s, x) is above the MVC: relatively how far above the ALC, else the VLC."""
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
def _push(S, X, k, s, x):
    S, X = _grow(S, k), _grow(X, k)
    S[k], X[k] = s, x
    return S, X, k + 1


@numba.njit(cache=True)
def traj_x(S, X, k, q):
    """The trajectory's x at q (linear between its points; S[:k] ascending)."""
    j = min(max(np.searchsorted(S[:k], q, side="right") - 1, 0), k - 2)
    f = (q - S[j]) / (S[j + 1] - S[j]) if S[j + 1] > S[j] else 1.0
    return X[j] + f * (X[j + 1] - X[j])


@numba.njit(cache=True)
def leave_end(dq, ddq, alo, ahi, vlo, vhi, acc, x0, eps, sign):
    """The first step out of an end where every q' vanishes (s'' is unbounded at the end itself):
    the x at distance eps reached with the s'' allowed there, y = x0 + 2 eps u(y) with u the
    largest s'' (sign = 1, leaving s = 0) or minus the smallest (sign = -1, arriving at s = 1) --
    an implicit step, solved by bisection.  Capped by the limit curves; -1 where none bounds x."""
    top = min(alc(dq, ddq, alo, ahi, acc), vlc(dq, vlo, vhi)) * (1 - MARGIN)
    if not np.isfinite(top):
        return -1.0
    lo, hi = bounds(dq, ddq, alo, ahi, acc, top)
    if top - x0 - 2 * eps * (hi if sign > 0 else -lo) <= 0:
        return top
    a, b = x0, top
    for _ in range(ITERS):
        m = 0.5 * (a + b)
        lo, hi = bounds(dq, ddq, alo, ahi, acc, m)
        a, b = (m, b) if m - x0 - 2 * eps * (hi if sign > 0 else -lo) <= 0 else (a, m)
    return a


@numba.njit(cache=True)
def _cap(s, cap, sing0, sing1):
    """The longest step: a search spacing; near an end where every q' vanishes, GEO of the
    distance to it (the rows change on that scale)."""
    c = cap
    if sing0:
        c = min(c, GEO * s)
    if sing1:
        c = min(c, GEO * (1.0 - s))
    return c


