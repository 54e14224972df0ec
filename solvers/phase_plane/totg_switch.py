"""totg's switching points, located by root-finding on the exact limit curves.

On the maximum-velocity curve x_mvc(s) = min(ALC, VLC) (x = s'^2) a trajectory can start a
backward curve where the curve's slope rises through 2 s''_min: there, going back with the
smallest s'' stays under the curve, and going on is possible (on the ALC s''_min = s''_max: the
tangent and non-differentiable points of Kunz & Stilman; on the VLC: where it can be followed
again).  g(s) = x_mvc'(s) - 2 s''_min(s, x_mvc(s)) is computed in closed form at any s from the
path's exact q', q'' and q''' (the ALC as the meeting point N / D of a lower and an upper bound
of s'', its slope (N' D - N D') / D^2; the VLC as (v / q')^2); its sign changes from - to + are
bracketed on a scan (`SEARCH` points per output segment, plus points spaced geometrically toward
an end where every q' vanishes, where the curves change on the scale of the distance to the end)
and each is then bisected to rounding.  The jumps of the ALC at the path's breakpoints are
switching points of their own (`discontinuity`).
"""

from __future__ import annotations

import numpy as np

from solvers.phase_plane.integration import max_x, point_rows
from solvers.phase_plane.totg_rows import CANCEL
from solvers.problem import Problem

FD_STEP = 1e-6  # q''' by a central difference of q'' where the path gives no third derivative
BISECT = 60
KINK_BISECT = 40  # a kink to 1e-12 of its scan interval: scan points go 1e-12 either side


def _derivatives(problem: Problem, s: np.ndarray):
    d = problem.dynamics(s)
    third = problem.path.third(s) if problem.path.space == "joint" else None
    if third is None:
        lo, hi = np.clip(s - FD_STEP, 0, 1), np.clip(s + FD_STEP, 0, 1)
        third = (problem.dynamics(hi).ddq - problem.dynamics(lo).ddq) / (hi - lo)[:, None]
    return d.dq, d.ddq, np.asarray(third, float)


def mvc_slope_condition(problem: Problem, s):
    """x_mvc, g = x_mvc' - 2 s''_min, whether the VLC is the binding curve, and which curve
    binds (an index: a joint's VLC, a pair's ALC or a joint's q'' bound), at points s."""
    s = np.atleast_1d(np.asarray(s, float))
    dq, ddq, d3 = _derivatives(problem, s)
    N_, n = dq.shape
    live = np.abs(dq) > 1e-300
    sdq = np.where(live, dq, 1.0)
    # the VLC per joint, and its slope -2 x q'' / q'
    vb = np.where(dq > 0, problem.v_hi, problem.v_lo)
    xv = np.where(live, (vb / sdq) ** 2, np.inf)
    sv = np.where(live, -2 * xv * ddq / sdq, 0.0)
    cands, slopes = [xv], [sv]
    if problem.a_hi is not None:
        alo, ahi = problem.a_lo, problem.a_hi
        a_i = np.where(dq > 0, alo, ahi)[:, :, None]  # lower bounds of s'', joint i
        A_j = np.where(dq > 0, ahi, alo)[:, None, :]  # upper bounds of s'', joint j
        qi, qj = dq[:, :, None], dq[:, None, :]
        sg = np.where(qi * qj > 0, 1.0, -1.0)
        D = sg * (ddq[:, None, :] * qi - ddq[:, :, None] * qj)
        N = sg * (A_j * qi - a_i * qj)
        Dp = sg * (d3[:, None, :] * qi - d3[:, :, None] * qj)
        Np = sg * (A_j * ddq[:, :, None] - a_i * ddq[:, None, :])
        scale = np.abs(ddq[:, None, :] * qi) + np.abs(ddq[:, :, None] * qj)
        pair = live[:, :, None] & live[:, None, :] & (D > CANCEL * scale)  # else parallel
        with np.errstate(divide="ignore", invalid="ignore"):
            xa = np.where(pair, N / D, np.inf).reshape(N_, n * n)
            sa = np.where(pair, (Np * D - N * Dp) / D**2, 0.0).reshape(N_, n * n)
            bdead = np.where(ddq > 0, ahi, alo)  # a joint at rest in q': q'' x alone
            xd = np.where(~live & (ddq != 0), bdead / np.where(ddq != 0, ddq, 1.0), np.inf)
            sd = np.where(~live & (ddq != 0), -xd * d3 / np.where(ddq != 0, ddq, 1.0), 0.0)
        cands += [xa, xd]
        slopes += [sa, sd]
    cand, slope = np.hstack(cands), np.hstack(slopes)
    j = np.argmin(cand, axis=1)
    rows = np.arange(N_)
    x, xs = cand[rows, j], slope[rows, j]
    vel = j < n
    lo = np.full(N_, -np.inf)
    if problem.a_hi is not None:
        r = ddq * x[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(dq > 0, (problem.a_lo - r) / sdq, (problem.a_hi - r) / sdq)
        lo = np.where(live, e, -np.inf).max(axis=1)
    with np.errstate(invalid="ignore"):
        g = xs - 2 * lo
    g = np.where(np.isfinite(x) & (x > 0) & np.isfinite(g), g, np.nan)
    return x, g, vel, j


def scan_points(n: int, sing0: bool, sing1: bool, eps: float) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n + 1)
    near = np.geomspace(eps, 1.0 / n, 20 * max(1, int(np.log10(1.0 / (n * eps)))))
    if sing0:
        s = np.concatenate([s, near])
    if sing1:
        s = np.concatenate([s, 1.0 - near])
    return np.unique(s)


def with_kinks(problem: Problem, s: np.ndarray, rounds: int = 3) -> np.ndarray:
    """The scan with the MVC's kinks added: where the binding curve changes between two scan
    points, g can change sign and back within the interval (a short stretch of the ALC between
    the VLC and a kink of the ALC), so each change is bisected to its point and scan points are
    put just either side of it."""
    for _ in range(rounds):
        which = mvc_slope_condition(problem, s)[3]
        i = np.flatnonzero(which[:-1] != which[1:])
        if not len(i):
            break
        a, b, wa = s[i], s[i + 1], which[i]
        for _ in range(KINK_BISECT):
            m = 0.5 * (a + b)
            same = mvc_slope_condition(problem, m)[3] == wa
            a, b = np.where(same, m, a), np.where(same, b, m)
        gap = 1e-12 * np.maximum(1.0, b - a)
        new = np.concatenate([a - gap, b + gap, a, b])
        new = new[(new > s[0]) & (new < s[-1])]
        before = len(s)
        s = np.unique(np.concatenate([s, new]))
        if len(s) == before:
            break
    return s


def switching_points(problem: Problem, n: int, sing0: bool, sing1: bool, eps: float):
    """(s, x, is_velocity, kind) arrays of every switching point in order of s."""
    s = scan_points(n, sing0, sing1, eps)
    s = s[(s >= (eps if sing0 else 0.0)) & (s <= (1 - eps if sing1 else 1.0))]
    s = with_kinks(problem, s)
    g = mvc_slope_condition(problem, s)[1]
    i = np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))  # nan compares False: no bracket there
    a, b = s[i], s[i + 1]
    for _ in range(BISECT):
        if not len(a):
            break
        m = 0.5 * (a + b)
        gm = mvc_slope_condition(problem, m)[1]
        left = gm < 0  # nan (a point off both curves) counts as the + side
        a, b = np.where(left, m, a), np.where(left, b, m)
    x, _, vel, _ = mvc_slope_condition(problem, b) if len(b) else (b, b, b.astype(bool), b)
    out = [(float(p), float(q), bool(v), "velocity" if v else "acceleration")
           for p, q, v in zip(b, x, vel, strict=True) if np.isfinite(q) and q > 0]
    for sb in problem.path.breakpoints:  # the ALC jumps where q'' does: take its lower side
        left, right = point_rows(problem, [sb - 1e-9]), point_rows(problem, [sb + 1e-9])
        xb = min(max_x(*left[:4], np.inf)[0], max_x(*right[:4], np.inf)[0])
        if xb < min(left[4][0], right[4][0]):
            out.append((float(sb), float(xb), False, "discontinuity"))
    out.sort()
    return (np.array([o[0] for o in out], float), np.array([o[1] for o in out], float),
            np.array([o[2] for o in out], bool), [o[3] for o in out])
