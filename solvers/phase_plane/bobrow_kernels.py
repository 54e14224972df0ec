"""bobrow's machine code (numba): one extreme-s'' curve, step by step, on the grid.

A step of constant s'' = u across segment k joins x at one node to x +- 2 ds u at the other; it
must keep every row |a u + b x + c| <= h at both nodes (the arrival node's rows in the departure
x: u-coefficient a' +- 2 ds b', precomputed by the caller), 0 <= x and the velocity-limit curve
at the arrival node.  A forward curve takes the largest such u, a backward curve the smallest.

A step is a bound only while it is monotone: a higher departure x must not land lower.  With
d x_next / d x = 1 + 2 ds du/dx (du/dx of the binding row, -b/a) that fails where a row's a is
small beside 2 ds b -- near a joint's turning point or a path end where q' = 0, where extreme
integration is stiff (Pham 2014).  A curve from a switching point on the MVC is an upper bound
on every profile only while its steps are monotone, so it ends at the first one that is not; the
curves from the path's two ends and across a singularity start from given states and go on.
"""

from __future__ import annotations

import numba
import numpy as np

TINY_A = 1e-300  # |a| below this: the row does not involve u (integration.TINY_A)
TOL = 1e-9  # relative slack of an interval or a touch of the MVC (bobrow.TOL)


@numba.njit(cache=True)
def _rows(a, b, c, h, x, lo, hi, dlo, dhi):
    """Tighten [lo, hi] by the rows |a u + b x + c| <= h at x; with the binding row's du/dx.
    An empty row without u (a = 0 and |b x + c| > h) returns lo = inf, hi = -inf."""
    for i in range(a.shape[0]):
        rest = b[i] * x + c[i]
        if abs(a[i]) > TINY_A:
            e1, e2 = (-h[i] - rest) / a[i], (h[i] - rest) / a[i]
            low, high = min(e1, e2), max(e1, e2)
            slope = -b[i] / a[i]
            if low > lo:
                lo, dlo = low, slope
            if high < hi:
                hi, dhi = high, slope
        elif abs(rest) > h[i] * (1 + 1e-12) + 1e-300:
            return np.inf, -np.inf, 0.0, 0.0
    return lo, hi, dlo, dhi


@numba.njit(cache=True)
def step(k, x, forward, a, b, c, aL, bL, cL, h, xv, xvL, two, fwd_a, bwd_a):
    """The u interval of the step across segment k from x (at node k forward, k + 1 backward):
    (lo, hi, the departure rows' own extreme u, d(x_next)/dx of the extreme step, the extreme u
    of the rows alone, without the arrival node's velocity-limit curve)."""
    if forward:
        lo, hi, dlo, dhi = _rows(a[k], b[k], c[k], h, x, -np.inf, np.inf, 0.0, 0.0)
        free = hi
        lo, hi, dlo, dhi = _rows(fwd_a[k], bL[k + 1], cL[k + 1], h, x, lo, hi, dlo, dhi)
        if -x / two > lo:
            lo = -x / two
        rows = hi
        if (xvL[k + 1] - x) / two < hi:
            hi, dhi = (xvL[k + 1] - x) / two, -1.0 / two
        return lo, hi, free, 1.0 + two * dhi, rows
    lo, hi, dlo, dhi = _rows(aL[k + 1], bL[k + 1], cL[k + 1], h, x, -np.inf, np.inf, 0.0, 0.0)
    free = lo
    lo, hi, dlo, dhi = _rows(bwd_a[k], b[k], c[k], h, x, lo, hi, dlo, dhi)
    rows = lo
    if (x - xv[k]) / two > lo:
        lo, dlo = (x - xv[k]) / two, 1.0 / two
    if x / two < hi:
        hi = x / two
    return lo, hi, free, 1.0 - two * dlo, rows


@numba.njit(cache=True)
def curve(k0, x0, forward, a, b, c, aL, bL, cL, h, xv, xvL, ds, fwd_a, bwd_a, mvc, stiff_stop,
          budget, node, val, ext, seen):
    """One extreme-s'' curve from (k0, x0) into node, val, until no step is left or the path
    ends; returns (count, budget left).  A step whose extreme s'' would land above the MVC
    lands on it instead, with the s'' that does (the curve rides the MVC), where that s'' is
    admissible; where none is (the MVC cannot be followed), the curve ends with its extreme
    step, which crosses the MVC inside the segment.  stiff_stop: a curve from a switching point
    on the MVC ends if its first step is not monotone (see the module's docstring).  ext: where a
    step from under the MVC was cut onto it, where its extreme step would have landed (the kink
    inside the segment, for the time), else nan.  seen: per node the lowest value of the curves
    of this direction so far, updated here; a curve that reaches one of them stays above it from
    there on (steps are monotone), so it ends there: each stretch is integrated once."""
    N = mvc.shape[0] - 1
    n, k, x = 1, k0, x0
    node[0], val[0], ext[0] = k0, x0, np.nan
    while (k < N) if forward else (k > 0):
        budget -= 1
        seg = k if forward else k - 1
        nxt = seg + 1 if forward else seg
        two = 2.0 * ds[seg]
        lo, hi, free, dx, rows = step(seg, x, forward, a, b, c, aL, bL, cL, h, xv, xvL, two, fwd_a, bwd_a)
        slack = TOL * max(1.0, max(abs(lo), abs(hi)))
        if lo > hi + slack:  # no step at all: out through the node MVC inside the segment
            out = max(x + two * free if forward else x - two * free, 0.0)
            if np.isfinite(out) and out >= mvc[nxt] * (1 - TOL):
                node[n], val[n], ext[n] = nxt, out, np.nan
                n += 1
            break
        if stiff_stop and dx < 0.0 and n == 1:
            break  # not monotone: a higher start lands lower, so what follows bounds nothing
        far = max(x + two * hi if forward else x - two * lo, 0.0)  # the extreme step
        near = max(x + two * lo if forward else x - two * hi, 0.0)  # the other end of the interval
        cap = mvc[nxt]
        if not np.isfinite(far) and not np.isfinite(cap):
            break
        if far > cap * (1 + TOL):
            if near > cap * (1 + TOL):  # the MVC cannot be followed: the curve leaves through it
                node[n], val[n], ext[n] = nxt, far, np.nan
                n += 1
                break
            far = cap  # rides the MVC
        # a step from under the MVC onto it (cut, or on the velocity-limit curve): the kink
        ext[n] = np.nan
        if far >= cap * (1 - TOL) and x < mvc[k] * (1 - TOL):
            kink = x + two * rows if forward else x - two * rows
            if np.isfinite(kink) and kink > far:
                ext[n] = kink
        node[n], val[n] = nxt, far
        n += 1
        if far >= seen[nxt] * (1 - 10 * TOL):
            break  # on or above an earlier curve of this direction: nothing new from here
        seen[nxt] = far
        k, x = nxt, far
    return n, budget


def warm_up() -> None:
    """Load (or compile) the kernel now, on a 3-node toy with the argument types of the real
    calls (the forkserver's compile-ahead: bench.sweep.compiled)."""
    r = np.ones((3, 1))
    z = np.zeros((3, 1))
    h, xv, ds = np.ones(1), np.full(3, 1.0), np.full(2, 0.5)
    out_i, out_x = np.zeros(8, np.int64), np.zeros(8)
    for fwd in (True, False):
        curve(0 if fwd else 2, 0.0, fwd, r, z, z, r, z, z, h, xv, xv, ds, r[:2], r[:2], xv, fwd,
              100, out_i, out_x, out_x.copy(), np.full(3, np.inf))
