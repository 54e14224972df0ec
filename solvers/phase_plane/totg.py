"""totg: Kunz & Stilman's time-optimal trajectory generation (RSS 2012), MoveIt's default time
parameterisation, on the problem's own path.

Joint velocity and acceleration limits only (asymmetric ones too): in the phase plane (s, x = s'^2)
the acceleration rows give the acceleration-limit curve (ALC) and the velocity limits the
velocity-limit curve (VLC).  The algorithm, as the paper states it:

1. From (0, s'_0) integrate forward in time with the largest s'' (time step `dt`, MoveIt's 1e-3 s).
2. Meeting the VLC, follow it while its slope is admissible; leave it below when the largest s''
   is less than following needs, or, when following needs less than the smallest s'', stop.
3. On meeting the ALC where the trajectory's slope 2 s'' exceeds the ALC's (or a VLC that cannot
   be followed), take the next switching point ahead (`totg_switch`: located by root-finding on
   the exact curves), integrate backward from it with the smallest s'' until the backward curve
   meets the forward one, cut there, and go on forward from the switching point.  Where the ALC
   is steeper than the trajectory the trajectory simply goes on under it.
4. At the end, integrate backward from (1, s'_1) until it meets the forward trajectory.

Each time step holds s'' constant, so x is linear in s across it and the trajectory's time is
exact for its own steps (`integration.profile_time`); the crossings of two curves, and of a curve
with a limit curve, are found inside the step.  The loop is compiled (`totg_kernels`) and reads the
path's q', q'' from its own piecewise polynomial at every step (no resampling); a path without
one runs the same loop in Python on the path's own evaluation.

Paths not parametrised by arc length (MoveIt's always are) can have q' = 0 at an end: a quintic
spline from rest.  There no row involves s'' and s'' is unbounded; the curves change on the
scale of the distance to the end.  The first step out of such an end is implicit (to s = EPS,
with the s'' allowed there), the steps near it are at most 0.5 % of the distance to it, and the
switching-point scan is refined geometrically toward it.

The output is the integrated trajectory sampled on the solver's grid, as every solver's answer is
judged (`samples=steps`: one sample per time step, the trajectory itself), lowered where a chord
breaks a row (`totg_sampling`).
MoveIt's waypoint-blending front end is not part of it: it changes the path.  A problem with
torque limits is `unsupported`.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.phase_plane import totg_kernels as K
from solvers.phase_plane import totg_rows as R
from solvers.phase_plane.integration import profile_time
from solvers.phase_plane.totg_sampling import node_profile
from solvers.phase_plane.totg_switch import switching_points
from solvers.problem import Problem, Solution

MAX_STEPS = 20_000_000  # path evaluations per solve: a motion that needs more is reported
SEARCH = 20  # switching-point scan points per grid segment
SAMPLES = ("steps", "grid")  # the output: the trajectory's own time steps, or its grid samples
EPS = 1e-5  # the first step out of an end where every q' vanishes (q' there ~ EPS^2 of its scale,
# well above the rounding of a polynomial evaluated next to its root)
REST = 1e-12  # |q'| at an end below this fraction of the path's largest: every joint at rest


class PathEvaluator:
    """The path's exact q', q'' at one s, for the loop run in Python (a path with no pieces)."""

    def __init__(self, problem: Problem):
        self.problem = problem

    def at(self, s, dq, ddq):
        d = self.problem.dynamics(np.array([min(max(s, 0.0), 1.0)]))
        dq[:], ddq[:] = d.dq[0], d.ddq[0]


def compiled_path(problem: Problem):
    """(breaks, q' coefficients, q'' coefficients) of the path's own pieces, or None."""
    pieces = problem.path.pieces() if problem.path.space == "joint" else None
    if pieces is None:
        return None
    c1, c2 = pieces.derivative(1), pieces.derivative(2)
    return (np.ascontiguousarray(pieces.x, float), np.ascontiguousarray(c1.c, float),
            np.ascontiguousarray(c2.c, float))


def at_rest_ends(problem: Problem) -> tuple[bool, bool]:
    """Whether every joint's q' vanishes at s = 0, at s = 1."""
    dq = np.abs(problem.dynamics(np.linspace(0.0, 1.0, 257)).dq)
    scale = dq.max()
    return bool(dq[0].max() <= REST * scale), bool(dq[-1].max() <= REST * scale)


_WHY = {
    R.AT_REST: ("infeasible", "no positive s'' at rest at s = {s:.6g}"),
    R.STALL_FWD: ("failed", "the forward integration stalls at s = {s:.6g}"),
    R.STALL_BACK: ("failed", "the backward integration stalls at s = {s:.6g}"),
    R.BRAKE_START: ("infeasible", "the braking curve to s = {s:.6g} reaches s = 0 below the "
                    "start speed: s'(0) = {sd0:.6g} cannot be braked in time"),
    R.CROSSES: ("failed", "the backward curve from a switching point crosses the limit curve "
                "at s = {s:.6g} (a switching point the search missed)"),
    R.NO_BOUND: ("failed", "no limit bounds the path speed at s = {s:.6g}"),
}


class Totg(Solver):
    name = "totg"
    family = "phase-plane"
    description = ("Kunz & Stilman 2012 (MoveIt's TOTG): forward and backward phase-plane "
                   "integration in time, switching points on the acceleration and velocity curves")
    supports = Supports(mixed_cost=False, final_time=False, torque_limits=False,
                        boundary_speeds=True)
    params = {"grid": 1000, "dt": 1e-3, "samples": "grid"}
    bytes_per_node = 2e3

    def unsupported_reason(self, problem: Problem) -> str | None:
        if problem.has_dynamics:
            return ("totg takes joint velocity and acceleration limits only; this problem has "
                    "torque limits")
        if problem.a_hi is None:  # MoveIt's TOTG takes acceleration limits on every joint
            return ("totg integrates s'' between joint acceleration limits, and this problem has "
                    "none: give --amax")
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
        if key == "samples":
            if value not in SAMPLES:
                raise ValueError(f"{self.name}: samples must be one of {', '.join(SAMPLES)}, "
                                 f"got {value!r}")
            return value
        return super().check_param(key, value)

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, dt, samples) -> Solution:
        sing0, sing1 = at_rest_ends(problem)
        n = SEARCH * (len(dyn.s) - 1)
        sw_s, sw_x, sw_vel, kinds = switching_points(problem, n, sing0, sing1, EPS)
        P = compiled_path(problem)
        run = K.integrate if P is not None else K.integrate.py_func
        acc = problem.a_hi is not None
        nj = problem.robot.n_joints
        alo = problem.a_lo if acc else np.full(nj, -np.inf)
        ahi = problem.a_hi if acc else np.full(nj, np.inf)
        # fresh writable copies: a problem's limits may be read-only arrays, and numba compiles
        # a kernel anew for each flag (bench.sweep.compiled compiles the writable one ahead)
        L = tuple(np.array(v, float) for v in (alo, ahi, problem.v_lo, problem.v_hi))
        S, X, used, code, where, steps, junctions = run(
            P if P is not None else PathEvaluator(problem), L, (acc, sing0, sing1),
            (float(dt), 1.0 / n, EPS, float(MAX_STEPS)), (sw_s, sw_x, sw_vel),
            (problem.sd_start ** 2, problem.sd_end ** 2))
        if code == R.BUDGET:
            return Solution(self.name, "failed", message=(
                f"totg: {MAX_STEPS} integration steps (path evaluations) used up at s = {where:.6g} (a "
                f"motion of more than ~{MAX_STEPS * dt:g} s at the time step {dt:g} s); stopped, not "
                f"hung"))
        if code != R.OK:
            status, text = _WHY[code]
            return Solution(self.name, status, message="totg: " + text.format(
                s=where, sd0=problem.sd_start))
        if samples == "steps":  # the trajectory itself: every time step a sample
            s_out, first = np.unique(S, return_index=True)
            x, d = X[first], problem.dynamics(s_out)
        else:
            s_out, d = dyn.s, dyn
            x = np.interp(s_out, S, X)
        x, lowered = node_profile(problem, s_out, d.dq, d.ddq, x)
        T = profile_time(S, X)
        if not np.isfinite(T):
            return Solution(self.name, "failed", message=f"totg: travel time {T}")
        return Solution(self.name, "optimal", s=s_out, sd=np.sqrt(np.maximum(x, 0)),
                        claimed_cost=T, info={
                            "switching_points": [(kinds[i], float(sw_s[i])) for i in used],
                            "steps": int(steps), "trajectory_points": len(S),
                            "samples": len(s_out), "junctions": len(junctions),
                            "samples_lowered": lowered,
                            "compiled": P is not None})
