"""The chord bound: how far a row sampled at k + 1 uniform points of a segment can bow between two.

Shared by the two families that certify their rows on the whole segment (ra-certified in the
phase plane, the SOCPs with `certify=True`), so both tighten a row by the same margin.

With constant s'' = u on a segment, s'^2 = x + 2 sigma ds u at fraction sigma, and every limit row
is r(sigma) = alpha(sigma) u + beta(sigma) x + gamma(sigma).  On a sub-interval of width 1 / k
the row departs from its chord by at most max|r''| / (8 k^2), and |r''| <= |u| |alpha''| +
x |beta''| + |gamma''| (x >= 0).  Each second derivative is taken as MARGIN times the largest
second difference of the samples within two points either side (`chord_margins`), so the margin
is linear in (x, |u|): each side of a row stays two half-planes (u >= 0, u <= 0).  Not a proof
where a row's curvature changes over far less than 1 / k of a segment (solvers.interior_peaks
finds those segments; the callers refine there).
"""

from __future__ import annotations

import numba
import numpy as np

# the bound on |f''| over a sub-interval: this times the nearby second differences.  4 covers a
# kink of f anywhere in a sub-interval (f'' a point mass M: the bow is at most M h / 4, and the
# second difference of the stencil around the nearest point at least M h / 2); 2 covered only a
# spread f''.  A row of a cubic spline's path has such kinks (q'' is piecewise linear), and a
# joint with a smoothed tent in q'' broke its acceleration limit by 0.9 % at MARGIN = 2 between
# two samples (a hostile review: ra-certified and socp-clarabel, certify, 10 to 400 segments)
MARGIN = 4.0


def uniform_fractions(k: int) -> np.ndarray:
    """The k + 1 points sigma_j = j / k of a segment the margins are computed at, its nodes included."""
    return np.arange(k + 1) / k


def chord_margins(f: np.ndarray, k: int) -> np.ndarray:
    """Per uniform point (axis 1, k + 1 of them; any trailing axes) the bound on how far f bows
    between it and its neighbours: MARGIN / 8 times the largest |second difference| within two
    points either side.  (The second difference over a step 1 / k is f'' / k^2, so this is
    MARGIN max|f''| / (8 k^2), the chord bound on a sub-interval of width 1 / k.)"""
    if k < 2:
        raise ValueError("certify needs interior >= 2 (three points a segment)")
    if f.shape[1] != k + 1:
        raise ValueError(f"chord_margins: {f.shape[1]} points on axis 1, expected k + 1 = {k + 1}")
    flat = np.ascontiguousarray(f, dtype=float).reshape(f.shape[0], k + 1, -1)
    return _margins(flat, k).reshape(f.shape)


@numba.njit(cache=True)
def _margins(f, k):
    """chord_margins on f (N, k + 1, T), compiled: at point p the largest |second difference|
    at the points p - 2 .. p + 2 clamped to 1 .. k - 1 (the ends take their neighbour's)."""
    N, _, T = f.shape
    out = np.empty_like(f)
    scale = MARGIN / 8.0
    for i in range(N):
        for c in range(T):
            for p in range(k + 1):
                near = 0.0
                for t in range(p - 2, p + 3):
                    j = min(max(t, 1), k - 1)
                    near = max(near, abs(f[i, j - 1, c] - 2 * f[i, j, c] + f[i, j + 1, c]))
                out[i, p, c] = scale * near
    return out


def exact_path_ends(m: np.ndarray, k: int) -> np.ndarray:
    """Margins m (N, k + 1, ...) with the path's two ends imposed exactly, in place: a boundary
    speed may sit right on a limit there.  On [0, 1/k] the bow tau (1 - tau) r'' / (2 k^2) is also
    below (1 - tau) r_0 + tau (r_1 + r'' / (2 k^2)), so point 0 needs no margin if point 1 takes
    four times its own (and the same at the far end)."""
    m[0, 1], m[-1, k - 1] = 4 * m[0, 1], 4 * m[-1, k - 1]
    m[0, 0], m[-1, k] = 0.0, 0.0
    return m
