"""The two passes of reachability analysis (TOPP-RA, Pham & Pham 2018), compiled (numba).

Stage i holds x = s'^2 at node i and u, the constant s'' on segment i; the next node's x is
x + 2 ds_i u.  The stage's own rows (P x + Q u <= R, any number) make a fixed convex polygon
(lp2d.polygon).  Backward: the controllable set K_i is the x-range of that polygon cut by the
strip K_{i+1}.lo <= x + 2 ds_i u <= K_{i+1}.hi, from K_N = {sd_end^2}.  Forward: from x_0 = sd_start^2,
the largest u the polygon's slice at x_i allows that lands in K_{i+1} (greedy, time-optimal).
"""

from __future__ import annotations

import numba
import numpy as np

from solvers.phase_plane.lp2d import best_vertex, clip, polygon, special_lines

STRIP_HI, STRIP_LO = -20, -21  # labels: the next stage's highest / lowest controllable x


@numba.njit(cache=True)
def controllable(P, Q, R, box, ds, x_end, V, L, nv):
    """Backward pass.  P, Q, R (S, m) the stages' rows, box (S, 4), ds (S,); the polygons go to
    V (S, m + 7, 2), L (S, m + 7), nv (S,).  Returns (K (S + 1, 2), stage, why): stage -1 when
    every set is non-empty, else the stage whose set emptied, why = (the row or strip side that
    emptied it, the two rows through the vertex nearest to it)."""
    S, m = P.shape
    K = np.empty((S + 1, 2))
    K[S, 0], K[S, 1] = x_end, x_end
    W, M = np.empty((m + 7, 2)), np.empty(m + 7, np.int64)
    W2, M2 = np.empty((m + 7, 2)), np.empty(m + 7, np.int64)
    why = np.full(3, -100, np.int64)
    first = np.empty(m + 7, np.int64)
    for i in range(S - 1, -1, -1):
        Vi, Li = V[i], L[i]
        # the rows on the next stage's polygon first: a row binds on neighbouring stages alike
        nf = 0
        if i < S - 1:
            for k in range(nv[i + 1]):
                if L[i + 1, k] >= 0:
                    first[nf] = L[i + 1, k]
                    nf += 1
        n, last = polygon(P[i], Q[i], R[i], box[i], Vi, Li, W, M, first[:nf])
        if n == 0:
            why[0], why[1], why[2] = last, Li[0], Li[1]
            return K, i, why
        nv[i] = n
        g = 2.0 * ds[i]
        Sp = special_lines(box[i])
        Sp[4, 0], Sp[4, 1], Sp[4, 2] = 1.0, g, K[i + 1, 1]
        Sp[5, 0], Sp[5, 1], Sp[5, 2] = -1.0, -g, -K[i + 1, 0]
        n1 = clip(Vi, Li, n, 1.0, g, K[i + 1, 1], STRIP_HI, W, M, P[i], Q[i], R[i], Sp)
        n2 = clip(W, M, n1, -1.0, -g, -K[i + 1, 0], STRIP_LO, W2, M2, P[i], Q[i], R[i],
                  Sp) if n1 > 0 else 0
        if n2 == 0:
            if n1 == 0:  # even the slowest state the rows allow lands above K_{i+1}
                k, why[0] = best_vertex(Vi, n, 1.0, g), STRIP_HI
            else:  # even the fastest lands below it
                k, why[0] = best_vertex(Vi, n, -1.0, -g), STRIP_LO
            why[1], why[2] = Li[k - 1 if k > 0 else n - 1], Li[k]
            return K, i, why
        lo, hi = np.inf, -np.inf
        for k in range(n2):
            lo, hi = min(lo, W2[k, 0]), max(hi, W2[k, 0])
        K[i, 0], K[i, 1] = max(lo, 0.0), hi
    return K, -1, why


@numba.njit(cache=True)
def _slice_top(V, n, x):
    """The largest u of the polygon V[:n] on the vertical line at x, x first clamped into the
    polygon's x-range (a controllable set's end can pass its vertex by an ulp), an edge within
    rounding of vertical taken as vertical (its two ends' x an ulp apart)."""
    lo, hi = np.inf, -np.inf
    for k in range(n):
        lo, hi = min(lo, V[k, 0]), max(hi, V[k, 0])
    x = min(max(x, lo), hi)
    tol = 1e-12 * max(abs(lo), abs(hi))  # an edge this close to vertical is one (rounding)
    top = -np.inf
    for k in range(n):
        k1 = k + 1 if k + 1 < n else 0
        x0, u0, x1, u1 = V[k, 0], V[k, 1], V[k1, 0], V[k1, 1]
        if min(x0, x1) - tol <= x <= max(x0, x1) + tol:
            if abs(x1 - x0) > tol:
                f = min(max((x - x0) / (x1 - x0), 0.0), 1.0)
                top = max(top, u0 + f * (u1 - u0))
            else:
                top = max(top, max(u0, u1))
    return top


@numba.njit(cache=True)
def forward(V, nv, K, ds, x_start):
    """Greedy forward pass: x (S + 1,) with x_0 = x_start, each step the largest u of the stage's
    polygon at x_i that keeps x_{i+1} in K_{i+1}."""
    S = len(ds)
    x = np.empty(S + 1)
    x[0] = x_start
    for i in range(S):
        xi = min(max(x[i], K[i, 0]), K[i, 1])
        g = 2.0 * ds[i]
        u = min(_slice_top(V[i], nv[i], xi), (K[i + 1, 1] - xi) / g)
        x[i + 1] = min(max(xi + g * u, K[i + 1, 0]), K[i + 1, 1])
    return x


@numba.njit(cache=True)
def polygon_rows(P, Q, R, L, nv):
    """The rows each stage's polygon (from `controllable`: L, nv) has an edge on, packed to the
    left of (S, most edges) arrays, padding P = Q = 0, R = 1.  The polygon is the box cut by every
    row, so these rows and the box describe the same set as all of them (the others are implied):
    the exact step solves over these few instead of every row."""
    S = P.shape[0]
    width = 1
    for i in range(S):
        width = max(width, nv[i])
    Pc, Qc, Rc = np.zeros((S, width)), np.zeros((S, width)), np.ones((S, width))
    for i in range(S):
        n = 0
        for k in range(nv[i]):
            j = L[i, k]
            if j < 0:
                continue
            seen = False
            for t in range(n):  # a row with two edges (a rounding-split one) once
                if Pc[i, t] == P[i, j] and Qc[i, t] == Q[i, j] and Rc[i, t] == R[i, j]:
                    seen = True
            if not seen:
                Pc[i, n], Qc[i, n], Rc[i, n] = P[i, j], Q[i, j], R[i, j]
                n += 1
    return Pc, Qc, Rc

