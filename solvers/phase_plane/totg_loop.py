"""totg's integration loop (compiled; `integrate.py_func` runs the same code in Python for a path
with no polynomial form).  The algorithm is in `solvers.phase_plane.totg`'s docstring; the path is
read only through `totg_kernels.path_at`, the limit curves through the array helpers there.
"""

from __future__ import annotations

import numba
import numpy as np

from solvers.phase_plane.totg_kernels import (
    AT_REST,
    BRAKE_START,
    BUDGET,
    CROSSES,
    GEO,
    ITERS,
    MARGIN,
    NO_BOUND,
    OK,
    STALL_BACK,
    STALL_FWD,
    TOL,
    _grow,
    alc,
    bounds,
    excess,
    path_at,
    traj_x,
    vlc,
)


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
        if m - x0 - 2 * eps * (hi if sign > 0 else -lo) <= 0:
            a = m
        else:
            b = m
    return a


@numba.njit(cache=True)
def _cap(s, cap, sing0, sing1):
    """The longest step at s: one search spacing, and near an end where every q' vanishes a
    fraction GEO of the distance to it (the rows change on the scale of that distance)."""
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
    code, the s where it was decided and the number of path evaluations."""
    n = alo.shape[0]
    dq, ddq, dq1, ddq1 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    S, X, BS, BX = np.empty(4096), np.empty(4096), np.empty(4096), np.empty(4096)
    used = np.empty(len(sw_s) + 1, np.int64)
    nu = 0
    s_hi = 1.0 - eps if sing1 else 1.0
    S[0], X[0], k = 0.0, x_start, 1
    s, x, steps = 0.0, x_start, 1
    if sing0:
        path_at(P, eps, dq, ddq)
        x = leave_end(dq, ddq, alo, ahi, vlo, vhi, acc, x_start, eps, 1)
        if x < 0:
            return S[:k], X[:k], used[:nu], NO_BOUND, 0.0, steps
        s, S[1], X[1], k = eps, eps, x, 2
    else:
        path_at(P, 0.0, dq, ddq)
    follow, nxt, final = False, 0, False
    while True:
        back = False  # ---- forward, until a switching point is needed or the end is reached
        while s < s_hi:
            if steps > max_steps:
                return S[:k], X[:k], used[:nu], BUDGET, s, steps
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
                        if vlc(dq1, vlo, vhi) <= alc(dq1, ddq1, alo, ahi, acc):
                            a = m
                        else:
                            b = m
                    steps += ITERS
                    s1 = a
                    path_at(P, s1, dq1, ddq1)
                    x1 = vlc(dq1, vlo, vhi) * (1 - MARGIN)
                need = (x1 - x) / (2 * (s1 - s)) if s1 > s else 0.0
                if lo - TOL * (1 + abs(lo)) <= need <= hi + TOL * (1 + abs(hi)) and s1 > s:
                    s, x = s1, x1
                    dq[:], ddq[:] = dq1, ddq1
                    S, X = _grow(S, k), _grow(X, k)
                    S[k], X[k], k = s, x, k + 1
                    continue
                follow = False
                if need > hi:  # the VLC climbs faster than s'' may: leave it below
                    continue
                back = True  # it falls faster than s'' may: a switching point ahead
                break
            if hi == np.inf:  # no row bounds s'' here (every q' is zero): x may jump to the MVC
                top = min(alc(dq, ddq, alo, ahi, acc), vlc(dq, vlo, vhi))
                if not np.isfinite(top):
                    return S[:k], X[:k], used[:nu], NO_BOUND, s, steps
                if x < top * (1 - 2 * MARGIN):
                    x = top * (1 - MARGIN)
                    S, X = _grow(S, k), _grow(X, k)
                    S[k], X[k], k = s, x, k + 1
                    follow = x >= vlc(dq, vlo, vhi) * (1 - 1e-6)
                    continue
                path_at(P, min(s + c, s_hi), dq1, ddq1)  # on it: the s'' allowed just ahead
                steps += 1
                hi = bounds(dq1, ddq1, alo, ahi, acc, x)[1]
            if hi < 0 and x <= 0:
                return S[:k], X[:k], used[:nu], AT_REST, s, steps
            sd = np.sqrt(max(x, 0.0))
            sd1 = max(sd + dt * hi, 0.0)
            s1 = s + dt * (sd + sd1) / 2
            if not s1 > s:
                return S[:k], X[:k], used[:nu], STALL_FWD, s, steps
            s1 = min(s1, s + c, s_hi)
            if hi < 0:  # braking: x stays >= 0 within the step
                s1 = min(s1, s + x / (-2 * hi))
            x1 = max(x + 2 * hi * (s1 - s), 0.0)
            path_at(P, s1, dq1, ddq1)
            steps += 1
            if excess(dq1, ddq1, alo, ahi, vlo, vhi, acc, x1) <= 0:
                s, x = s1, x1
                dq[:], ddq[:] = dq1, ddq1
                S, X = _grow(S, k), _grow(X, k)
                S[k], X[k], k = s, x, k + 1
                continue
            a, b = s, s1  # the step leaves the MVC: where, by bisection
            for _ in range(ITERS):
                m = 0.5 * (a + b)
                path_at(P, m, dq1, ddq1)
                if excess(dq1, ddq1, alo, ahi, vlo, vhi, acc, x + 2 * hi * (m - s)) <= 0:
                    a = m
                else:
                    b = m
            steps += ITERS
            moved = a - s
            x, s = x + 2 * hi * (a - s), a
            path_at(P, s, dq, ddq)
            S, X = _grow(S, k), _grow(X, k)
            S[k], X[k], k = s, x, k + 1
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
        if not back or nxt == len(sw_s):
            final, sb, xb = True, 1.0, x_end
            BS[0], BX[0], kb = 1.0, x_end, 1
            if sing1:
                path_at(P, 1.0 - eps, dq, ddq)
                xb = leave_end(dq, ddq, alo, ahi, vlo, vhi, acc, x_end, eps, -1)
                if xb < 0:
                    return S[:k], X[:k], used[:nu], NO_BOUND, 1.0, steps
                sb = 1.0 - eps
                BS[1], BX[1], kb = sb, xb, 2
        else:
            sb, xb = sw_s[nxt], sw_x[nxt] * (1 - MARGIN)
            BS[0], BX[0], kb = sb, xb, 1
            used[nu], nu = nxt, nu + 1
        while True:
            if steps > max_steps:
                return S[:k], X[:k], used[:nu], BUDGET, sb, steps
            path_at(P, sb, dq, ddq)
            steps += 1
            lo = bounds(dq, ddq, alo, ahi, acc, xb)[0]
            sd = np.sqrt(max(xb, 0.0))
            d = min(dt * (sd + max(sd - dt * lo, 0.0)) / 2, _cap(sb, 2.0, sing0, sing1), cap)
            if lo > 0:  # x falls going back: it stays >= 0
                d = min(d, xb / (2 * lo))
            if not d > 0:
                return S[:k], X[:k], used[:nu], STALL_BACK, sb, steps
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
                        if xb + 2 * lo * (m - sb) - traj_x(S, X, k, m) >= 0:
                            a = m
                        else:
                            b = m
                    BS, BX = _grow(BS, kb), _grow(BX, kb)
                    BS[kb], BX[kb], kb = b, xb + 2 * lo * (b - sb), kb + 1
                    break
                if s0 <= 0:
                    return S[:k], X[:k], used[:nu], BRAKE_START, sb, steps
            path_at(P, s0, dq1, ddq1)
            if excess(dq1, ddq1, alo, ahi, vlo, vhi, acc, x0) > 1e-3:
                return S[:k], X[:k], used[:nu], CROSSES, s0, steps
            sb, xb = s0, x0
            BS, BX = _grow(BS, kb), _grow(BX, kb)
            BS[kb], BX[kb], kb = sb, xb, kb + 1
        m = BS[kb - 1]  # the trajectory cut where the curves meet, the backward curve appended
        k = np.searchsorted(S[:k], m, side="left")
        while S.shape[0] < k + kb:
            S, X = _grow(S, S.shape[0]), _grow(X, X.shape[0])
        for i in range(kb):
            S[k + i], X[k + i] = BS[kb - 1 - i], BX[kb - 1 - i]
        k += kb
        if final:
            return S[:k], X[:k], used[:nu], OK, 1.0, steps
        s, x = sw_s[nxt], sw_x[nxt] * (1 - MARGIN)
        follow = sw_vel[nxt]
        path_at(P, s, dq, ddq)
        nxt += 1
