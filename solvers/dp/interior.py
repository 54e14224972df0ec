"""What a DP transition must also hold inside its segment: the limit rows and joint velocities at
INTERIOR_POINTS fractions of every segment (and at a row's sharp peak between them), as the arrays
the sweep's kernels read (solvers/dp/core.py)."""

from __future__ import annotations

import numpy as np

from solvers.interior_peaks import rows_with_peaks
from solvers.problem import Problem, velocity_bound

INTERIOR_POINTS = 8  # per segment, uniform in s, besides its two ends
CHECKS = ("interior", "nodes")


def interior_rows(problem: Problem, s: np.ndarray, loop_joints: np.ndarray, velocity: bool,
                  points: int = INTERIOR_POINTS):
    """What a transition must also hold inside its segment: the limit rows of the loop joints and
    (with `velocity`) their joint velocities, at `points` interior s of every segment.

    Returns (theta (N, M), a, b, c (N, M, r), h (r,), vb (N, M)): at s_k + theta[k, m] ds_k the row
    a s'' + b s'^2 + c lies within +-h and s'^2 <= vb, with s'^2 linear in s on the segment
    (constant s'') -- so the DP's answer holds between nodes as well, where the referee looks, and
    needs no repair.  Where a row's s'^2 coefficient peaks sharply between those points (a turning
    point, a cusp) the peak is found (solvers.interior_peaks) and M = points + 1: every segment
    gets one more point, the peak where there is one, else a repeat of its first point."""
    return segment_interior_rows(problem, s[:-1], s[1:], loop_joints, velocity, points)


def segment_interior_rows(problem: Problem, s0: np.ndarray, s1: np.ndarray,
                          loop_joints: np.ndarray, velocity: bool, points: int = INTERIOR_POINTS):
    """`interior_rows` of the segments [s0[k], s1[k]] (any segments, not only a grid's)."""
    theta = np.tile((np.arange(points) + 0.5) / points, (len(s0), 1))
    # where a row peaks sharply between the fixed points it is checked there too (interior_peaks)
    theta, a, b, c, h, dq, joint, _ = rows_with_peaks(problem, s0, s1, theta)
    sel = np.flatnonzero(np.isin(np.asarray(joint, dtype=int), loop_joints))
    N, M = theta.shape
    a, b, c = (np.ascontiguousarray(x[:, :, sel]) for x in (a, b, c))
    if velocity:
        lim = velocity_bound(dq[:, :, loop_joints].reshape(N * M, -1), problem.v_lo[loop_joints],
                             problem.v_hi[loop_joints]).min(axis=1)
        vb = np.ascontiguousarray((lim**2).reshape(N, M) * (1 + 1e-12))
    else:
        vb = np.full((N, M), np.inf)
    return (np.ascontiguousarray(theta), a, b, c,
            np.ascontiguousarray(h[sel], dtype=float), vb)


def no_interior(N: int):
    """The node-only check: empty interior arrays (the sweep skips them)."""
    z = np.zeros((N, 0, 0))
    return np.zeros((N, 0)), z, z, z, np.zeros(0), np.zeros((N, 0))
