"""Where on a segment a profile comes closest to (or beyond) a limit: the refinement of the
solvers that certify their rows (ra-certified, the SOCPs with `certify=True`) where a row's samples
are too bumpy for the chord bound (solvers.chord_bound).

A row whose second derivative changes over a small share of a segment (a turning point's q''
peaking over 1e-4 of s: solvers.interior_peaks) is not bounded by second differences of samples
an eighth of a segment apart.  On those segments the profile's own worst point is found instead:
every row and joint velocity ratio at SCAN points, then ROUNDS of zooming in around the worst
sample; the solver imposes the rows there too and solves again (cutting planes), until no point
breaks a limit.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.problem import Problem

SCAN = 256  # points per segment: a feature 1e-4 of s wide spans ten at 400 segments
ZOOM, ROUNDS = 17, 4  # then 4 rounds of 17 points across the bracket around the worst so far:
# it shrinks 8-fold a round, from 2 / SCAN to ~2e-6 of a segment, where a row's value is within
# ~1e-12 of its peak (its curvature there times the square); one call to the path a round


def _ratios(problem: Problem, dyn: PathDynamics, x, segs, sig):
    """The worst limit ratio at fractions sig (K, M) of segments segs (K,) for s'^2 = x at the
    nodes (constant s'' on each segment, s'^2 linear in s)."""
    s0, ds = dyn.s[segs], np.diff(dyn.s)[segs]
    u = (x[segs + 1] - x[segs]) / (2 * ds)
    K, M = sig.shape
    d = problem.dynamics((s0[:, None] + sig * ds[:, None]).ravel())
    y = np.maximum(x[segs, None] + 2 * sig * (ds * u)[:, None], 0.0).ravel()
    worst = problem.velocity_ratio(d.dq * np.sqrt(y)[:, None]).max(axis=1)
    rows = problem.limit_rows(d)
    if len(rows.h):
        r = np.abs(rows.a * np.repeat(u, M)[:, None] + rows.b * y[:, None] + rows.c) / rows.h
        worst = np.maximum(worst, r.max(axis=1))
    return worst.reshape(K, M)


def worst_points(problem: Problem, dyn: PathDynamics, x: np.ndarray, segs: np.ndarray):
    """Per segment of segs the fraction where the profile's worst ratio peaks, and that ratio."""
    grid = np.linspace(0.0, 1.0, SCAN + 2)[1:-1]
    f = _ratios(problem, dyn, x, segs, np.tile(grid, (len(segs), 1)))
    j = np.argmax(f, axis=1)
    at, best = grid[j], f[np.arange(len(segs)), j]
    half = np.full(len(segs), 1.0 / (SCAN + 1))
    for _ in range(ROUNDS):
        sig = np.clip(at[:, None] + half[:, None] * np.linspace(-1.0, 1.0, ZOOM)[None, :],
                      grid[0], grid[-1])  # inside the segment: its ends are nodes, imposed
        f = _ratios(problem, dyn, x, segs, sig)
        j = np.argmax(f, axis=1)
        better = f[np.arange(len(segs)), j] > best
        at = np.where(better, sig[np.arange(len(segs)), j], at)
        best = np.maximum(best, f[np.arange(len(segs)), j])
        half = half * 2.0 / (ZOOM - 1)
    return at, best
