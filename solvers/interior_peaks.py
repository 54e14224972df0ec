"""Where inside a segment a limit row peaks: the point the fixed interior fractions can miss.

A row a s'' + b s'^2 + c is checked (DPs) or imposed (SOCPs with `interior=k`) at fixed fractions of
every segment.  Where the path is smooth on the scale of a segment that is enough; at a sharp
turning point or cusp (a joint's q'' peaking over a width far below a segment) the row's s'^2
coefficient b -- M q'' + q'^T C q' -- rises to its peak between two fixed points and the profile
breaks the limit there (paths/robust_paths.py builds such paths: 25-250 % over on the DELTA).

`peak_fractions` finds those segments from the samples the caller already has, at no extra cost
for a smooth path: a sample of some row's b / h that stands out of the straight line through its
two neighbours by more than BUMP of the segment's largest |b| / h is a feature the fixed points do
not resolve (a smooth row leaves second differences ~ b'' h^2, orders below that).  Only those
segments are scanned for the largest max_rows |b| / h: SCAN points, then ROUNDS of zooming in on
the largest by SCAN points each, to a fraction's resolution ~(2 / SCAN)^(ROUNDS + 1); the peak's
fraction is returned so the caller checks or imposes every row there as well (none when the
largest value is at a segment end: a node, checked anyway).

Not a proof: a peak so narrow that its tails do not reach the nearest fixed point is invisible to
any sampling check, the referee's included.
"""

from __future__ import annotations

import numpy as np

from solvers.problem import Problem

BUMP = 0.02  # a sample 2 % of the segment's largest |b| / h off its neighbours' line: a feature
SCAN = 16
ROUNDS = 3


def _sharpness(problem: Problem, s: np.ndarray) -> np.ndarray:
    """f = max over the limit rows of |b| / h at path parameters s (any shape)."""
    rows = problem.limit_rows(problem.dynamics(s.ravel()))
    if not len(rows.h):
        return np.zeros(s.shape)
    return (np.abs(rows.b) / rows.h).max(axis=1).reshape(s.shape)


def bumpy(f: np.ndarray) -> np.ndarray:
    """Segments whose samples f (N, M) or (N, M, r) -- M in order along the segment, r rows each
    read apart -- do not lie on smooth curves: some sample off its neighbours' mean by more than
    BUMP of the segment's largest |f|, or of the median segment's largest where that is more (a
    segment where every row is near zero has no peak worth a point).  Signed and per row, so
    neither a row crossing zero nor the largest row changing makes a kink."""
    f = f if f.ndim == 3 else f[:, :, None]
    if f.shape[1] < 3:
        return np.zeros(len(f), bool)
    off = np.abs(f[:, 1:-1] - 0.5 * (f[:, :-2] + f[:, 2:])).max(axis=(1, 2))
    top = np.abs(f).max(axis=(1, 2))
    return off > BUMP * np.maximum(top, np.median(top))


def knot_segments(problem: Problem, s: np.ndarray) -> np.ndarray:
    """The segments of the grid s with a knot of the path's polynomial pieces (its `pieces()`, e.g.
    a CSV spline's rows) inside.  A row's curvature jumps at a knot (a cubic spline's third
    derivative does), and the margins, second differences of samples within the segment, see the
    knot only through stencils that straddle it, so they need not bound the row there.  Measured on
    CSV splines that ring around two rows 1e-3 to 3e-2 of the median step apart (the robustness
    suite's near-repeated-waypoints among them): a row 0.04 to 0.5 % over its limit beside a knot,
    near a segment's end and in its middle, at 100 to 300 segments; the audit found it, bumpy() and
    the referee did not.  The callers refine those segments at the profile's worst point
    (solvers.worst_point, which looks at the knots too).  Bool (N,); all False for a path without
    pieces."""
    N = len(s) - 1
    out = np.zeros(N, bool)
    inside = knots_inside(problem, s)
    if inside is not None:
        out[inside[0]] = True
    return out


def knots_inside(problem: Problem, s: np.ndarray):
    """(segment, fraction) of every knot of the path's pieces strictly inside a segment of the
    grid s (a knot within rounding of a node is on the node), or None without pieces."""
    pp = problem.path.pieces()
    if pp is None:
        return None
    N = len(s) - 1
    x = np.asarray(pp.x, float)
    seg = np.clip(np.searchsorted(s, x, side="right") - 1, 0, N - 1)
    ds = s[seg + 1] - s[seg]
    j = (x > s[seg] + 1e-9 * ds) & (x < s[seg + 1] - 1e-9 * ds)
    return seg[j], (x[j] - s[seg[j]]) / ds[j]


def peak_fractions(problem: Problem, s0: np.ndarray, s1: np.ndarray, theta: np.ndarray,
                   b_scaled: np.ndarray) -> np.ndarray:
    """Per segment [s0_k, s1_k], the fraction in (0, 1) where max |b| / h peaks, for the segments
    whose samples at `theta` (N, M, ascending) with values b_scaled = b / h (N, M, r) are bumpy;
    NaN for the others (nothing to add)."""
    out = np.full(len(s0), np.nan)
    ks = np.flatnonzero(bumpy(b_scaled))
    if not ks.size:
        return out
    ds = (s1 - s0)[ks, None]
    lo, hi = np.zeros((len(ks), 1)), np.ones((len(ks), 1))
    best = None
    for _ in range(ROUNDS + 1):
        x = lo + (hi - lo) * np.linspace(0.0, 1.0, SCAN)[None, :]
        x = np.clip(x, 1e-9, 1 - 1e-9)  # inside the segment: its ends are nodes, checked anyway
        f = _sharpness(problem, s0[ks, None] + x * ds)
        j = np.argmax(f, axis=1)
        best = x[np.arange(len(ks)), j]
        step = (hi - lo)[:, 0] / (SCAN - 1)
        lo[:, 0], hi[:, 0] = np.maximum(best - step, 0.0), np.minimum(best + step, 1.0)
    # a largest value at a segment's end is a node's, which every check holds already
    best[(best <= 2e-9) | (best >= 1 - 2e-9)] = np.nan
    out[ks] = best
    return out


def sample_rows(problem: Problem, s0: np.ndarray, s1: np.ndarray, theta: np.ndarray):
    """The limit rows and joint velocities q' at s0_k + theta[k, m] (s1_k - s0_k): a, b, c
    (N, M, r), h (r,), dq (N, M, n), kind and joint of each row."""
    N, M = theta.shape
    d = problem.dynamics((s0[:, None] + theta * (s1 - s0)[:, None]).ravel())
    rows = problem.limit_rows(d)
    r = len(rows.h)
    a, b, c = (x.reshape(N, M, r) for x in (rows.a, rows.b, rows.c))
    return a, b, c, rows.h, d.dq.reshape(N, M, -1), rows.joint


def rows_with_peaks(problem: Problem, s0: np.ndarray, s1: np.ndarray, theta: np.ndarray):
    """`sample_rows` at theta (N, M), and where a row peaks sharply between those points one
    more column: the peak's fraction, elsewhere a repeat of the first point (its values copied).
    Returns (theta, a, b, c, h, dq, joint, peak) with peak (N,) bool (None: no column added)."""
    s0, s1 = np.asarray(s0, float), np.asarray(s1, float)
    a, b, c, h, dq, joint = sample_rows(problem, s0, s1, theta)
    if not len(h):
        return theta, a, b, c, h, dq, joint, None
    frac = peak_fractions(problem, s0, s1, theta, b / h)
    got = np.isfinite(frac)
    if not got.any():
        return theta, a, b, c, h, dq, joint, None
    extra = [x[:, :1].copy() for x in (theta, a, b, c, dq)]
    new = sample_rows(problem, s0[got], s1[got], frac[got][:, None])
    extra[0][got, 0] = frac[got]
    for x, y in zip(extra[1:], (new[0], new[1], new[2], new[4]), strict=True):
        x[got] = y
    theta, a, b, c, dq = (np.concatenate([x, y], axis=1) for x, y in
                          zip((theta, a, b, c, dq), extra, strict=True))
    return theta, a, b, c, h, dq, joint, got
