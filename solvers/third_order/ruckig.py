"""ruckig: the time-optimal jerk-limited motion along a straight line in joint space, in closed form.

Along a line q(s) = q0 + d s, path following is a point-to-point motion whose joints stay in phase:
ruckig with `Synchronization.Phase` from (q0, d sd_start, 0) to (q1, d sd_end, 0) under the joint
velocity, acceleration and jerk limits gives every joint the same double-S profile scaled by d_j,
so sigma(t) = (q_j(t) - q0_j) / d_j is the path parameter: s = sigma.  Each joint's limits are
passed as the path's: along the line every joint moves d_j s(t), so the path allows s' <= V, s'' in
[A_lo, A_hi], |s'''| <= J, the tightest over the joints, and joint j gets d_j times those (the same
constraints; with each joint's own limits ruckig's phase synchronisation fails whenever two joints
limit different orders, and it falls back to a motion off the line).  Anything else is refused:
- a path that is not that line: `straight_line` samples q(s) and asks q(s) = q0 + d s to 1e-9 of
  |d| (collinear rows of a CSV through a cubic or quintic spline are exactly that);
- torque limits (a robot with dynamics), asymmetric jerk limits (ruckig's jerk is symmetric),
  kappa < 1, a deadline;
- and, after the solve, a profile that did not phase-synchronise or runs backwards (`failed`).

The conversion to the third-order representation (bench/judge/third.py).  ruckig's profile has up
to 7 phases of constant jerk in time.  A phase of zero jerk has s'' constant: one segment is exact
(s'' linear in s, s'^2 its integral).  A jerk phase from rest (or to rest) is s = s0 + sigma t^3:
the representation's rest segment, exact as one segment.  Any other jerk phase is cut into `grid`
/ (their count) segments uniform in time, each then halved until s' changes by at most SPEED_STEP
(relative) across it, with the exact s, s', s'' at every node.  The referee's time then differs
from ruckig's duration by O(segments^-3) (3e-11 s at 1000 per phase, measured), and its jerk,
s' ds''/ds with ds''/ds constant on a segment, from ruckig's constant jerk by at most the change of
s' across a segment: SPEED_STEP.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.base import Backend, Solver, Supports
from solvers.problem import Problem, Solution
from solvers.third_order.boundary import boundary_reason

rk = Backend("ruckig")

LINE_TOL = 1e-9  # relative to |d|: the path is the line q0 + d s
LINE_SAMPLES = 4001
SPEED_STEP = 2e-4  # the largest relative change of s' across a segment of a moving jerk phase
MAX_NODES = 400_000


def straight_line(problem: Problem) -> tuple[np.ndarray, np.ndarray] | str:
    """(q0, d) when q(s) = q0 + d s on the whole path (sampled; a spline's rows and the midpoints
    between them too), else why not."""
    s = np.linspace(0.0, 1.0, LINE_SAMPLES)
    knots = getattr(problem.path, "knots", None)
    if knots is not None:
        s = np.union1d(s, np.concatenate([knots, 0.5 * (knots[:-1] + knots[1:])]))
    q = problem.robot.inverse_kinematics(problem.path(s))
    q0, d = q[0], q[-1] - q[0]
    size = float(np.linalg.norm(d))
    if size == 0:
        return ("ruckig plans along straight joint-space lines only: q(1) = q(0), the path returns "
                "to its start")
    off = np.abs(q - q0 - np.outer(s, d)).max(axis=1) / size
    k = int(np.argmax(off))
    if off[k] > LINE_TOL:
        return (f"ruckig plans along straight joint-space lines only: q(s) leaves the line "
                f"q(0) + (q(1) - q(0)) s by {off[k]:.3g} of its length at s = {s[k]:.4g} "
                f"(tolerance {LINE_TOL:g})")
    return q0, d


def _path_limits(problem: Problem, d: np.ndarray):
    """(V, (A_lo, A_hi), J): the path speed, acceleration and jerk the joints allow along q0 + d s
    (inf where no joint limits them)."""
    move = np.abs(d) > 0
    dm = d[move]

    def span(lo, hi):  # the s'' (or s''') range with lo_j <= d_j x <= hi_j for every moving joint
        if hi is None:
            return -np.inf, np.inf
        a, b = lo[move] / dm, hi[move] / dm
        return float(np.max(np.minimum(a, b))), float(np.min(np.maximum(a, b)))

    V = span(problem.v_lo, problem.v_hi)[1]
    J = span(problem.j_lo, problem.j_hi)[1]
    return V, span(problem.a_lo, problem.a_hi), J


def _phases(profile, scale: float, rest_ends, grid: int):
    """Nodes (s, s', s'') of one joint's 7-phase profile divided by its d_j."""
    t, j = np.asarray(profile.t, float), np.asarray(profile.j, float)
    live = np.flatnonzero(t > 0)
    moving_jerk = [k for k in live if j[k] != 0 and not (
        (k == live[0] and rest_ends[0]) or (k == live[-1] and rest_ends[1]))]
    m = max(1, grid // max(1, len(moving_jerk)))
    S, V, A = [profile.p[0]], [profile.v[0]], [profile.a[0]]
    for k in live:
        n = m if k in moving_jerk else 1
        tt = t[k] * np.arange(0, n + 1) / n
        p, v, a = profile.p[k], profile.v[k], profile.a[k]
        while k in moving_jerk and len(tt) < MAX_NODES:
            speed = v + a * tt + j[k] * tt**2 / 2
            wide = np.abs(np.diff(speed)) > SPEED_STEP * np.minimum(speed[:-1], speed[1:])
            if not wide.any():
                break
            tt = np.sort(np.concatenate([tt, 0.5 * (tt[:-1] + tt[1:])[wide]]))
        tt = tt[1:]
        S.extend(p + v * tt + a * tt**2 / 2 + j[k] * tt**3 / 6)
        V.extend(v + a * tt + j[k] * tt**2 / 2)
        A.extend(a + j[k] * tt)
    S, V, A = (np.asarray(x, float) / scale for x in (S, V, A))
    return S, V, A


class Ruckig(Solver):
    name = "ruckig"
    family = "closed-form"
    backends = ("ruckig",)
    description = ("ruckig's time-optimal double-S, phase-synchronised: straight joint-space lines "
                   "only, velocity, acceleration and jerk limits")
    supports = Supports(mixed_cost=False, final_time=False, torque_limits=False, jerk_limits=True,
                        boundary_speeds=True)
    params = {"grid": 2000}
    bytes_per_node = 2e3

    def unsupported_reason(self, problem: Problem) -> str | None:
        why = super().unsupported_reason(problem)
        if why:
            return why
        if problem.has_dynamics:
            return "ruckig takes kinematic limits only (velocity, acceleration, jerk), not torques"
        if problem.j_hi is None:  # its profile would jump in s'', which no third-order profile does
            return "ruckig is run for jerk-limited problems only: this problem states no jerk limits"
        if not np.array_equal(-problem.j_lo, problem.j_hi):
            return "ruckig's jerk limits are symmetric: this problem's lower and upper differ"
        line = straight_line(problem)
        return line if isinstance(line, str) else None

    def _solve(self, problem: Problem, dyn: PathDynamics, grid) -> Solution:
        why = boundary_reason(problem)
        if why:
            return Solution(self.name, "infeasible", message=why)
        q0, d = straight_line(problem)
        n = problem.robot.n_joints
        inf = np.full(n, np.inf)
        inp = rk.InputParameter(n)
        inp.current_position, inp.target_position = list(q0), list(q0 + d)
        # a boundary speed on the velocity limit (allowed within 1e-9 by solvers.feasibility) is
        # put on it exactly: ruckig refuses a state beyond a limit by any rounding
        inp.current_velocity = list(np.clip(d * problem.sd_start, problem.v_lo, problem.v_hi))
        inp.target_velocity = list(np.clip(d * problem.sd_end, problem.v_lo, problem.v_hi))
        inp.current_acceleration = inp.target_acceleration = [0.0] * n
        V, (A_lo, A_hi), J = _path_limits(problem, d)
        # |d_j| V both ways: a path speed below zero is not path following, but ruckig may need
        # it to answer at all (then `_backwards` says why there is no forward motion)
        vj = np.where(np.abs(d) > 0, np.abs(d) * V, inf)
        inp.max_velocity, inp.min_velocity = list(vj), list(-vj)
        hi = np.where(d >= 0, d * A_hi, d * A_lo)
        lo = np.where(d >= 0, d * A_lo, d * A_hi)
        inp.max_acceleration = list(np.where(np.abs(d) > 0, hi, inf))
        inp.min_acceleration = list(np.where(np.abs(d) > 0, lo, -inf))
        inp.max_jerk = list(np.where(np.abs(d) > 0, np.abs(d) * J, inf))  # J finite: jerk limits
        inp.synchronization = rk.Synchronization.Phase
        traj = rk.Trajectory(n)
        result = rk.Ruckig(n).calculate(inp, traj)
        if result not in (rk.Result.Working, rk.Result.Finished):
            return Solution(self.name, "failed", message=f"ruckig: {result}")
        T = float(traj.duration)
        lead = int(np.argmax(np.abs(d)))  # the best-resolved joint carries s
        profiles = traj.profiles[0]
        for jn in range(n):  # phase synchronised: every joint is the lead's profile times d_j / d_lead
            gap = np.abs(np.asarray(profiles[jn].p) - q0[jn]
                         - d[jn] / d[lead] * (np.asarray(profiles[lead].p) - q0[lead])).max()
            if gap > LINE_TOL * np.linalg.norm(d) or profiles[jn].brake.duration > 0:
                return Solution(self.name, "failed",
                                message=f"ruckig did not phase-synchronise joint {jn + 1}: its "
                                        "motion leaves the line")
        lp = profiles[lead]
        rest = (problem.sd_start == 0, problem.sd_end == 0)
        s, sd, sdd = _phases(lp, d[lead], rest, int(grid))
        s -= q0[lead] / d[lead]
        if np.any(np.diff(s) <= 0) or np.any(sd < -1e-12):
            return self._backwards(inp, n, d, lead)
        s[0], s[-1], sd = 0.0, 1.0, np.maximum(sd, 0.0)
        sdd[0] = sdd[-1] = 0.0  # ruckig's end accelerations are 0 to rounding
        return Solution(self.name, "optimal", s=s, sd=sd, sdd=sdd, claimed_cost=T,
                        info={"duration": T, "segments": len(s) - 1, "lead_joint": lead + 1})

    def _backwards(self, inp, n: int, d, lead: int) -> Solution:
        """ruckig's fastest motion overshoots the end and comes back.  The shortest way to change
        the speed from sd_start to sd_end is the time-optimal speed change (its acceleration is
        the largest the limits allow at every speed): if even that needs more than the path, no
        motion along it exists; otherwise a forward motion may exist that ruckig did not give."""
        inp.control_interface = rk.ControlInterface.Velocity
        traj = rk.Trajectory(n)
        result = rk.Ruckig(n).calculate(inp, traj)
        if result in (rk.Result.Working, rk.Result.Finished):
            need = (traj.at_time(traj.duration)[0][lead] - inp.current_position[lead]) / d[lead]
            if need > 1:
                return Solution(self.name, "infeasible", message=(
                    f"changing the path speed from sd_start to sd_end needs {need:.6g} of the path "
                    f"at the limits (joint {lead + 1}'s fastest speed change): the path is 1"))
        return Solution(self.name, "failed", message="ruckig's fastest motion runs backwards along "
                        "the path (it overshoots the end), so it is no path-following answer")
