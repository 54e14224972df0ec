"""totg: Kunz & Stilman's time-optimal trajectory generation (RSS 2012), MoveIt's default time
parameterisation, on the problem's own path.

Joint velocity and acceleration limits only (asymmetric ones too): in the phase plane (s, x = s'^2)
the acceleration rows give the acceleration-limit curve (ALC) and the velocity limits the
velocity-limit curve (VLC).  The algorithm, as the paper states it:

1. From (0, s'_0) integrate forward in time with the largest s'' (time step `dt`, MoveIt's 1e-3 s).
2. Meeting the VLC, follow it while its slope is admissible; leave it below when the largest s''
   is less than following needs... or, when following needs less than the smallest s'', stop.
3. On meeting the ALC (or a VLC that cannot be followed), search the path ahead for the next
   switching point: on the ALC where it is tangent to the trajectory through it or not
   differentiable (slope of the ALC crossing 2 s''), its jumps at the path's breakpoints, and on
   the VLC where it can be followed again.  From it integrate backward with the smallest s'' until
   the backward curve meets the forward one, cut there, and go on forward from the switching point.
4. At the end, integrate backward from (1, s'_1) until it meets the forward trajectory.

Each time step holds s'' constant, so x is linear in s across it and the trajectory's time is
exact for its own steps (`integration.profile_time`); the crossings of two curves, and of a curve
with a limit curve, are found inside the step.  The path, its q' and q'' are the problem's own,
evaluated exactly at every step (no resampling).  The output is that trajectory sampled on the
solver's grid (the referee judges the samples).  MoveIt's waypoint-blending front end is not part
of it: it changes the path.  A problem with torque limits is `unsupported`.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from robots.kinematic import Kinematic
from solvers.base import Solver, Supports
from solvers.phase_plane.integration import max_x, point_rows, profile_time, u_bounds
from solvers.problem import Problem, Solution, velocity_bound

MAX_STEPS = 300_000  # time steps per solve: a motion that needs more is reported, not waited for
SEARCH = 20  # switching-point search points per grid segment
TOL = 1e-7


class _Path:
    """The phase plane at single points of the path, each evaluated exactly."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.steps = 0
        self._last = (None, None, None)
        self.a_lo, self.a_hi = problem.a_lo, problem.a_hi
        robot = problem.robot
        self.joint_space = isinstance(robot, Kinematic)


    def at(self, s: float):
        """q', q'' at s and the VLC there (x = s'^2); the last point is kept (steps reuse it)."""
        s = min(max(s, 0.0), 1.0)
        if s != self._last[0]:
            self.steps += 1
            if self.steps > MAX_STEPS:
                raise _Budget(s)
            if self.joint_space:  # q = p(s) itself: its p', p'' are q', q'' (the same numbers)
                _, dp, ddp = self.problem.path.evaluate(np.array([s]))
                dq, ddq = dp[0], ddp[0]
            else:
                d = self.problem.dynamics(np.array([s]))
                dq, ddq = d.dq[0], d.ddq[0]
            xv = float(np.min(velocity_bound(dq, self.problem.v_lo, self.problem.v_hi)) ** 2)
            self._last = (s, (dq, ddq), xv)
        return self._last[1], self._last[2]

    def bounds(self, rows, x: float) -> tuple[float, float]:
        """The s'' interval of the acceleration rows a_lo <= q' s'' + q'' x <= a_hi at x."""
        if self.a_lo is None:
            return -np.inf, np.inf
        dq, ddq = rows
        live = dq != 0
        if not live.all() and np.any((ddq * x < self.a_lo) | (ddq * x > self.a_hi)):
            return np.inf, -np.inf  # a joint at rest in q' whose q'' x alone breaks its limit
        with np.errstate(divide="ignore", invalid="ignore"):
            e1, e2 = (self.a_lo - ddq * x) / dq, (self.a_hi - ddq * x) / dq
        lo = np.where(live, np.minimum(e1, e2), -np.inf).max()
        hi = np.where(live, np.maximum(e1, e2), np.inf).min()
        return float(lo), float(hi)

    def excess(self, s: float, x: float) -> float:
        """> 0 where (s, x) is above the MVC: how far past the VLC, or 1 where no s'' keeps
        the acceleration rows (x above the ALC: the feasible x at a point are an interval)."""
        rows, xv = self.at(s)
        lo, hi = self.bounds(rows, x)
        if lo > hi + TOL * (1 + abs(hi)):  # above the ALC: by how much (relative)
            dq, ddq = rows
            mid = 0.5 * (self.a_lo + self.a_hi)
            alc = max_x(dq, ddq, -mid, 0.5 * (self.a_hi - self.a_lo), np.inf)[0]
            return x / alc - 1 if alc > 0 else 1.0
        return x / xv - 1 - TOL if np.isfinite(xv) else -1.0


class _Budget(Exception):
    def __init__(self, s):
        super().__init__(s)
        self.s = s


def _switching_points(problem: Problem, n: int) -> list[tuple[float, float, str]]:
    """(s, x, kind) of every switching point, in order of s, from the limit curves sampled on a
    fine uniform grid (sign changes located by linear interpolation between its points)."""
    s = np.linspace(0.0, 1.0, n + 1)
    a, b, c, h, xv = point_rows(problem, s)
    alc = max_x(a, b, c, h, np.inf)
    out = []
    with np.errstate(all="ignore"):
        for curve, kind, bind in ((alc, "acceleration", alc < xv), (xv, "velocity", xv <= alc)):
            ok = np.isfinite(curve) & (curve > 0) & bind
            ok[1:-1] &= ok[:-2] & ok[2:]  # a slope from both neighbours on the same curve
            ok[[0, -1]] = False
            if not ok.any():
                continue
            lo, hi = u_bounds(a, b, c, h, np.where(ok, curve, 0.0))
            slope = np.zeros_like(curve)
            slope[1:-1] = (curve[2:] - curve[:-2]) / (s[2:] - s[:-2])
            # the ALC: its slope against 2 s'' there (one value); the VLC: against 2 s''_min
            g = slope - ((lo + hi) if kind == "acceleration" else 2 * lo)
            out += _sign_changes(s, np.where(ok, g, np.nan), curve, kind)
    for sb in problem.path.breakpoints:  # the ALC jumps where q'' does: take its lower side
        left, right = point_rows(problem, [sb - 1e-9]), point_rows(problem, [sb + 1e-9])
        x = min(max_x(*left[:4], np.inf)[0], max_x(*right[:4], np.inf)[0])
        if x < min(left[4][0], right[4][0]):
            out.append((float(sb), float(x), "discontinuity"))
    return sorted(out)


def _sign_changes(s, g, curve, kind):
    """Where g goes from below zero to zero or above: the trajectory can touch the curve there."""
    out = []
    idx = np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))
    for i in idx:
        f = g[i] / (g[i] - g[i + 1])
        out.append((float(s[i] + f * (s[i + 1] - s[i])),
                    float(curve[i] + f * (curve[i + 1] - curve[i])), kind))
    return out


def _cross(f, s0, s1, iters=60):
    """The s in [s0, s1] where f changes sign (f(s0) <= 0 < f(s1) or the reverse), by bisection
    (f may be a predicate's sign: only its sign is read)."""
    neg0 = f(s0) <= 0
    for _ in range(iters):
        m = 0.5 * (s0 + s1)
        if (f(m) <= 0) == neg0:
            s0 = m
        else:
            s1 = m
    return s0


class Totg(Solver):
    name = "totg"
    family = "phase-plane"
    description = ("Kunz & Stilman 2012 (MoveIt's TOTG): forward and backward phase-plane "
                   "integration in time, switching points on the acceleration and velocity curves")
    supports = Supports(mixed_cost=False, final_time=False, torque_limits=False,
                        boundary_speeds=True)
    params = {"grid": 1000, "dt": 1e-3}
    bytes_per_node = 2e3

    def unsupported_reason(self, problem: Problem) -> str | None:
        if problem.has_dynamics:
            return ("totg takes joint velocity and acceleration limits only; this problem has "
                    "torque limits")
        return super().unsupported_reason(problem)

    def check_param(self, key, value):
        if key == "dt":
            try:
                v = float(value)
            except (TypeError, ValueError):
                v = -1.0
            if not (np.isfinite(v) and 0 < v <= 1):
                raise ValueError(f"{self.name}: dt must be a time step in (0, 1] s, got {value!r}")
            return v
        return super().check_param(key, value)

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, dt) -> Solution:
        P = _Path(problem)
        switches = _switching_points(problem, SEARCH * (len(dyn.s) - 1))
        self.cap = 1.0 / (SEARCH * (len(dyn.s) - 1))
        try:
            S, X, used = self._integrate(P, problem, switches, dt)
        except _Budget as e:
            return Solution(self.name, "failed", message=(
                f"totg: {MAX_STEPS} integration steps of {dt:g} s used up at s = {e.s:.6g} (a "
                f"motion of more than {MAX_STEPS * dt:g} s at this time step); stopped, not hung"))
        except _Stuck as e:
            return Solution(self.name, e.status, message=f"totg: {e}")
        x = np.interp(dyn.s, S, X)
        T = profile_time(S, X)
        if not np.isfinite(T):
            return Solution(self.name, "failed", message=f"totg: travel time {T}")
        return Solution(self.name, "optimal", s=dyn.s, sd=np.sqrt(np.maximum(x, 0)),
                        claimed_cost=T, info={"switching_points": used, "steps": P.steps,
                                              "trajectory_points": len(S)})

    def _integrate(self, P: _Path, problem: Problem, switches, dt):
        S, X, used = [0.0], [problem.sd_start ** 2], []
        cap = self.cap
        s, x, follow = 0.0, X[0], False
        while s < 1.0:
            rows, _ = P.at(s)
            lo, hi = P.bounds(rows, x)
            if follow:  # on the VLC: one time step along it, if its slope is admissible
                s1 = min(1.0, s + min(dt * np.sqrt(max(x, 0.0)), cap))
                x1 = P.at(s1)[1]
                need = (x1 - x) / (2 * (s1 - s))
                if need <= hi + TOL * (1 + abs(hi)) and need >= lo - TOL * (1 + abs(lo)):
                    s, x = s1, x1
                    S.append(s), X.append(x)
                    continue
                follow = False
                if need > hi:  # the VLC climbs faster than s'' may: leave it below
                    continue
            else:
                if hi < 0 and x <= 0:
                    raise _Stuck("infeasible", f"no positive s'' at rest at s = {s:.6g}")
                sd = np.sqrt(max(x, 0.0))
                sd1 = max(sd + dt * hi, 0.0)
                s1 = s + dt * (sd + sd1) / 2
                if s1 <= s:
                    raise _Stuck("failed", f"the forward integration stalls at s = {s:.6g}")
                s1 = min(s1, s + cap, 1.0)  # a step also stays within one search spacing
                x1 = x + 2 * hi * (s1 - s)
                if P.excess(s1, x1) <= 0:
                    s, x = s1, x1
                    S.append(s), X.append(x)
                    continue
                m = _cross(lambda q, x=x, s=s, hi=hi: P.excess(q, x + 2 * hi * (q - s)), s, s1)
                s, x = m, x + 2 * hi * (m - s)
                S.append(s), X.append(x)
                if x >= P.at(s)[1] * (1 - 1e-6):  # on the VLC: follow it
                    follow = True
                    continue
            # on the ALC, or on a VLC that cannot be followed: the next switching point ahead
            nxt = next((w for w in switches if w[0] > s + 1e-12), None)
            if nxt is None:
                break
            ss, xs, kind = nxt
            xs *= 1 - 1e-6  # just under the curve it touches: rounding must not put it above
            S, X = self._back(P, S, X, ss, xs, dt)
            used.append((kind, ss))
            s, x, follow = ss, xs, kind == "velocity"
        S, X = self._back(P, S, X, 1.0, problem.sd_end ** 2, dt)
        return np.array(S), np.array(X), used

    def _back(self, P: _Path, S, X, s, x, dt):
        """Integrate backward from (s, x) with the smallest s'' until the curve meets the
        trajectory (S, X); return the trajectory cut there with the backward curve appended."""
        St, Xt = np.array(S), np.array(X)
        back_s, back_x = [s], [x]
        while True:
            rows, _ = P.at(s)
            lo, _ = P.bounds(rows, x)
            sd = np.sqrt(max(x, 0.0))
            sd0 = sd - dt * lo
            d = min(dt * (sd + sd0) / 2, self.cap)
            if not d > 0:
                raise _Stuck("failed", f"the backward integration stalls at s = {s:.6g}")
            # where the rows change fast (a step of constant s'' would end above the limit
            # curve) the step is halved, down to 2^-20 of its length, before a failure is said
            for _ in range(20):
                if s - d <= 0 or P.excess(s - d, x - 2 * lo * d) <= 0:
                    break
                d *= 0.5
            s0 = s - d
            x0 = x - 2 * lo * (s - s0)
            if s0 <= St[-1]:  # below the forward trajectory until it rises through it
                a = max(s0, 0.0)
                xa = x - 2 * lo * (s - a)
                if xa >= np.interp(a, St, Xt):
                    lo_end = min(s, St[-1])
                    m = _cross(lambda q, x=x, lo=lo, s=s: x + 2 * lo * (q - s) - np.interp(q, St, Xt),
                               a, lo_end)
                    back_s.append(m), back_x.append(x - 2 * lo * (s - m))
                    break
                if s0 <= 0:
                    raise _Stuck("infeasible", f"the braking curve to s = {s:.6g} reaches s = 0 "
                                 f"below the start speed: s'(0) = {np.sqrt(Xt[0]):.6g} cannot "
                                 f"be braked in time")
            if P.excess(s0, x0) > 1e-3:
                raise _Stuck("failed", f"the backward curve from a switching point crosses the "
                             f"limit curve at s = {s0:.6g} (a switching point the search missed)")
            s, x = s0, x0
            back_s.append(s), back_x.append(x)
        m = back_s[-1]
        keep = St < m
        return ([*St[keep].tolist(), *back_s[::-1]], [*Xt[keep].tolist(), *back_x[::-1]])


class _Stuck(Exception):
    def __init__(self, status, message):
        super().__init__(message)
        self.status = status
