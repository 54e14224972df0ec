"""The phase plane shared by the numerical-integration planners (totg, bobrow).

The state is (s, x) with x = s'^2 and u = s''; along a curve of constant u, x is linear in s
(dx/ds = 2u).  Every limit is a centred row |a u + b x + c| <= h (`Problem.limit_rows`) plus the
velocity-limit curve x <= xv(s).  At one point of the path:

- `u_bounds`: the interval of u that keeps every row at a given x (empty: lo > hi);
- `max_x`: the maximum-velocity curve (MVC), the largest x for which that interval is not empty,
  capped by xv -- the top of a 2-D linear programme solved exactly by pairing every lower bound
  of u with every upper bound (rows of a joint are few, so the pairs are too);
- `segment_time`: the exact time of a piecewise-linear x(s) whose pieces are lines on one
  segment (the lower envelope of a few straight curves, their kinks inside the segment found
  exactly), so a profile's integrated time is not limited by where its grid nodes fall.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.problem import LimitRows, Problem

TINY_A = 1e-300  # |a| below this: the row does not involve u (a dynamic singularity, a = 0)


def rows_of(problem: Problem, dyn: PathDynamics) -> tuple[np.ndarray, ...]:
    """a, b, c (N, r), h (r,) and the velocity-limit curve xv (N,) (x = s'^2) at dyn's samples."""
    rows: LimitRows = problem.limit_rows(dyn)
    xv = problem.speed_limit(dyn) ** 2
    return rows.a, rows.b, rows.c, rows.h, xv


def point_rows(problem: Problem, s) -> tuple[np.ndarray, ...]:
    """`rows_of` at arbitrary path parameters s (exact path dynamics, no interpolation)."""
    return rows_of(problem, problem.dynamics(np.atleast_1d(np.asarray(s, float))))


def u_bounds(a, b, c, h, x) -> tuple[np.ndarray, np.ndarray]:
    """Per point (rows along the last axis), the u interval [lo, hi] with |a u + b x + c| <= h;
    lo > hi where no u does (a row without u, a = 0, whose b x + c is beyond h)."""
    a, b, c = np.atleast_2d(a), np.atleast_2d(b), np.atleast_2d(c)
    x = np.asarray(x, float).reshape(-1, 1)
    rest = b * x + c
    live = np.abs(a) > TINY_A
    with np.errstate(divide="ignore", invalid="ignore"):
        e1 = np.where(live, (-h - rest) / np.where(live, a, 1.0), -np.inf)
        e2 = np.where(live, (h - rest) / np.where(live, a, 1.0), np.inf)
    lo, hi = np.minimum(e1, e2), np.maximum(e1, e2)
    dead_bad = ~live & (np.abs(rest) > h * (1 + 1e-12) + 1e-300)
    lo = np.where(dead_bad, np.inf, lo)
    hi = np.where(dead_bad, -np.inf, hi)
    return lo.max(axis=1, initial=-np.inf), hi.min(axis=1, initial=np.inf)


def x_interval(a, b, c, h, xv) -> tuple[np.ndarray, np.ndarray]:
    """Per point, the x interval [x_lo, x_hi] in which some u keeps every row (x_hi: the MVC);
    x_lo > x_hi where none does."""
    a, b, c = np.atleast_2d(a), np.atleast_2d(b), np.atleast_2d(c)
    N = a.shape[0]
    xv = np.broadcast_to(np.asarray(xv, float), (N,))
    live = np.abs(a) > TINY_A
    sa = np.where(live, a, 1.0)
    slope = np.where(live, -b / sa, 0.0)  # both bounds of a row: p + slope x
    p1, p2 = (-h - c) / sa, (h - c) / sa
    p_lo = np.where(live, np.minimum(p1, p2), -np.inf)  # lower bound of u: p_lo + slope x
    p_hi = np.where(live, np.maximum(p1, p2), np.inf)
    # every lower bound i below every upper bound j: (slope_i - slope_j) x <= p_hi_j - p_lo_i
    ds = slope[:, :, None] - slope[:, None, :]
    rhs = p_hi[:, None, :] - p_lo[:, :, None]
    pair = live[:, :, None] & live[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = rhs / ds
    big = 1e-12 * (np.abs(slope[:, :, None]) + np.abs(slope[:, None, :]))
    up = pair & (ds > big)
    down = pair & (ds < -big)
    flat_bad = pair & ~up & ~down & (rhs < 0)
    x_hi = np.minimum(xv, np.where(up, ratio, np.inf).min(axis=(1, 2), initial=np.inf))
    x_lo = np.maximum(0.0, np.where(down, ratio, -np.inf).max(axis=(1, 2), initial=-np.inf))
    x_lo = np.where(flat_bad.any(axis=(1, 2)), np.inf, x_lo)
    # rows without u (a = 0): |b x + c| <= h bounds x directly
    dead = ~live
    sb = np.where(dead & (b != 0), b, 1.0)
    q1, q2 = (-h - c) / sb, (h - c) / sb
    xb_hi = np.where(dead & (b > 0), q2, np.where(dead & (b < 0), q1, np.inf))
    xb_lo = np.where(dead & (b > 0), q1, np.where(dead & (b < 0), q2, -np.inf))
    x_hi = np.minimum(x_hi, xb_hi.min(axis=1, initial=np.inf))
    x_lo = np.maximum(x_lo, xb_lo.max(axis=1, initial=-np.inf))
    dead_bad = (dead & (b == 0) & (np.abs(c) > h)).any(axis=1)
    x_lo = np.where(dead_bad, np.inf, x_lo)
    return x_lo, x_hi


def max_x(a, b, c, h, xv) -> np.ndarray:
    """The maximum-velocity curve x_max(s) (x = s'^2); -inf where no state exists at all."""
    x_lo, x_hi = x_interval(a, b, c, h, xv)
    return np.where(x_lo <= x_hi * (1 + 1e-12) + 1e-300, x_hi, -np.inf)


def _piece_time(length: float, x0: float, x1: float) -> float:
    """Time to cover `length` of path with x linear from x0 to x1 (constant s'')."""
    den = np.sqrt(max(x0, 0.0)) + np.sqrt(max(x1, 0.0))
    return 2.0 * length / den if den > 0 else np.inf


def segment_time(ds: float, lines: list[tuple[float, float]]) -> float:
    """The exact time across one segment of length ds when x is the lower envelope of straight
    curves given by their end values (x at the segment's start, x at its end)."""
    if len(lines) == 1:
        return _piece_time(ds, *lines[0])
    cuts = {0.0, 1.0}
    for i, (a0, a1) in enumerate(lines):
        for b0, b1 in lines[i + 1:]:
            den = (a0 - b0) - (a1 - b1)
            if den != 0:
                t = (a0 - b0) / den
                if 0 < t < 1:
                    cuts.add(t)
    cuts = sorted(cuts)
    total = 0.0
    for t0, t1 in zip(cuts[:-1], cuts[1:], strict=True):
        x0 = min(l0 + (l1 - l0) * t0 for l0, l1 in lines)
        x1 = min(l0 + (l1 - l0) * t1 for l0, l1 in lines)
        total += _piece_time(ds * (t1 - t0), x0, x1)
    return total


def profile_time(s: np.ndarray, x: np.ndarray) -> float:
    """Time of a profile whose x is linear between its points (the steps of an integration)."""
    ds = np.diff(s)
    den = np.sqrt(np.maximum(x[:-1], 0)) + np.sqrt(np.maximum(x[1:], 0))
    with np.errstate(divide="ignore"):
        return float(np.sum(np.where(ds > 0, 2 * ds / den, 0.0)))
