"""totg's integration loop, compiled (numba), reading the path's exact q' and q'' at every step.

The path comes as its own piecewise polynomial (`GeometricPath.pieces`: the spline's polynomials
on each knot interval, evaluated by Horner's rule: the spline's values up to rounding).  `path_at`
is the only place the loop reads it: compiled, from those coefficients; from Python
(`integrate.py_func`, a path with no pieces), from the evaluator passed instead -- one loop, the
same arithmetic.  All compiled code sits in this one module: numba's cache is keyed on the file of
the function it compiled, not on those of the functions it calls.  Helpers take arrays only, so
that the Python run calls their compiled form.  The algorithm: `solvers.phase_plane.totg`.
"""

from __future__ import annotations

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


@numba.njit(cache=True)
def integrate(P, alo, ahi, vlo, vhi, acc, sw_s, sw_x, sw_vel, dt, cap, x_start, x_end,  # noqa: C901
              sing0, sing1, eps, max_steps):
    """The trajectory (S, X) of totg, the switching points used (their indices), the outcome
    code, the s where it was decided, the number of path evaluations and the junctions."""
    n = alo.shape[0]
    dq, ddq, dq1, ddq1 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    S, X, BS, BX = np.empty(4096), np.empty(4096), np.empty(4096), np.empty(4096)
    used = np.empty(len(sw_s) + 1, np.int64)
    E, ke = np.empty(256), 0  # junctions: where s'' jumps (curves meet, a limit curve is hit)
    nu = 0
    s_hi = 1.0 - eps if sing1 else 1.0
    S[0], X[0], k = 0.0, x_start, 1
    s, x, steps = 0.0, x_start, 1
    if sing0:
        path_at(P, eps, dq, ddq)
        x = leave_end(dq, ddq, alo, ahi, vlo, vhi, acc, x_start, eps, 1)
        if x < 0:
            return S[:k], X[:k], used[:nu], NO_BOUND, 0.0, steps, E[:ke]
        s, S[1], X[1], k = eps, eps, x, 2
    else:
        path_at(P, 0.0, dq, ddq)
    # the braking curve into the end first, back until it meets the MVC: the forward curve stops
    # where it meets it (near an end where every q' vanishes it would run on to any speed)
    FS, FX, kf, sb, xb = np.empty(4096), np.empty(4096), 1, 1.0, x_end
    FS[0], FX[0] = 1.0, x_end
    if sing1:
        path_at(P, 1.0 - eps, dq1, ddq1)
        xb = leave_end(dq1, ddq1, alo, ahi, vlo, vhi, acc, x_end, eps, -1)
        if xb < 0:
            return S[:k], X[:k], used[:nu], NO_BOUND, 1.0, steps, E[:ke]
        sb, FS[1], FX[1], kf = 1.0 - eps, 1.0 - eps, xb, 2
    while sb > (eps if sing0 else 0.0) and steps <= max_steps:
        path_at(P, sb, dq1, ddq1)
        lo = bounds(dq1, ddq1, alo, ahi, acc, xb)[0]
        sd = np.sqrt(max(xb, 0.0))
        d = min(dt * (sd + max(sd - dt * lo, 0.0)) / 2, _cap(sb, 2.0, sing0, sing1), cap)
        if lo > 0:
            d = min(d, xb / (2 * lo))
        s0 = max(sb - d, 0.0)
        path_at(P, s0, dq1, ddq1)
        steps += 2
        x0 = xb - 2 * lo * (sb - s0)
        if not d > 0 or excess(dq1, ddq1, alo, ahi, vlo, vhi, acc, x0) > 0:
            break
        sb, xb = s0, x0
        FS, FX, kf = _push(FS, FX, kf, sb, xb)
    BS_, BX_ = FS[:kf][::-1].copy(), FX[:kf][::-1].copy()
    follow, nxt, final = False, 0, False
    while True:
        back = False  # ---- forward, until a switching point is needed or the end is reached
        while s < s_hi:
            if steps > max_steps:
                return S[:k], X[:k], used[:nu], BUDGET, s, steps, E[:ke]
            if k >= 2 and s >= BS_[0] and x >= traj_x(BS_, BX_, kf, s):  # met the braking curve
                a, b = max(S[k - 2], BS_[0]), s
                for _ in range(ITERS):
                    m = 0.5 * (a + b)
                    a, b = (m, b) if traj_x(S, X, k, m) < traj_x(BS_, BX_, kf, m) else (a, m)
                k = np.searchsorted(S[:k], b, side="left")
                j = np.searchsorted(BS_, b, side="right")
                while S.shape[0] < k + 1 + kf - j:
                    S, X = _grow(S, S.shape[0]), _grow(X, X.shape[0])
                S[k], X[k] = b, traj_x(BS_, BX_, kf, b)
                S[k + 1:k + 1 + kf - j], X[k + 1:k + 1 + kf - j] = BS_[j:], BX_[j:]
                E, E, ke = _push(E, E, ke, b, b)
                return S[:k + 1 + kf - j], X[:k + 1 + kf - j], used[:nu], OK, 1.0, steps, E[:ke]
            lo, hi = bounds(dq, ddq, alo, ahi, acc, x)
            c = _cap(s, cap, sing0, sing1)
            if follow:  # one time step along the VLC, if its slope is admissible
                s1 = min(s_hi, s + min(dt * np.sqrt(max(x, 0.0)), c))
                path_at(P, s1, dq1, ddq1)
                steps += 1
                x1 = vlc(dq1, vlo, vhi)
                if x1 > alc(dq1, ddq1, alo, ahi, acc):  # the ALC passes under the VLC first
                    a, b = s, s1
                    for _ in range(ITERS):
                        m = 0.5 * (a + b)
                        path_at(P, m, dq1, ddq1)
                        a, b = (m, b) if vlc(dq1, vlo, vhi) <= alc(dq1, ddq1, alo, ahi, acc) else (a, m)
                    steps += ITERS
                    s1 = a
                    path_at(P, s1, dq1, ddq1)
                    x1 = vlc(dq1, vlo, vhi) * (1 - MARGIN)
                need = (x1 - x) / (2 * (s1 - s)) if s1 > s else 0.0
                if lo - TOL * (1 + abs(lo)) <= need <= hi + TOL * (1 + abs(hi)) and s1 > s:
                    s, x = s1, x1
                    dq[:], ddq[:] = dq1, ddq1
                    S, X, k = _push(S, X, k, s, x)
                    continue
                follow = False
                E, E, ke = _push(E, E, ke, s, s)
                if need > hi:  # the VLC climbs faster than s'' may: leave it below
                    continue
                back = True  # it falls faster than s'' may: a switching point ahead
                break
            if hi == np.inf:  # no row bounds s'' here (every q' is zero): x may jump to the MVC
                top = min(alc(dq, ddq, alo, ahi, acc), vlc(dq, vlo, vhi))
                if not np.isfinite(top):
                    return S[:k], X[:k], used[:nu], NO_BOUND, s, steps, E[:ke]
                if x < top * (1 - 2 * MARGIN):
                    x = top * (1 - MARGIN)
                    S, X, k = _push(S, X, k, s, x)
                    E, E, ke = _push(E, E, ke, s, s)
                    follow = x >= vlc(dq, vlo, vhi) * (1 - 1e-6)
                    continue
                path_at(P, min(s + c, s_hi), dq1, ddq1)  # on it: the s'' allowed just ahead
                steps += 1
                hi = bounds(dq1, ddq1, alo, ahi, acc, x)[1]
            if hi < 0 and x <= 0:
                return S[:k], X[:k], used[:nu], AT_REST, s, steps, E[:ke]
            sd = np.sqrt(max(x, 0.0))
            sd1 = max(sd + dt * hi, 0.0)
            s1 = s + dt * (sd + sd1) / 2
            if not s1 > s:
                return S[:k], X[:k], used[:nu], STALL_FWD, s, steps, E[:ke]
            s1 = min(s1, s + c, s_hi)
            if hi < 0:  # braking: x stays >= 0 within the step
                s1 = min(s1, s + x / (-2 * hi))
            x1 = max(x + 2 * hi * (s1 - s), 0.0)
            path_at(P, s1, dq1, ddq1)
            steps += 1
            if excess(dq1, ddq1, alo, ahi, vlo, vhi, acc, x1) <= 0:
                s, x = s1, x1
                dq[:], ddq[:] = dq1, ddq1
                S, X, k = _push(S, X, k, s, x)
                continue
            a, b = s, s1  # the step leaves the MVC: where, by bisection
            for _ in range(ITERS):
                m = 0.5 * (a + b)
                path_at(P, m, dq1, ddq1)
                under = excess(dq1, ddq1, alo, ahi, vlo, vhi, acc, x + 2 * hi * (m - s)) <= 0
                a, b = (m, b) if under else (a, m)
            steps += ITERS
            moved = a - s
            x, s = x + 2 * hi * (a - s), a
            path_at(P, s, dq, ddq)
            S, X, k = _push(S, X, k, s, x)
            E, E, ke = _push(E, E, ke, s, s)
            if x >= vlc(dq, vlo, vhi) * (1 - 1e-6):  # on the VLC: follow it
                follow = True
                continue
            # on the ALC: the trajectory goes on under it where its slope 2 s'' is below the
            # ALC's (a trial step stays under), else it needs the next switching point
            lo, hi = bounds(dq, ddq, alo, ahi, acc, x)
            h = 1e-4 * c
            path_at(P, s + h, dq1, ddq1)
            steps += 1
            if moved > 1e-13 and excess(dq1, ddq1, alo, ahi, vlo, vhi, acc, x + 2 * hi * h) <= 0:
                continue
            back = True
            break
        # ---- backward from the next switching point ahead, or from the end
        while nxt < len(sw_s) and sw_s[nxt] <= s + 1e-12:
            nxt += 1
        if not back or nxt == len(sw_s):  # the braking curve into the end, continued back
            final, BS, BX, kb = True, FS.copy(), FX.copy(), kf
            sb, xb = FS[kf - 1], FX[kf - 1]
        else:
            sb, xb = sw_s[nxt], sw_x[nxt] * (1 - MARGIN)
            BS[0], BX[0], kb = sb, xb, 1
            E, E, ke = _push(E, E, ke, sb, sb)
            used[nu], nu = nxt, nu + 1
        while True:
            if steps > max_steps:
                return S[:k], X[:k], used[:nu], BUDGET, sb, steps, E[:ke]
            path_at(P, sb, dq, ddq)
            steps += 1
            lo = bounds(dq, ddq, alo, ahi, acc, xb)[0]
            sd = np.sqrt(max(xb, 0.0))
            d = min(dt * (sd + max(sd - dt * lo, 0.0)) / 2, _cap(sb, 2.0, sing0, sing1), cap)
            if lo > 0:  # x falls going back: it stays >= 0
                d = min(d, xb / (2 * lo))
            if not d > 0:
                return S[:k], X[:k], used[:nu], STALL_BACK, sb, steps, E[:ke]
            # where the rows change fast (a step of constant s'' would end above the limit
            # curve) the step is halved, down to 2^-20 of its length, before a failure is said
            for _ in range(20):
                if sb - d <= 0:
                    break
                path_at(P, sb - d, dq1, ddq1)
                steps += 1
                if excess(dq1, ddq1, alo, ahi, vlo, vhi, acc, xb - 2 * lo * d) <= 0:
                    break
                d *= 0.5
            s0, x0 = sb - d, xb - 2 * lo * d
            if s0 <= S[k - 1]:  # under the trajectory until it rises through it
                a = max(s0, 0.0)
                if xb - 2 * lo * (sb - a) >= traj_x(S, X, k, a):
                    b = min(sb, S[k - 1])
                    for _ in range(ITERS):
                        m = 0.5 * (a + b)
                        a, b = (m, b) if xb + 2 * lo * (m - sb) - traj_x(S, X, k, m) >= 0 else (a, m)
                    BS, BX, kb = _push(BS, BX, kb, b, xb + 2 * lo * (b - sb))
                    E, E, ke = _push(E, E, ke, b, b)
                    break
                if s0 <= 0:
                    return S[:k], X[:k], used[:nu], BRAKE_START, sb, steps, E[:ke]
            path_at(P, s0, dq1, ddq1)
            if excess(dq1, ddq1, alo, ahi, vlo, vhi, acc, x0) > 1e-3:
                return S[:k], X[:k], used[:nu], CROSSES, s0, steps, E[:ke]
            sb, xb = s0, x0
            BS, BX, kb = _push(BS, BX, kb, sb, xb)
        m = BS[kb - 1]  # the trajectory cut where the curves meet, the backward curve appended
        k = np.searchsorted(S[:k], m, side="left")
        while S.shape[0] < k + kb:
            S, X = _grow(S, S.shape[0]), _grow(X, X.shape[0])
        for i in range(kb):
            S[k + i], X[k + i] = BS[kb - 1 - i], BX[kb - 1 - i]
        k += kb
        if final:
            return S[:k], X[:k], used[:nu], OK, 1.0, steps, E[:ke]
        s, x = sw_s[nxt], sw_x[nxt] * (1 - MARGIN)
        follow = sw_vel[nxt]
        path_at(P, s, dq, ddq)
        nxt += 1
