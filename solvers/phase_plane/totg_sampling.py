"""totg's output read as the referee reads a profile: constant s'' between two samples.

The trajectory's samples are its own time steps (or the grid, `samples=grid`).  Where a chord
between two samples holds a junction of two curves (a limit curve met inside a step, a backward
curve meeting the trajectory), or lies next to an end where every q' vanishes (s'' unbounded
there), its constant s'' breaks a row at one of its two samples.  There the samples are lowered,
never raised, to the largest that keep the acceleration rows at both samples of each chord
(passes in both directions until none changes); every other sample is the trajectory's own.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def lower_to_segment_law(s, dq, ddq, alo, ahi, x):
    """One pass along the samples x at nodes s (either direction): each x_i is lowered to the
    largest value that keeps the acceleration rows at both nodes of the segment from the previous
    sample with the segment's constant s'' u = (x_i - x_{i-1}) / (2 (s_i - s_{i-1})) (every row
    is linear in x_i).  Returns how many samples were lowered."""
    changed = 0
    n = dq.shape[1]
    for i in range(1, x.shape[0]):
        w = 1.0 / (2 * (s[i] - s[i - 1]))
        top = x[i]
        for j in range(n):
            for node in range(2):
                if node == 0:  # the row at node i: (q'_i w + q''_i) x_i - q'_i w x_{i-1}
                    c, r = dq[i, j] * w + ddq[i, j], -dq[i, j] * w * x[i - 1]
                else:  # at node i - 1: q'_{i-1} w x_i + (q''_{i-1} - q'_{i-1} w) x_{i-1}
                    c = dq[i - 1, j] * w
                    r = (ddq[i - 1, j] - dq[i - 1, j] * w) * x[i - 1]
                if c > 0:
                    top = min(top, (ahi[j] - r) / c)
                elif c < 0:
                    top = min(top, (alo[j] - r) / c)
        if top < x[i]:
            x[i] = max(top, 0.0)
            changed += 1
    return changed


def node_profile(problem, s, dq, ddq, x: np.ndarray) -> tuple[np.ndarray, int]:
    """The samples x at s (q', q'' there) lowered as the module says; and how many were."""
    x = np.array(x, float)
    if problem.a_hi is None:
        return x, 0
    # writable copies: read-only inputs (a cached grid) would make numba compile anew
    s, dq, ddq = np.array(s, float), np.array(dq, float), np.array(ddq, float)
    lo, hi = np.array(problem.a_lo, float), np.array(problem.a_hi, float)
    low = np.zeros(len(x), bool)
    for _ in range(20):
        before = x.copy()
        lower_to_segment_law(s, dq, ddq, lo, hi, x)
        r = x[::-1].copy()
        lower_to_segment_law(s[::-1].copy(), dq[::-1].copy(), ddq[::-1].copy(), lo, hi, r)
        x = r[::-1].copy()
        low |= x < before
        if np.array_equal(x, before):
            break
    return x, int(low.sum())
