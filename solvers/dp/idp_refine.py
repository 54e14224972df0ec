"""idp's last stage: it chooses its final grid by splitting the segments where the grid still costs.

At kappa = 1 the error of a constant-s'' profile is not spread evenly: on the measured paths 50-97 %
of the time lost at N = 400 against N = 1600 sits in under 10 % of the segments (the starts from
and stops at rest, the switches between limits).  A segment's share of that loss is estimated from
the two last grids the solve has seen: the coarser profile's time over each segment of the finer
grid (exact: s'^2 is linear in s on a segment, and the finer grid's nodes include the coarser's)
minus the finer profile's.  The segments that carry `SPLIT_SHARE` of the estimated loss, and their
neighbours (the switch moves when the grid changes), are halved; the new nodes' dynamics and the
new segments' interior points are evaluated, the rest is reused.  A round ends after band passes
on the new grid, as on the schedule's grids; the stage ends when a round changes the cost by less
than `refine_tol` (relative), or after `refine` rounds.
"""

from __future__ import annotations

import time

import numpy as np

from robots.base import PathDynamics
from solvers.dp.core import bellman
from solvers.dp.interior import segment_interior_rows

SPLIT_SHARE = 0.7  # the segments halved in a round carry this share of the estimated loss
ROUND_PASSES = 2  # band passes per refined grid, fewer once one changes the cost by < tol


def segment_times(s: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """Time of each segment under constant s'' (the trapezoid in s', exact for it)."""
    with np.errstate(divide="ignore"):
        return 2.0 * np.diff(s) / (sd[:-1] + sd[1:])


def loss_estimate(s: np.ndarray, sd: np.ndarray, s_coarse: np.ndarray, sd_coarse: np.ndarray):
    """Per segment of the grid s: the coarser profile's time there minus sd's (s contains every
    node of s_coarse, so each segment lies inside one coarse segment, where s'^2 is linear)."""
    sd_c = np.sqrt(np.interp(s, s_coarse, sd_coarse**2))
    return np.nan_to_num(segment_times(s, sd_c) - segment_times(s, sd), posinf=0.0, neginf=0.0)


def segments_to_split(loss: np.ndarray, share: float = SPLIT_SHARE) -> np.ndarray:
    """Indices of the fewest segments whose |loss| adds up to `share` of the total, with their
    neighbours; empty when nothing is lost."""
    w = np.abs(loss)
    total = w.sum()
    if not total > 0:
        return np.zeros(0, dtype=int)
    order = np.argsort(-w, kind="stable")
    n = int(np.searchsorted(np.cumsum(w[order]), share * total)) + 1
    pick = order[:n]
    pick = np.concatenate([pick - 1, pick, pick + 1])
    return np.unique(pick[(pick >= 0) & (pick < len(w))])


def split(problem, dyn: PathDynamics, segs: np.ndarray):
    """The grid with segments `segs` halved: its dynamics (the old nodes' reused, left limits kept)
    and the new halves as (starts, ends)."""
    s = dyn.s
    mid = 0.5 * (s[segs] + s[segs + 1])
    new = problem.dynamics(mid)  # a midpoint is never a breakpoint: its left limit is itself
    order = np.argsort(np.concatenate([s, mid]), kind="stable")

    def merge(a: PathDynamics, b: PathDynamics) -> PathDynamics:
        f = {k: np.concatenate([getattr(a, k), getattr(b, k)])[order]
             for k in ("s", "q", "dq", "ddq", "m", "c", "g")}
        return PathDynamics(**f)

    d = merge(dyn, new)
    if dyn.left is not None:
        d = PathDynamics(**{**d.__dict__, "left": merge(dyn.left, new)})
    halves = np.concatenate([s[segs], mid]), np.concatenate([mid, s[segs + 1]])
    return d, halves


def _same_width(inside, M: int = 0):
    """Interior arrays with at least M points per segment, padded with repeats of the first point
    (one grid's may have a peak point more than another's: core.segment_interior_rows)."""
    pad = M - inside[0].shape[1]
    if pad <= 0:
        return inside

    def widen(x):
        return np.concatenate([x, np.repeat(x[:, :1], pad, axis=1)], axis=1)
    return (*(widen(x) for x in inside[:4]), inside[4], widen(inside[5]))


def refined_inside(problem, joints, inside, *, dyn_new: PathDynamics, s_old: np.ndarray,
                   segs: np.ndarray, halves):
    """Interior rows of the split grid: the new halves evaluated, every other segment's reused."""
    fresh = segment_interior_rows(problem, *halves, joints, True)
    M = max(inside[0].shape[1], fresh[0].shape[1])
    inside, fresh = _same_width(inside, M), _same_width(fresh, M)
    keep = np.setdiff1d(np.arange(len(s_old) - 1), segs)
    starts = np.concatenate([s_old[keep], halves[0]])
    order = np.argsort(starts, kind="stable")
    theta, h = inside[0], inside[4]
    parts = [np.concatenate([x[keep], y])[order] for x, y in
             ((theta, fresh[0]), (inside[1], fresh[1]), (inside[2], fresh[2]), (inside[3], fresh[3]))]
    vb = np.concatenate([inside[5][keep], fresh[5]])[order]
    assert np.array_equal(starts[order], dyn_new.s[:-1])
    return tuple(np.ascontiguousarray(x) for x in (*parts, h, vb))


def band_pass(problem, d, *, inside, top, vlc, guide, width, nv, joints, stats):
    """One DP over the band [guide - width, guide + width] within [0, top] at each node of d, the
    guide and the top added as levels: (cost, sd, lo, hi)."""
    lo, hi = np.maximum(guide - width, 0.0), np.minimum(guide + width, top)
    levels = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, nv)[None, :]
    levels = np.sort(np.column_stack([levels, guide, top]), axis=1)
    cost, sd = bellman(problem, d, levels=levels, valid=levels <= vlc, loop_joints=joints,
                       check="interior", inside=inside, stats=stats)
    return cost, sd, lo, hi


def refine(problem, reach, state, *, nv, shrink, tol, rounds, refine_tol, width0, history, clock):
    """Up to `rounds` rounds of splitting and band passes, from state = (dyn, inside, sd, cost,
    s_coarse, sd_coarse, cost_coarse): the finest grid's solution and the last coarser one.
    `reach(d, inside)` gives the band's top; `width0` (fraction of top per segment count) the first
    half-width on a new grid.  Returns the best (cost, s, sd) seen, the state's included."""
    dyn, inside, sd, cost, s_c, sd_c, cost_c = state
    joints = np.arange(problem.robot.n_joints)
    best = (cost, dyn.s, sd)
    for _ in range(rounds):
        if abs(cost_c - cost) <= refine_tol * cost:
            break  # the last grid change moved the cost too little to be worth another
        t0 = time.perf_counter()
        segs = segments_to_split(loss_estimate(dyn.s, sd, s_c, sd_c))
        if len(segs) == 0:
            break
        d, halves = split(problem, dyn, segs)
        ins = refined_inside(problem, joints, inside, dyn_new=d, s_old=dyn.s, segs=segs,
                             halves=halves)
        t1 = time.perf_counter()
        # the band's top again: the split grid reaches higher than the old top, where the
        # optimum rides it (reusing the old top keeps the cost where it was, measured on spring)
        top = reach(d, ins)
        vlc = problem.speed_limit(d) * (1 + 1e-12)
        clock["interior"] += t1 - t0
        clock["band"] += time.perf_counter() - t1
        n = len(d.s) - 1
        g = np.minimum(np.sqrt(np.interp(d.s, dyn.s, sd**2)), top)  # the same motion
        w = np.minimum(width0 / n * top, 0.5 * top)
        prev, out = np.inf, None
        for _p in range(ROUND_PASSES):
            t0 = time.perf_counter()
            stats = {}
            c, x, lo, hi = band_pass(problem, d, inside=ins, top=top, vlc=vlc[:, None], guide=g,
                                       width=w, nv=nv, joints=joints, stats=stats)
            clock["sweep"] += time.perf_counter() - t0
            history.append({"grid": n, "cost": c, "transitions": stats["transitions"],
                            "refined": True})
            if x is None:
                w = np.minimum(w / shrink, 0.5 * top)  # too narrow around the guide: widen it
                continue
            out = (c, x)
            edge = ((x <= lo) & (lo > 0)) | ((x >= hi) & (hi < top))
            w = np.minimum(np.where(edge, w / shrink, w * shrink), 0.5 * top)
            g = x
            settled = abs(prev - c) <= tol * c
            prev = c
            if settled:
                break
        if out is None:
            break  # no profile in the band on the split grid: keep what we have
        s_c, sd_c, cost_c = dyn.s, sd, cost
        dyn, inside, (cost, sd) = d, ins, out
        if cost < best[0]:
            best = (cost, dyn.s, sd)
    return best
