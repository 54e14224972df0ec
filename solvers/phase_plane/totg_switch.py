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
from solvers.phase_plane.totg_scan import condition, derivatives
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


class SlopeCondition:
    """x_mvc, g = x_mvc' - 2 s''_min, whether the VLC is the binding curve, and which curve binds
    (an index: a joint's VLC, a pair's ALC or a joint's q'' bound), at points s: computed by
    `totg_scan.condition` from the path's exact derivatives up to the third, read off its own
    pieces (compiled), or for a path without them from its own evaluation."""

    def __init__(self, problem: Problem):
        self.problem = problem
        pieces = problem.path.pieces() if problem.path.space == "joint" else None
        self.pieces = None if pieces is None else (np.ascontiguousarray(pieces.x, float), *(
            np.ascontiguousarray(pieces.derivative(k).c, float) for k in (1, 2, 3)))
        acc = problem.a_hi is not None
        nj = problem.robot.n_joints
        # writable copies (as totg's loop takes them): one kernel signature for every problem
        self.limits = (np.array(problem.a_lo if acc else np.full(nj, -np.inf), float),
                       np.array(problem.a_hi if acc else np.full(nj, np.inf), float),
                       np.array(problem.v_lo, float), np.array(problem.v_hi, float), acc)

    def __call__(self, s):
        s = np.ascontiguousarray(np.atleast_1d(np.asarray(s, float)))
        if self.pieces is not None:
            dq, ddq, d3 = derivatives(*self.pieces, s)
        else:
            dq, ddq, d3 = (np.ascontiguousarray(a, float) for a in _derivatives(self.problem, s))
        return condition(dq, ddq, d3, *self.limits)


def scan_points(n: int, sing0: bool, sing1: bool, eps: float) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n + 1)
    near = np.geomspace(eps, 1.0 / n, 20 * max(1, int(np.log10(1.0 / (n * eps)))))
    if sing0:
        s = np.concatenate([s, near])
    if sing1:
        s = np.concatenate([s, 1.0 - near])
    return np.unique(s)


def with_kinks(cond: SlopeCondition, s: np.ndarray, rounds: int = 3) -> np.ndarray:
    """The scan with the MVC's kinks added: where the binding curve changes between two scan
    points, g can change sign and back within the interval (a short stretch of the ALC between
    the VLC and a kink of the ALC), so each change is bisected to its point and scan points are
    put just either side of it."""
    for _ in range(rounds):
        which = cond(s)[3]
        i = np.flatnonzero(which[:-1] != which[1:])
        if not len(i):
            break
        a, b, wa = s[i], s[i + 1], which[i]
        for _ in range(KINK_BISECT):
            m = 0.5 * (a + b)
            same = cond(m)[3] == wa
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
    cond = SlopeCondition(problem)
    s = with_kinks(cond, s)
    g = cond(s)[1]
    i = np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))  # nan compares False: no bracket there
    a, b = s[i], s[i + 1]
    for _ in range(BISECT):
        if not len(a):
            break
        m = 0.5 * (a + b)
        gm = cond(m)[1]
        left = gm < 0  # nan (a point off both curves) counts as the + side
        a, b = np.where(left, m, a), np.where(left, b, m)
    x, _, vel, _ = cond(b) if len(b) else (b, b, b.astype(bool), b)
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
