"""totg's integration loop, compiled (numba), reading the path's exact q' and q'' at every step
through `totg_rows.path_at`.  The algorithm is `solvers.phase_plane.totg`'s docstring; each part
that reads the path is `dual` (compiled inside the loop, plain Python in `integrate.py_func`).
"""

from __future__ import annotations

import numba
import numpy as np

from solvers.phase_plane.totg_rows import (
    AT_REST,
    BRAKE_START,
    BUDGET,
    CROSSES,
    ITERS,
    MARGIN,
    NO_BOUND,
    OK,
    STALL_BACK,
    STALL_FWD,
    TOL,
    _cap,
    _grow,
    _push,
    alc,
    bounds,
    dual,
    excess,
    leave_end,
    path_at,
    traj_x,
    vlc,
)

CONT, FOLLOW, LEAVE, BACK, END = 100, 101, 102, 103, 104  # what a forward step leads to


@dual
def braking_curve(P, L, F, C, x_end, W):
    """The braking curve into the end, from (1, x_end) back until it meets the MVC (or s = 0):
    FS, FX (descending s), their count (0: no limit bounds x at the end), evaluations."""
    alo, ahi, vlo, vhi = L
    acc, sing0, sing1 = F
    dt, cap, eps, max_steps = C
    FS, FX, kf, sb, xb, steps = np.empty(4096), np.empty(4096), 1, 1.0, x_end, 0
    FS[0], FX[0] = 1.0, x_end
    if sing1:
        path_at(P, 1.0 - eps, W[2], W[3])
        xb = leave_end(W[2], W[3], alo, ahi, vlo, vhi, acc, x_end, eps, -1)
        if xb < 0:
            return FS, FX, 0, 1
        sb, FS[1], FX[1], kf = 1.0 - eps, 1.0 - eps, xb, 2
    while sb > (eps if sing0 else 0.0) and steps <= max_steps:
        path_at(P, sb, W[2], W[3])
        lo = bounds(W[2], W[3], alo, ahi, acc, xb)[0]
        sd = np.sqrt(max(xb, 0.0))
        d = min(dt * (sd + max(sd - dt * lo, 0.0)) / 2, _cap(sb, 2.0, sing0, sing1), cap)
        if lo > 0:
            d = min(d, xb / (2 * lo))
        s0 = max(sb - d, 0.0)
        path_at(P, s0, W[2], W[3])
        steps += 2
        x0 = xb - 2 * lo * (sb - s0)
        if not d > 0 or excess(W[2], W[3], alo, ahi, vlo, vhi, acc, x0) > 0:
            break
        sb, xb = s0, x0
        FS, FX, kf = _push(FS, FX, kf, sb, xb)
    return FS, FX, kf, steps


@numba.njit(cache=True)
def join(S, X, k, BS, BX, kb):
    """S, X cut where the curve BS, BX (kb points, descending s) meets it, the curve appended."""
    k = np.searchsorted(S[:k], BS[kb - 1], side="left")
    while S.shape[0] < k + kb:
        S, X = _grow(S, S.shape[0]), _grow(X, X.shape[0])
    for i in range(kb):
        S[k + i], X[k + i] = BS[kb - 1 - i], BX[kb - 1 - i]
    return S, X, k + kb


@numba.njit(cache=True)
def meets(S, X, k, B, BX, kb):
    """Where the trajectory's last step rises through the braking curve B, BX (ascending), as a
    point of that curve's (m, x), or m = -1 where it does not."""
    s = S[k - 1]
    if k < 2 or s < B[0] or X[k - 1] < traj_x(B, BX, kb, s):
        return -1.0, 0.0
    a, b = max(S[k - 2], B[0]), s
    for _ in range(ITERS):
        m = 0.5 * (a + b)
        a, b = (m, b) if traj_x(S, X, k, m) < traj_x(B, BX, kb, m) else (a, m)
    return b, traj_x(B, BX, kb, b)


@dual
def follow_step(P, L, F, C, state, W):
    """One time step along the VLC from state = (s, x): (s1, x1, LEAVE / BACK / CONT,
    evaluations); on CONT, q', q'' at s1 are in W[2], W[3]."""
    s, x = state
    alo, ahi, vlo, vhi = L
    acc, sing0, sing1 = F
    dt, cap, eps, _ = C
    s_hi = 1.0 - eps if sing1 else 1.0
    lo, hi = bounds(W[0], W[1], alo, ahi, acc, x)
    s1 = min(s_hi, s + min(dt * np.sqrt(max(x, 0.0)), _cap(s, cap, sing0, sing1)))
    path_at(P, s1, W[2], W[3])
    x1, steps = vlc(W[2], vlo, vhi), 1
    if x1 > alc(W[2], W[3], alo, ahi, acc):  # the ALC passes under the VLC first
        a, b = s, s1
        for _ in range(ITERS):
            m = 0.5 * (a + b)
            path_at(P, m, W[2], W[3])
            a, b = (m, b) if vlc(W[2], vlo, vhi) <= alc(W[2], W[3], alo, ahi, acc) else (a, m)
        s1, steps = a, steps + ITERS + 1
        path_at(P, s1, W[2], W[3])
        x1 = vlc(W[2], vlo, vhi) * (1 - MARGIN)
    need = (x1 - x) / (2 * (s1 - s)) if s1 > s else 0.0
    if lo - TOL * (1 + abs(lo)) <= need <= hi + TOL * (1 + abs(hi)) and s1 > s:
        return s1, x1, CONT, steps
    # the VLC climbs faster than s'' may: leave it below; it falls faster: a switching point
    return s, x, LEAVE if need > hi else BACK, steps


@dual
def plain_step(P, L, F, C, state, W):
    """One time step with the largest s'' from state = (s, x) (q', q'' there in W[0], W[1]):
    (s1, x1, CONT / FOLLOW / BACK / a failure, whether a limit curve ended it, evaluations);
    where s1 > s, q', q'' at s1 are in W[2], W[3]."""
    s, x = state
    alo, ahi, vlo, vhi = L
    acc, sing0, sing1 = F
    dt, cap, eps, _ = C
    s_hi, c, steps = (1.0 - eps if sing1 else 1.0), _cap(s, cap, sing0, sing1), 0
    hi = bounds(W[0], W[1], alo, ahi, acc, x)[1]
    if hi == np.inf:  # no row bounds s'' here (every q' is zero): x may jump to the MVC
        top = min(alc(W[0], W[1], alo, ahi, acc), vlc(W[0], vlo, vhi))
        if not np.isfinite(top):
            return s, x, NO_BOUND, False, steps
        if x < top * (1 - 2 * MARGIN):
            x = top * (1 - MARGIN)
            return s, x, FOLLOW if x >= vlc(W[0], vlo, vhi) * (1 - 1e-6) else CONT, True, steps
        path_at(P, min(s + c, s_hi), W[2], W[3])  # on it: the s'' allowed just ahead
        steps += 1
        hi = bounds(W[2], W[3], alo, ahi, acc, x)[1]
    if hi < 0 and x <= 0:
        return s, x, AT_REST, False, steps
    sd = np.sqrt(max(x, 0.0))
    s1 = s + dt * (sd + max(sd + dt * hi, 0.0)) / 2
    if not s1 > s:
        return s, x, STALL_FWD, False, steps
    s1 = min(s1, s + c, s_hi)
    if hi < 0:  # braking: x stays >= 0 within the step
        s1 = min(s1, s + x / (-2 * hi))
    x1 = max(x + 2 * hi * (s1 - s), 0.0)
    path_at(P, s1, W[2], W[3])
    if excess(W[2], W[3], alo, ahi, vlo, vhi, acc, x1) <= 0:
        return s1, x1, CONT, False, steps + 1
    a, b = s, s1  # the step leaves the MVC: where, by bisection
    for _ in range(ITERS):
        m = 0.5 * (a + b)
        path_at(P, m, W[2], W[3])
        under = excess(W[2], W[3], alo, ahi, vlo, vhi, acc, x + 2 * hi * (m - s)) <= 0
        a, b = (m, b) if under else (a, m)
    x1 = x + 2 * hi * (a - s)
    path_at(P, a, W[2], W[3])
    if x1 >= vlc(W[2], vlo, vhi) * (1 - 1e-6):  # on the VLC: follow it
        return a, x1, FOLLOW, True, steps + ITERS + 1
    # on the ALC: the trajectory goes on under it where its slope 2 s'' is below the ALC's (a
    # trial step stays under), else it needs the next switching point
    hi = bounds(W[2], W[3], alo, ahi, acc, x1)[1]
    h = 1e-4 * c
    path_at(P, a + h, W[0], W[1])
    on = a - s > 1e-13 and excess(W[0], W[1], alo, ahi, vlo, vhi, acc, x1 + 2 * hi * h) <= 0
    return a, x1, CONT if on else BACK, True, steps + ITERS + 2


@dual
def backward(P, L, F, C, curves, W):
    """The backward curve BS, BX (kb points, its last the start) with the smallest s'' until it
    meets the trajectory S, X (curves = (BS, BX, kb, S, X, k)): (BS, BX, kb, outcome, where,
    evaluations)."""
    BS, BX, kb, S, X, k = curves
    alo, ahi, vlo, vhi = L
    acc, sing0, sing1 = F
    dt, cap, eps, max_steps = C
    sb, xb, steps = BS[kb - 1], BX[kb - 1], 0
    path_at(P, sb, W[0], W[1])
    while steps <= max_steps:  # W[0], W[1]: q', q'' at sb
        lo = bounds(W[0], W[1], alo, ahi, acc, xb)[0]
        sd = np.sqrt(max(xb, 0.0))
        d = min(dt * (sd + max(sd - dt * lo, 0.0)) / 2, _cap(sb, 2.0, sing0, sing1), cap)
        if lo > 0:  # x falls going back: it stays >= 0
            d = min(d, xb / (2 * lo))
        if not d > 0:
            return BS, BX, kb, STALL_BACK, sb, steps
        # where the rows change fast (a step of constant s'' would end above the limit curve)
        # the step is halved, down to 2^-20 of its length, before a failure is said
        fits = False  # whether the last trial, at sb - d, is under the limit curve
        for _ in range(20):
            steps += 1
            if sb - d <= 0:
                break
            path_at(P, sb - d, W[2], W[3])
            fits = excess(W[2], W[3], alo, ahi, vlo, vhi, acc, xb - 2 * lo * d) <= 0
            if fits:
                break
            d *= 0.5
        s0, x0 = sb - d, xb - 2 * lo * d
        if s0 <= S[k - 1]:  # under the trajectory until it rises through it
            a = max(s0, 0.0)
            if xb - 2 * lo * (sb - a) >= traj_x(S, X, k, a):
                b = min(sb, S[k - 1])
                for _ in range(ITERS):
                    m = 0.5 * (a + b)
                    a, b = (m, b) if xb + 2 * lo * (m - sb) >= traj_x(S, X, k, m) else (a, m)
                BS, BX, kb = _push(BS, BX, kb, b, xb + 2 * lo * (b - sb))
                return BS, BX, kb, OK, b, steps
            if s0 <= 0:
                return BS, BX, kb, BRAKE_START, sb, steps
        if not fits:  # else the trial was this point, under the curve
            path_at(P, s0, W[2], W[3])
            if excess(W[2], W[3], alo, ahi, vlo, vhi, acc, x0) > 1e-3:
                return BS, BX, kb, CROSSES, s0, steps
        sb, xb = s0, x0
        W[0][:], W[1][:] = W[2], W[3]
        BS, BX, kb = _push(BS, BX, kb, sb, xb)
    return BS, BX, kb, BUDGET, sb, steps


@numba.njit(cache=True)
def integrate(P, L, F, C, sw, ends):
    """totg on the path P: limits L = (alo, ahi, vlo, vhi), flags F = (acc, sing0, sing1), C =
    (dt, cap, eps, max_steps), switching points sw = (s, x, on the VLC), ends = (x0, x1).
    Returns the trajectory (S, X), the switching points used (indices), the outcome, the s where
    it was decided, the path evaluations and the junctions (where s'' jumps)."""
    n, eps, max_steps = L[0].shape[0], C[2], C[3]
    W = (np.empty(n), np.empty(n), np.empty(n), np.empty(n))  # q', q'' here and at a trial point
    S, X, used, E = np.empty(4096), np.empty(4096), np.empty(len(sw[0]) + 1, np.int64), np.empty(256)
    S[0], X[0], k, nu, ke, s, x = 0.0, ends[0], 1, 0, 0, 0.0, ends[0]
    path_at(P, eps if F[1] else 0.0, W[0], W[1])
    if F[1]:  # the first step out of a rest end
        x = leave_end(W[0], W[1], L[0], L[1], L[2], L[3], F[0], ends[0], eps, 1)
        if x < 0:
            return S[:k], X[:k], used[:nu], NO_BOUND, 0.0, 1, E[:ke]
        s, S[1], X[1], k = eps, eps, x, 2
    FS, FX, kf, steps = braking_curve(P, L, F, C, ends[1], W)
    if kf == 0:
        return S[:k], X[:k], used[:nu], NO_BOUND, 1.0, steps, E[:ke]
    B, BX_ = FS[:kf][::-1].copy(), FX[:kf][::-1].copy()
    if B[0] <= s and traj_x(B, BX_, kf, s) < x * (1 - 1e-9):
        # the braking curve into the end reaches the start below its speed: no profile from
        # there stops in time (a forward curve above it would meet it nowhere)
        return S[:k], X[:k], used[:nu], BRAKE_START, 1.0, steps, E[:ke]
    follow, nxt = False, 0
    while True:
        code = END
        while s < (1.0 - eps if F[2] else 1.0) and steps <= max_steps:
            m, xm = meets(S, X, k, B, BX_, kf)
            if m >= 0:  # the forward curve meets the braking curve: the trajectory is done
                E, E, ke = _push(E, E, ke, m, m)
                j = np.searchsorted(B, m, side="right")
                FS, FX = np.append(B[j:][::-1].copy(), m), np.append(BX_[j:][::-1].copy(), xm)
                S, X, k = join(S, X, k, FS, FX, len(FS))
                return S[:k], X[:k], used[:nu], OK, 1.0, steps, E[:ke]
            if follow:
                s1, x1, code, ev = follow_step(P, L, F, C, (s, x), W)
                follow = code == CONT
            else:
                s1, x1, code, hit, ev = plain_step(P, L, F, C, (s, x), W)
                follow = code == FOLLOW
                if hit:
                    E, E, ke = _push(E, E, ke, s1, s1)
            steps += ev
            if code == LEAVE:
                E, E, ke = _push(E, E, ke, s, s)
                continue
            if code not in (CONT, FOLLOW):
                break
            if s1 != s:  # a step's q', q'' at s1 are in W[2], W[3]
                W[0][:], W[1][:] = W[2], W[3]
            s, x = s1, x1
            S, X, k = _push(S, X, k, s, x)
        if steps > max_steps:
            return S[:k], X[:k], used[:nu], BUDGET, s, steps, E[:ke]
        if code == CONT or code == FOLLOW:  # the last step reached the end: no curve met on the way
            code = END
        if code not in (END, BACK):
            return S[:k], X[:k], used[:nu], code, s, steps, E[:ke]
        while nxt < len(sw[0]) and sw[0][nxt] <= s + 1e-12:
            nxt += 1
        final = code == END or nxt == len(sw[0])
        if final:  # the braking curve into the end, continued back
            BS, BXs, kb = FS.copy(), FX.copy(), kf
        else:
            BS, BXs, kb = np.empty(4096), np.empty(4096), 1
            BS[0], BXs[0] = sw[0][nxt], sw[1][nxt] * (1 - MARGIN)
            E, E, ke = _push(E, E, ke, BS[0], BS[0])
            used[nu], nu = nxt, nu + 1
        BS, BXs, kb, code, where, ev = backward(P, L, F, C, (BS, BXs, kb, S, X, k), W)
        steps += ev
        if code != OK:
            return S[:k], X[:k], used[:nu], code, where, steps, E[:ke]
        E, E, ke = _push(E, E, ke, where, where)
        S, X, k = join(S, X, k, BS, BXs, kb)
        if final:
            return S[:k], X[:k], used[:nu], OK, 1.0, steps, E[:ke]
        s, x, follow = sw[0][nxt], sw[1][nxt] * (1 - MARGIN), sw[2][nxt]
        path_at(P, s, W[0], W[1])
        nxt += 1
