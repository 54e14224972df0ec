"""bobrow: time-optimal path parameterisation by numerical integration in the phase plane
(Bobrow, Dubowsky & Gibson 1985; Shin & McKay 1985), with Pham's (2014) treatment of dynamic
singularities.

It works on the rows every solver gets, |a s'' + b s'^2 + c| <= h at the grid nodes, and the
velocity-limit curve; x = s'^2 is linear in s on each segment (constant s'', the segment law the
referee judges).  The method, in the phase plane (s, x):

1. The maximum-velocity curve (MVC) at every node (`integration.max_x`), cut to what one step
   of the segment law allows (`bobrow_plane.step_mvc`): the largest x at a node from which a
   step to each neighbour lands under the neighbour's MVC.  A node MVC that changes faster
   between two nodes than a step can follow (where the binding pair of rows changes) would
   otherwise be a value no profile has.
2. Integration (compiled, `bobrow_kernels.curve`): a forward curve takes on each segment the
   largest s'' that keeps every row at both of its ends, a backward curve the smallest; where
   that would land above the MVC the curve rides it with the s'' that lands on it, if that s''
   is admissible, and ends where none is (its last step crosses the MVC inside the segment).
3. Switching points on the MVC, from which the optimal profile leaves and rejoins it: the nodes
   where one backward and one forward step along the MVC stay under it (tangent points, the
   kinks of a non-differentiable MVC, its jumps at path breakpoints, the points where the
   velocity-limit curve can be followed again), skipped where the curves so far already pass
   under the MVC (the optimum touches it only at its switching points); and the segments where
   a row's a changes sign (a dynamic singularity: there s'' drops out of the row and the MVC
   pinches; after Pham 2014, the profile crosses such a segment with the row's own s'' and the
   curves start at its two nodes instead of integrating into the point).  A switching point's
   curve ends if its first step is not monotone (a higher start landing lower: a row with a
   small beside 2 ds b, near q' = 0), since it would bound nothing, unless a turning point of a
   row is next to it.
4. The profile is the lower envelope of the MVC and every curve: the forward curve from the start,
   the backward curve from the end, a backward and a forward curve from each switching point.
   Each is an upper bound on every feasible profile (a curve of extreme s'' from a point on or
   below the MVC), so the envelope is the optimum once it is feasible itself; it is checked on
   every segment, and where it breaks a row, the nodes around join as switching points, each
   tried again from the MVC cut by one more round of steps (a tangent point between two nodes,
   from which neither node's curves leave); where that does not help (a switching point the
   search missed, a singularity the row's s'' cannot cross) the answer is `failed` with the s
   where it breaks -- never patched.

Its claimed cost is the integrated time of the envelope, kinks inside segments included
(`integration.segment_time`).  Time-optimal only; boundary path speeds are the curves' ends.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.phase_plane.bobrow_plane import Plane
from solvers.phase_plane.integration import segment_time
from solvers.problem import Problem, Solution

TOL = 1e-9  # relative slack of an interval or a touch of the MVC (rounding, not physics)
CHECK = 1e-3  # the envelope's worst row ratio beyond 1 that is still rounding at a curve crossing
DEPTH = 6  # times the curves from one node are started, each from a deeper cut of the MVC
REFINE = 40  # rounds of candidates added around a segment the envelope breaks
SKIP = 1e-6  # a candidate this far under the curves so far is passed by them
MAX_WORK = 60  # curve steps per node before the switching-point search is declared runaway


def _slack(lo, hi):
    return TOL * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))


def _candidates(P: Plane, problem: Problem) -> list[tuple[int, str]]:
    """Switching points on the MVC: (node, kind)."""
    N = len(P.s) - 1
    mvc = P.mvc
    inner = np.arange(1, N)
    ok = np.isfinite(mvc[inner]) & (mvc[inner] > 0)
    x = mvc[inner] * (1 - TOL)
    flo, fhi, _ = P.forward(inner, x)
    blo, bhi, _ = P.backward(inner - 1, x)
    passes = ok & (flo <= fhi + _slack(flo, fhi)) & (blo <= bhi + _slack(blo, bhi))
    # a point whose one step either way already meets the MVC again starts no curve below it
    # (a followable stretch of the MVC, e.g. the velocity-limit curve): no switching point
    two_f, two_b = 2 * P.ds[inner], 2 * P.ds[inner - 1]
    stays = (x + two_f * fhi < mvc[inner + 1] * (1 - TOL)) | (x - two_b * blo < mvc[inner - 1] * (1 - TOL))
    breaks = {int(np.argmin(np.abs(P.s - b))) for b in problem.path.breakpoints}
    at_break = np.isin(inner, sorted(breaks))
    out = []
    xv = np.minimum(P.R[4], P.L[4])
    for j in inner[(passes & stays) | (ok & at_break)]:
        ml = (mvc[j] - mvc[j - 1]) / P.ds[j - 1]
        mr = (mvc[j + 1] - mvc[j]) / P.ds[j]
        if mvc[j] >= xv[j] * (1 - 1e-7):
            kind = "velocity"
        elif j in breaks:
            kind = "discontinuity"
        elif abs(mr - ml) > 0.5 * max(abs(ml), abs(mr)) and np.sign(ml) != np.sign(mr):
            kind = "non-differentiable"
        else:
            kind = "tangent"
        out.append((int(j), kind))
    return out


def _singular(P: Plane) -> list[tuple[int, float, float, float]]:
    """Dynamic singularities (Pham 2014): segments where a row's u-coefficient a changes sign,
    so at s* inside, a = 0 and the row bounds x alone, x* = (+-h - c) / b, pinching the MVC.
    Integrating into s* with the extreme s'' fails (it diverges as a -> 0); the optimal profile
    crosses with the finite s'' that keeps the row active, from d/ds (a u + b x + c) = 0 at s*:
    u* = -(b' x* + c') / (a' + 2 b).  Each: (segment, s*, x at its start node, x at its end)."""
    a, b, c, h, _ = P.R
    aL, bL, cL, _, _ = P.L
    out = []
    for k, i in zip(*np.nonzero(P.sign_change), strict=True):
        ds = P.ds[k]
        f = a[k, i] / (a[k, i] - aL[k + 1, i])  # where a = 0, linear on the segment
        bs, cs = b[k, i] + f * (bL[k + 1, i] - b[k, i]), c[k, i] + f * (cL[k + 1, i] - c[k, i])
        if bs == 0:
            continue
        xs = [x for x in ((h[i] - cs) / bs, (-h[i] - cs) / bs) if x > 0]
        if not xs:
            continue
        xs = min(xs)
        if not xs <= min(P.node_mvc[k], P.node_mvc[k + 1]) * (1 + 1e-6):
            continue  # the row does not pinch the MVC here: no singular switching point
        da, db, dc = ((aL[k + 1, i] - a[k, i]) / ds, (bL[k + 1, i] - b[k, i]) / ds,
                      (cL[k + 1, i] - c[k, i]) / ds)
        den = da + 2 * bs
        if den == 0:
            continue
        us = -(db * xs + dc) / den
        x0 = min(max(xs - 2 * f * ds * us, 0.0), P.mvc[k])
        x1 = min(max(xs + 2 * (1 - f) * ds * us, 0.0), P.mvc[k + 1])
        out.append((int(k), float(P.s[k] + f * ds), x0, x1))
    return out


def _envelope(P: Plane, curves: list[tuple[int, np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """The lower envelope at the nodes: which curve is lowest (len(curves): the MVC) and x."""
    x = np.maximum(P.mvc, 0.0).astype(float)
    arg = np.full(len(x), len(curves))
    for i, (k0, val, _) in enumerate(curves):
        part = x[k0:k0 + len(val)]
        low = val < part
        part[low] = val[low]
        arg[k0:k0 + len(val)][low] = i
    return arg, x


def _time(P: Plane, curves: list, arg: np.ndarray, x: np.ndarray) -> float:
    """The envelope's exact time: one line where a single curve is lowest across a segment,
    the kinks found inside the segments where the lowest curve changes."""
    same = arg[:-1] == arg[1:]
    den = np.sqrt(x[:-1]) + np.sqrt(x[1:])
    first = np.array([k0 for k0, _, _ in curves], int)
    last = first + np.array([len(v) for _, v, _ in curves], int) - 1
    # where one curve is lowest across a segment on which it met the MVC, the kink is inside
    met = np.zeros(len(x) - 1, bool)
    for k in np.flatnonzero(same & (arg[:-1] < len(curves))):
        e = curves[arg[k]][2]
        met[k] = np.isfinite(e[k - first[arg[k]]]) or np.isfinite(e[k + 1 - first[arg[k]]])
    plain = same & ~met
    with np.errstate(divide="ignore"):
        t = np.where(plain, 2 * P.ds / den, 0.0)
    total = float(t[plain].sum())
    for k in np.flatnonzero(~plain):
        lines = []
        for i in np.flatnonzero((first <= k) & (last >= k + 1)):
            v, e = curves[i][1], curves[i][2]
            j = k - first[i]
            lines.append((v[j] if np.isnan(e[j]) else e[j], v[j + 1] if np.isnan(e[j + 1]) else e[j + 1]))
        lines.append((max(P.mvc[k], 0.0), max(P.mvc[k + 1], 0.0)))
        total += segment_time(P.ds[k], lines)
    return total


def _worst(P: Plane, x: np.ndarray) -> tuple[float, int]:
    """The envelope's worst row ratio (and its segment) at both ends of every segment."""
    a, b, c, h, xv = P.R
    aL, bL, cL, _, xvL = P.L
    u = np.diff(x) / (2 * P.ds)
    with np.errstate(divide="ignore", invalid="ignore"):
        r0 = np.abs(a[:-1] * u[:, None] + b[:-1] * x[:-1, None] + c[:-1]) / h
        r1 = np.abs(aL[1:] * u[:, None] + bL[1:] * x[1:, None] + cL[1:]) / h
        v0 = np.where(np.isfinite(xv[:-1]), x[:-1] / xv[:-1], 0.0)
        v1 = np.where(np.isfinite(xvL[1:]), x[1:] / xvL[1:], 0.0)
    worst = np.maximum.reduce([r0.max(axis=1, initial=0), r1.max(axis=1, initial=0),
                               np.sqrt(np.maximum(v0, 0)), np.sqrt(np.maximum(v1, 0))])
    k = int(np.argmax(worst))
    return float(worst[k]), k


def _seed_curves(P: Plane, problem: Problem, x0: float, x1: float, budget: list):
    """The curves from the two ends, from every switching-point candidate and across every
    dynamic singularity: (curves, their kinds, the singular s, the s where the candidates' work
    ran past the budget or None)."""
    N = len(P.s) - 1
    curves, kinds, singular = [], [], []
    for k, xk, fwd, kind in ((0, x0, True, "start"), (N, x1, False, "end")):
        pieces = P.curve(k, xk, fwd, budget, from_mvc=False)
        curves += pieces
        kinds += [(kind, k)] * len(pieces)
    for k, s_star, xa, xb in _singular(P):
        back = P.curve(k, xa, False, budget, from_mvc=False)
        ahead = P.curve(k + 1, xb, True, budget, from_mvc=False)
        # the segment across s*, at s'' = u*: each curve's first piece gains its far node
        back[0] = (back[0][0], np.append(back[0][1], xb), np.append(back[0][2], np.nan))
        ahead[0] = (k, np.insert(ahead[0][1], 0, xa), np.insert(ahead[0][2], 0, np.nan))
        curves += back + ahead
        kinds += [("singular", k)] * (len(back) + len(ahead))
        singular.append(s_star)
    # a candidate the curves so far pass under is no switching point of the optimum (which lies
    # under them): the optimal profile touches the MVC only at its switching points
    env = _envelope(P, curves)[1]
    for j, kind in _candidates(P, problem):
        if env[j] < P.mvc[j] * (1 - SKIP):
            continue
        xj = P.mvc[j] * (1 - TOL)
        for fwd in (False, True):
            pieces = P.curve(j, xj, fwd, budget)
            curves += pieces
            kinds += [(kind, j)] * len(pieces)
            for k0, val, _ in pieces:
                np.minimum(env[k0:k0 + len(val)], val, out=env[k0:k0 + len(val)])
        if budget[0] < 0:
            return curves, kinds, singular, float(P.s[j])
    return curves, kinds, singular, None


class Bobrow(Solver):
    name = "bobrow"
    family = "phase-plane"
    description = ("numerical integration (Bobrow 1985, Shin & McKay 1985): extreme-s'' curves "
                   "from switching points on the maximum-velocity curve, Pham 2014 at singularities")
    supports = Supports(mixed_cost=False, final_time=False, boundary_speeds=True)
    params = {"grid": 1000}
    bytes_per_node = 4e3

    def _solve(self, problem: Problem, dyn: PathDynamics, grid) -> Solution:
        P = Plane(problem, dyn)
        N = len(P.s) - 1
        if np.any(np.isnan(P.mvc) | (P.mvc < 0)):  # inf: nothing bounds s' there (q' = q'' = 0)
            k = int(np.flatnonzero(np.isnan(P.mvc) | (P.mvc < 0))[0])
            return Solution(self.name, "infeasible",
                            message=f"bobrow: no state keeps every limit at s = {P.s[k]:.6g}")
        x0, x1 = problem.sd_start ** 2, problem.sd_end ** 2
        budget = [MAX_WORK * (N + 1)]
        curves, kinds, singular, ran_away = _seed_curves(P, problem, x0, x1, budget)
        if ran_away is not None:
            return Solution(self.name, "failed", message=(
                f"bobrow: the switching-point search ran away ({MAX_WORK} curve steps per "
                f"node) near s = {ran_away:.6g}"))
        tried, dropped = {}, set()  # node: how many times its curves were started
        for _ in range(REFINE + 1):
            arg, x = _envelope(P, curves)
            x = np.maximum(x, 0.0)
            x[0], x[-1] = min(x[0], x0), min(x[-1], x1)
            worst, k = _worst(P, x)
            near = [j for j in range(max(k - 2, 1), min(k + 3, N)) if tried.get(j, 0) < DEPTH]
            if worst <= 1 + CHECK or not near:
                break
            # a singular crossing whose s'' breaks a limit is no bound on the optimum: its
            # curves leave, and the nodes around it are tried as ordinary switching points
            bad = {kinds[i][1] for i in (arg[k], arg[k + 1]) if i < len(kinds)
                   and kinds[i][0] == "singular"}
            if bad:
                keep = [i for i, kd in enumerate(kinds) if not (kd[0] == "singular" and kd[1] in bad)]
                curves, kinds = [curves[i] for i in keep], [kinds[i] for i in keep]
                dropped.update(float(P.s[b]) for b in bad)
            # a tangent point between two nodes can pass neither node's one-step test: the
            # nodes around the segment that breaks join as candidates (each curve from the MVC
            # is an upper bound, so a needless one changes nothing; the check decides)
            # nodes tried again start lower, from the MVC cut by one more round of steps (each
            # round is exact: a profile's value has a step to each neighbour under its value):
            # a tangent point between two nodes, from which neither node's curve can leave
            for j in near:
                tried[j] = tried.get(j, 0) + 1
                for fwd in (False, True):
                    pieces = P.curve(j, P.cut(tried[j] - 1)[j] * (1 - TOL), fwd, budget)
                    curves += pieces
                    kinds += [("tangent", j)] * len(pieces)
        used = sorted({(kinds[i][0], float(P.s[kinds[i][1]])) for i in set(arg.tolist())
                       if i < len(kinds) and kinds[i][0] not in ("start", "end")},
                      key=lambda t: t[1])
        info = {"switching_points": used, "candidates": len(kinds) - 2,
                "singular_dropped": sorted(dropped)}
        # every curve bounds every feasible profile from above: one below a boundary speed there
        # means no profile leaves (reaches) the end at that speed
        for at, given, label in ((0, x0, "start"), (N, x1, "end")):
            if given > 0 and x[at] < given * (1 - 1e-6):
                return Solution(self.name, "infeasible", info=info, message=(
                    f"bobrow: the path speed at the {label} ({np.sqrt(given):.6g}) is above what "
                    f"the limits allow there ({np.sqrt(max(x[at], 0.0)):.6g}: a braking or "
                    f"accelerating curve of the limits passes below it)"))
        stopped = np.flatnonzero((x[:-1] <= 0) & (x[1:] <= 0))
        if stopped.size:
            k = int(stopped[0])
            return Solution(self.name, "infeasible", info=info, message=(
                f"bobrow: every profile under the limits stops at s = {P.s[k]:.6g} (s' = 0 on a "
                f"whole segment), so the path cannot be followed through it"))
        if worst > 1 + CHECK:
            near = [f"{kd} at s = {sv:.6g}" for kd, sv in used if abs(sv - P.s[k]) < 0.05]
            sing = [sv for sv in singular if abs(sv - P.s[k]) <= 2 * P.ds[min(k, N - 1)]]
            why = (f"at a dynamic singularity (a row's s'' coefficient changes sign at s = "
                   f"{sing[0]:.6g}): the profile through it at the row's own s'' breaks a limit"
                   if sing else
                   "no switching point found covers it (the profile rides the MVC where its slope "
                   "is not admissible)")
            return Solution(self.name, "failed", info=info, message=(
                f"bobrow: the envelope breaks a limit by {worst - 1:.3g} (ratio) on the segment at "
                f"s = {P.s[k]:.6g} {why}" + (f"; near: {', '.join(near)}" if near else "")))
        T = _time(P, curves, arg, x)
        if not np.isfinite(T):
            return Solution(self.name, "failed", info=info, message=f"bobrow: travel time {T}")
        return Solution(self.name, "optimal", s=dyn.s, sd=np.sqrt(x), claimed_cost=T, info=info)
