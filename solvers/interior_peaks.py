"""Where inside a segment a limit row peaks: the point the fixed interior fractions can miss.

A row a s'' + b s'^2 + c is checked (DPs) or imposed (SOCPs with `interior=k`) at fixed fractions of
every segment.  Where the path is smooth on the scale of a segment that is enough; at a sharp
turning point or cusp (a joint's q'' peaking over a width far below a segment) the row's s'^2
coefficient b -- M q'' + q'^T C q' -- rises to its peak between two fixed points and the profile
breaks the limit there (paths/robust_paths.py builds such paths: 25-250 % over on the DELTA).

`peak_fractions` finds those segments from the samples the caller already has, at no extra cost
for a smooth path: a sample of f = max_rows |b| / h that stands out of the straight line through
its two neighbours by more than BUMP of f's largest value in the segment is a feature the fixed
points do not resolve (a smooth f leaves second differences ~ f'' h^2, orders below that).  Only
those segments are scanned: SCAN points, then ROUNDS of zooming in on the largest by SCAN points
each, to a fraction's resolution ~(2 / SCAN)^(ROUNDS + 1), and the peak's fraction is returned so
the caller checks or imposes every row there as well.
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
    """Segments (rows of f, samples in order along the segment) whose samples do not lie on a
    smooth curve: some sample off its neighbours' mean by more than BUMP of the row's largest."""
    if f.shape[1] < 3:
        return np.zeros(len(f), bool)
    off = np.abs(f[:, 1:-1] - 0.5 * (f[:, :-2] + f[:, 2:]))
    return off.max(axis=1) > BUMP * np.abs(f).max(axis=1)


def peak_fractions(problem: Problem, s0: np.ndarray, s1: np.ndarray, theta: np.ndarray,
                   b_scaled: np.ndarray) -> np.ndarray:
    """Per segment [s0_k, s1_k], the fraction in (0, 1) where max |b| / h peaks, for the segments
    whose samples at `theta` (N, M, ascending) with values b_scaled = max |b| / h (N, M) are bumpy;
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
    out[ks] = best
    return out
