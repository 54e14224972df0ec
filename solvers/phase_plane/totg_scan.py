"""totg's switching-point condition, compiled (numba): at points s, the maximum-velocity curve
x_mvc, its slope condition g = x_mvc' - 2 s''_min, and which curve binds (`totg_switch` says what
they mean and how the scan uses them).

`derivatives` reads q', q'', q''' at many s from the path's own piecewise polynomial (the layout
of `totg_rows.path_at`, plus q'''), by Horner's rule; `condition` takes those arrays, however
they were obtained (a path without pieces gives its own evaluation), so both run the same code.
"""

from __future__ import annotations

import numba
import numpy as np

from solvers.phase_plane.totg_rows import CANCEL, piece

LIVE = 1e-300  # |q'| above this: the joint's rows involve s''


@numba.njit(cache=True)
def derivatives(brk, c1, c2, c3, s):
    """q', q'', q''' (each (len(s), joints)) at s from the pieces' coefficients (PPoly layout)."""
    n, nj = s.shape[0], c1.shape[2]
    out = (np.empty((n, nj)), np.empty((n, nj)), np.empty((n, nj)))
    for p in range(n):
        t = min(max(s[p], brk[0]), brk[-1])
        i = piece(brk, t)
        d = t - brk[i]
        for j in range(nj):
            for c, o in ((c1, out[0]), (c2, out[1]), (c3, out[2])):
                v = 0.0
                for k in range(c.shape[0]):
                    v = v * d + c[k, i, j]
                o[p, j] = v
    return out


@numba.njit(cache=True)
def condition(dq, ddq, d3, alo, ahi, vlo, vhi, acc):
    """x_mvc, g, whether the VLC binds, and the index of the binding curve (a joint's VLC, then
    the pairs' ALC i * n + j, then a joint's q'' bound where its q' is zero), per point."""
    N, n = dq.shape
    X, G = np.empty(N), np.empty(N)
    V, J = np.empty(N, np.bool_), np.empty(N, np.int64)
    for p in range(N):
        q, dd, t = dq[p], ddq[p], d3[p]
        x, xs, w = np.inf, 0.0, 0
        for i in range(n):  # the VLC per joint, and its slope -2 x q'' / q'
            c, sl = np.inf, 0.0
            if abs(q[i]) > LIVE:
                c = ((vhi[i] if q[i] > 0 else vlo[i]) / q[i]) ** 2
                sl = -2 * c * dd[i] / q[i]
            if c < x or (w == 0 and i == 0):
                x, xs, w = c, sl, i
        if acc:
            for i in range(n):
                a_i = alo[i] if q[i] > 0 else ahi[i]  # the lower bound of s'' of joint i
                for j in range(n):
                    if i == j or not (abs(q[i]) > LIVE and abs(q[j]) > LIVE):
                        continue  # i == j: D = 0 exactly, never a pair
                    A_j = ahi[j] if q[j] > 0 else alo[j]  # the upper bound of joint j
                    sg = 1.0 if q[i] * q[j] > 0 else -1.0
                    D = sg * (dd[j] * q[i] - dd[i] * q[j])
                    if not D > CANCEL * (abs(dd[j] * q[i]) + abs(dd[i] * q[j])):
                        continue  # parallel bounds
                    Nn = sg * (A_j * q[i] - a_i * q[j])
                    c = Nn / D
                    if c < x:
                        Dp = sg * (t[j] * q[i] - t[i] * q[j])
                        Np = sg * (A_j * dd[i] - a_i * dd[j])
                        x, xs, w = c, (Np * D - Nn * Dp) / D**2, n + i * n + j
            for i in range(n):  # a joint at rest in q': q'' x alone
                if abs(q[i]) > LIVE or dd[i] == 0:
                    continue
                c = (ahi[i] if dd[i] > 0 else alo[i]) / dd[i]
                if c < x:
                    x, xs, w = c, -c * t[i] / dd[i], n + n * n + i
        lo = -np.inf
        if acc:
            for i in range(n):
                if abs(q[i]) > LIVE:
                    r = dd[i] * x
                    lo = max(lo, ((alo[i] if q[i] > 0 else ahi[i]) - r) / q[i])
        g = xs - 2 * lo
        X[p], V[p], J[p] = x, w < n, w
        G[p] = g if np.isfinite(x) and x > 0 and np.isfinite(g) else np.nan
    return X, G, V, J
