"""Where on a segment a profile comes closest to (or beyond) a limit: the refinement of the
solvers that certify their rows (ra-certified, the SOCPs with `certify=True`) where a row's samples
are too bumpy for the chord bound (solvers.chord_bound).

A row whose second derivative changes over a small share of a segment (a turning point's q''
peaking over 1e-4 of s: solvers.interior_peaks) is not bounded by second differences of samples
an eighth of a segment apart.  On those segments the profile's own worst point is found instead:
every row and joint velocity ratio at SCAN points, then ROUNDS of zooming in around the largest
local maxima and the path's knots; the solver imposes the rows there too and solves again
(cutting planes), until no point breaks a limit.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.interior_peaks import knots_inside
from solvers.problem import Problem

SCAN = 256  # points per segment: a feature 1e-4 of s wide spans ten at 400 segments
KNOT_SCAN = 64  # on a segment refined for a path knot alone: smooth rows on each side of it
ZOOM, ROUNDS = 17, 4  # then 4 rounds of 17 points across the bracket around the worst so far:
# it shrinks 8-fold a round, from 2 / SCAN to ~2e-6 of a segment, where a row's value is within
# ~1e-12 of its peak (its curvature there times the square); one call to the path a round
LEADS = 3  # the scan's largest local maxima the zoom starts from (and every knot inside)
EDGE = 1e-6  # the zoom's closest approach to a node, as a fraction of the segment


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


def worst_points(problem: Problem, dyn: PathDynamics, x: np.ndarray, segs: np.ndarray,
                 fine: np.ndarray | None = None):
    """Per segment of segs the fraction where the profile's worst ratio peaks, and that ratio.
    The zoom starts from several places at once (LEADS): the scan's largest local maxima and the
    path's knots inside the segment, where a row's curvature jumps.  From the scan's best alone
    it missed a higher peak beside a knot a fortieth of a segment from it (a row 1.6e-5 over its
    limit, CSV rows 2.5e-3 of the median step apart, 100 segments).  fine (bool per segment of
    segs, None: all): the segments scanned at SCAN points, where a row's samples are bumpy (a
    feature far below a segment); the others, refined for a knot alone, at KNOT_SCAN (each piece
    is a smooth row, and every knot is a start)."""
    if fine is None or fine.all():
        return _worst(problem, dyn, x, segs, SCAN)
    at, worst = np.empty(len(segs)), np.empty(len(segs))
    for sel, scan in ((fine, SCAN), (~fine, KNOT_SCAN)):
        if sel.any():
            at[sel], worst[sel] = _worst(problem, dyn, x, segs[sel], scan)
    return at, worst


def _worst(problem: Problem, dyn: PathDynamics, x: np.ndarray, segs: np.ndarray, scan: int):
    K = len(segs)
    grid = np.linspace(0.0, 1.0, scan + 2)[1:-1]
    f = _ratios(problem, dyn, x, segs, np.tile(grid, (K, 1)))
    peak = np.ones(f.shape, bool)  # the local maxima of the scan
    peak[:, 1:] &= f[:, 1:] >= f[:, :-1]
    peak[:, :-1] &= f[:, :-1] >= f[:, 1:]
    top = np.argsort(np.where(peak, -f, np.inf), axis=1)[:, :LEADS]  # the largest first
    starts = [grid[top]]
    knots = knots_inside(problem, dyn.s)
    if knots is not None and len(knots[0]):
        where = {int(g): i for i, g in enumerate(segs)}
        rows = [where.get(int(g), -1) for g in knots[0]]
        per = np.zeros(K, int)
        for r in rows:
            if r >= 0:
                per[r] += 1
        if per.any():
            extra = np.repeat(starts[0][:, :1], per.max(), axis=1)  # padding: a repeat
            fill = np.zeros(K, int)
            for r, fr in zip(rows, knots[1], strict=True):
                if r >= 0:
                    extra[r, fill[r]] = fr
                    fill[r] += 1
            starts.append(extra)
    at = np.concatenate(starts, axis=1)  # (K, C) starting fractions
    best = np.full(at.shape, -np.inf)
    half = 1.0 / (scan + 1)
    offsets = np.linspace(-1.0, 1.0, ZOOM)
    for _ in range(ROUNDS):
        # up to EDGE of the nodes (which are imposed): clipped to the scan's own first and last
        # points, a knot at 0.9936 of a segment was never reached (a row 3e-5 over beside it)
        sig = np.clip(at[:, :, None] + half * offsets, EDGE, 1.0 - EDGE)
        g = _ratios(problem, dyn, x, segs, sig.reshape(K, -1)).reshape(sig.shape)
        j = np.argmax(g, axis=2)
        val = np.take_along_axis(g, j[..., None], axis=2)[..., 0]
        better = val > best
        at = np.where(better, np.take_along_axis(sig, j[..., None], axis=2)[..., 0], at)
        best = np.maximum(best, val)
        half *= 2.0 / (ZOOM - 1)
    c = np.argmax(best, axis=1)
    scan_best = f.max(axis=1)
    r = np.arange(K)
    at, best = at[r, c], best[r, c]
    at = np.where(best >= scan_best, at, grid[np.argmax(f, axis=1)])
    return at, np.maximum(best, scan_best)
