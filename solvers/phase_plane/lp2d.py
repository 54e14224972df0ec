"""An exact two-variable LP, compiled (numba): the feasible set as a convex polygon.

Every stage of reachability analysis is an LP in two unknowns (s'^2 at a node and the segment's
constant s'').  Its rows never change between the passes, only the two rows that tie the stage to
its neighbour do, so the stage's feasible polygon is built once, deterministically, by clipping a
box by every half-plane p x + q u <= r in turn (Sutherland-Hodgman on a convex polygon), and each
LP of the passes is then a clip by one or two more rows and a scan of the few vertices left.  No
randomness, no pivoting: the answer is a vertex of the exact intersection, up to rounding.

Each polygon edge carries the label of the row it lies on (>= 0 a row's index, BOX_* a side of
the box), so an empty or binding set can say which rows bound it.

A vertex counts as inside a row when it breaks it by at most EPS of the row's terms' sizes
(|p x| + |q u| + |r|): a zero-width strip lo <= x + 2 ds u <= hi with lo = hi (the last stage's
fixed end speed) leaves a segment instead of rounding to nothing.
"""

from __future__ import annotations

import numba
import numpy as np

EPS = 1e-12
# edge labels of the box sides (negative, so they never clash with a row's index)
BOX_ULO, BOX_XHI, BOX_UHI, BOX_XLO = -10, -11, -12, -13
OPTIMAL, INFEASIBLE = 0, 1


@numba.njit(cache=True)
def box_polygon(xlo, xhi, ulo, uhi, V, L):
    """The box as a counter-clockwise polygon into V (>= 4, 2), edge labels into L; returns 4."""
    V[0, 0], V[0, 1] = xlo, ulo
    V[1, 0], V[1, 1] = xhi, ulo
    V[2, 0], V[2, 1] = xhi, uhi
    V[3, 0], V[3, 1] = xlo, uhi
    L[0], L[1], L[2], L[3] = BOX_ULO, BOX_XHI, BOX_UHI, BOX_XLO
    return 4


@numba.njit(cache=True)
def special_lines(box):
    """The lines of the negative labels (box sides, then two strip rows set by the caller), in
    the order `_line` reads them: (8, 3) rows p, q, r of p x + q u <= r."""
    S = np.zeros((8, 3))
    S[0, 1], S[0, 2] = -1.0, -box[2]  # u >= ulo
    S[1, 0], S[1, 2] = 1.0, box[1]  # x <= xhi
    S[2, 1], S[2, 2] = 1.0, box[3]  # u <= uhi
    S[3, 0], S[3, 2] = -1.0, -box[0]  # x >= xlo
    return S


@numba.njit(cache=True)
def _line(label, P, Q, R, S):
    if label >= 0:
        return P[label], Q[label], R[label]
    j = -label - 10 if label > -20 else -label - 16  # box sides 0..3, strip rows 4, 5
    return S[j, 0], S[j, 1], S[j, 2]


@numba.njit(cache=True)
def _cut(x0, u0, x1, u1, t, edge, p, q, r, P, Q, R, S):
    """Where the edge from (x0, u0) to (x1, u1), on the line of label `edge`, crosses
    p x + q u = r: the two lines' intersection, solved from their own coefficients so that no
    rounding of earlier vertices accumulates (the chord's point t when they are near parallel)."""
    pe, qe, re = _line(edge, P, Q, R, S)
    det = pe * q - p * qe
    if abs(det) > 1e-9 * (abs(pe * q) + abs(p * qe)):
        return (re * q - r * qe) / det, (pe * r - p * re) / det
    return x0 + t * (x1 - x0), u0 + t * (u1 - u0)


@numba.njit(cache=True)
def clip(V, L, n, p, q, r, label, W, M, P, Q, R, S):
    """The convex polygon V[:n] (edge k from vertex k to k + 1 on row L[k]) cut by p x + q u <= r,
    written to W, M; returns its vertex count (0: empty).  At most n + 1 vertices come out.
    P, Q, R, S: the lines of the labels (rows, and `special_lines`)."""
    m = 0
    for k in range(n):
        k1 = k + 1 if k + 1 < n else 0
        x0, u0, x1, u1 = V[k, 0], V[k, 1], V[k1, 0], V[k1, 1]
        d0 = p * x0 + q * u0 - r
        d1 = p * x1 + q * u1 - r
        in0 = d0 <= EPS * (abs(p * x0) + abs(q * u0) + abs(r))
        in1 = d1 <= EPS * (abs(p * x1) + abs(q * u1) + abs(r))
        if in0:
            W[m, 0], W[m, 1], M[m] = x0, u0, L[k]
            m += 1
            if not in1:  # leaving: the edge runs on to the cut, then along the new row
                t = d0 / (d0 - d1)
                if t <= 0.0:
                    M[m - 1] = label
                else:
                    W[m, 0], W[m, 1] = _cut(x0, u0, x1, u1, t, L[k], p, q, r, P, Q, R, S)
                    M[m] = label
                    m += 1
        elif in1:  # entering: from the cut along the old edge
            t = d0 / (d0 - d1)
            if t < 1.0:
                W[m, 0], W[m, 1] = _cut(x0, u0, x1, u1, t, L[k], p, q, r, P, Q, R, S)
                M[m] = L[k]
                m += 1
    return m


@numba.njit(cache=True)
def polygon(P, Q, R, box, V, L, W, M, first):
    """The box (xlo, xhi, ulo, uhi) cut by every row P[i] x + Q[i] u <= R[i] (labelled i), into
    V, L (each at least len(P) + 5 long; W, M the same size, scratch).  Returns (n, last): the
    vertex count and, when it is 0, the row that emptied it (else -1); on emptiness V[:2], L[:2]
    hold the vertex of the last non-empty polygon that broke that row least and its two edges.
    The rows `first` (indices, any) are cut by before the rest: the same polygon (each vertex is
    solved from its two rows' own coefficients), but rows likely to bind, taken first, leave the
    polygon small early, so most others are passed over by its bounding box alone."""
    n = box_polygon(box[0], box[1], box[2], box[3], V, L)
    S = special_lines(box)
    xlo, xhi, ulo, uhi = box[0], box[1], box[2], box[3]
    nf = len(first)
    for t in range(nf + len(P)):
        i = first[t] if t < nf else t - nf
        p, q = P[i], Q[i]
        # a row that holds on the polygon's bounding box cuts nothing (padding rows among them)
        if p * (xhi if p > 0 else xlo) + q * (uhi if q > 0 else ulo) <= R[i]:
            continue
        worst = -np.inf  # a row every vertex keeps cuts nothing: no copy
        for k in range(n):
            worst = max(worst, p * V[k, 0] + q * V[k, 1] - R[i]
                        - EPS * (abs(p * V[k, 0]) + abs(q * V[k, 1]) + abs(R[i])))
        if worst <= 0.0:
            continue
        m = clip(V, L, n, p, q, R[i], i, W, M, P, Q, R, S)
        if m == 0:
            best, kb = np.inf, 0
            for k in range(n):
                d = P[i] * V[k, 0] + Q[i] * V[k, 1] - R[i]
                if d < best:
                    best, kb = d, k
            x, u, e0, e1 = V[kb, 0], V[kb, 1], L[kb - 1 if kb > 0 else n - 1], L[kb]
            V[0, 0], V[0, 1], L[0], L[1] = x, u, e0, e1
            return 0, i
        xlo, xhi, ulo, uhi = np.inf, -np.inf, np.inf, -np.inf
        for k in range(m):
            V[k, 0], V[k, 1], L[k] = W[k, 0], W[k, 1], M[k]
            xlo, xhi = min(xlo, W[k, 0]), max(xhi, W[k, 0])
            ulo, uhi = min(ulo, W[k, 1]), max(uhi, W[k, 1])
        n = m
    return n, -1


@numba.njit(cache=True)
def best_vertex(V, n, cx, cu):
    """Index of the vertex of V[:n] with the least cx x + cu u (the first of ties)."""
    kb, best = 0, np.inf
    for k in range(n):
        v = cx * V[k, 0] + cu * V[k, 1]
        if v < best:
            best, kb = v, k
    return kb


@numba.njit(cache=True)
def lp2d(c, A, b, box):
    """min c . z subject to A z <= b and the box (xlo, xhi, ulo, uhi), z = (x, u).

    Returns (status, z, value, on_box): OPTIMAL or INFEASIBLE; on_box tells that a side of the box
    is one of the two rows through the optimal vertex (the rows alone may then be unbounded in the
    direction -c: the box is what holds the answer)."""
    m = len(b)
    V, L = np.empty((m + 5, 2)), np.empty(m + 5, np.int64)
    W, M = np.empty((m + 5, 2)), np.empty(m + 5, np.int64)
    n, _ = polygon(A[:, 0].copy(), A[:, 1].copy(), b, box, V, L, W, M, np.zeros(0, np.int64))
    z = np.full(2, np.nan)
    if n == 0:
        return INFEASIBLE, z, np.nan, False
    k = best_vertex(V, n, c[0], c[1])
    z[0], z[1] = V[k, 0], V[k, 1]
    on_box = L[k] < 0 or L[k - 1 if k > 0 else n - 1] < 0
    return OPTIMAL, z, c[0] * z[0] + c[1] * z[1], on_box
