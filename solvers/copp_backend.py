"""copp-py 0.2.3 (Rust core, Clarabel), the glue its adapters share in three families:
copp-ra (phase_plane), copp-socp (socp) and the third-order ones (third_order/copp3.py).

copp's naming is swapped against ours: its `a` is s'^2 and its `b` is s'', so a raw second-order
row acc_a * a + acc_b * b <= acc_max takes b(s) first and a(s) second.  Every limit row (torques,
joint accelerations: `Problem.limit_rows`) is scaled to |row / h| <= 1 as in the suite's own
SOCP.  COPP checks each interval's constant s'' at both of its end stations, like the suite's SOCP and DPs.

COPP2-SOCP's ThermalEnergy objective asks the robot's inverse dynamics at each station for four
(q, dq, ddq) combinations on the path's tangent structure.  The callback answers from the path
dynamics already evaluated on the grid -- tau = m s'' + c s'^2 + g with (s', s'') recovered from
(dq, ddq) -- so copp is timed on the same pre-computed dynamics as every other solver.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.base import Backend
from solvers.problem import Problem, Solution
from solvers.status_map import map_status

copp = Backend("copp_py")

# copp-py's Clarabel status enum (copp_py.clarabel.ClarabelSolverStatus, its own spelling
# ALMOST_SOLVED) -> the suite's status; copp returns a profile even for AlmostSolved, which is
# therefore `inaccurate`, never `optimal`.  Unknown members are `failed` (solvers/status_map.py).
COPP_STATUS = {
    "SOLVED": "optimal", "ALMOST_SOLVED": "inaccurate",
    "PRIMAL_INFEASIBLE": "infeasible", "ALMOST_PRIMAL_INFEASIBLE": "infeasible",
    "DUAL_INFEASIBLE": "failed", "ALMOST_DUAL_INFEASIBLE": "failed", "MAX_ITERATIONS": "failed",
    "MAX_TIME": "timeout", "NUMERICAL_ERROR": "failed", "INSUFFICIENT_PROGRESS": "failed",
    "CALLBACK_TERMINATED": "failed", "UNSOLVED": "failed",
}
# copp-py's exceptions (every CoppError subclass it exports) -> the suite's status.  Its types do
# not tell infeasibility apart, its messages do ("... due to infeasibility"): `copp_error`.
COPP_ERRORS = {"CoppError": "failed", "PathError": "failed", "ConstraintError": "failed"}


def copp_error(name: str, e: Exception) -> Solution:
    """A Solution for an exception copp raised: infeasible when copp says so, else by its type."""
    kind = "infeasible" if "infeasib" in str(e).lower() else map_status(COPP_ERRORS, type(e).__name__)
    return Solution(name, kind, message=f"copp: {type(e).__name__}: {e}")


def copp_robot(problem: Problem, dyn: PathDynamics, callback=None):
    n = len(dyn.s)
    robot = copp.Robot(problem.robot.n_joints, capacity=n, inverse_dynamics=callback) \
        if callback is not None else copp.Robot(problem.robot.n_joints, capacity=n)
    robot.append_s(dyn.s)
    robot.set_q(dyn.q, dyn.dq, dyn.ddq, 0)
    robot.add_velocity_limits(np.tile(problem.v_hi, (n, 1)), np.tile(problem.v_lo, (n, 1)),
                              start_idx_s=0, length=n)
    rows = problem.limit_rows(dyn)  # torques and joint accelerations, |a s'' + b s'^2 + c| <= h
    if len(rows.h):
        h = rows.h
        a, b, c = (np.ascontiguousarray(x / h) for x in (rows.a, rows.b, rows.c))
        robot.constraints.add_constraint_2nd(b, a, 1 - c, 0)
        robot.constraints.add_constraint_2nd(b, a, -1 - c, 0, is_negative=True)
    return robot


class PathInverseDynamics:
    """tau(q, dq, ddq) restricted to the path, answered from grid path dynamics.

    copp asks at every station for the four states of its tangent structure; their torques are
    computed here once, vectorised over the grid (g, m + g, 2c + g, c + g), and a call is one
    dictionary look-up on the exact bytes copp passes.  Any other state falls back to projecting
    (dq, ddq) on the path's tangent."""

    def __init__(self, problem: Problem, dyn: PathDynamics):
        self.problem, self.dyn = problem, dyn
        d = dyn
        zero = np.zeros_like(d.dq)
        states = [(zero, zero, d.g), (zero, d.dq, d.m + d.g),
                  (np.sqrt(2.0) * d.dq, 2.0 * d.ddq, 2.0 * d.c + d.g), (d.dq, d.ddq, d.c + d.g)]
        self.known = {}
        for dq, ddq, tau in states:
            for k in range(len(d.s)):
                self.known[d.q[k].tobytes() + dq[k].tobytes() + ddq[k].tobytes()] = tau[k]
        self.index = {q.tobytes(): k for k, q in enumerate(d.q)}
        self.misses = 0

    def __call__(self, q, dq, ddq):
        q, dq, ddq = (np.ascontiguousarray(x, dtype=float) for x in (q, dq, ddq))
        tau = self.known.get(q.tobytes() + dq.tobytes() + ddq.tobytes())
        if tau is not None:
            return tau
        self.misses += 1
        k = self.index.get(q.tobytes())
        if k is None:  # not a grid station: the full model (never seen in practice)
            return self.problem.robot.inverse_dynamics(q[None], dq[None], ddq[None])[0]
        d = self.dyn
        qp, qpp = d.dq[k], d.ddq[k]
        nrm = float(qp @ qp)
        sd = float(dq @ qp) / nrm
        sdd = float((ddq - qpp * sd * sd) @ qp) / nrm
        return d.m[k] * sdd + d.c[k] * sd * sd + d.g[k]


def copp_profile(dyn, a) -> tuple[np.ndarray, float]:
    # copp's a = s'^2, ends as copp left them: the referee checks them against the problem
    b = np.maximum(np.asarray(a, float).ravel(), 0.0)
    sd = np.sqrt(b)
    T = float(np.sum(2 * np.diff(dyn.s) / np.maximum(sd[:-1] + sd[1:], 1e-300)))
    return sd, T


def a_boundary(problem: Problem) -> tuple[float, float]:
    """copp's a_boundary: a = s'^2 at the start and the final station."""
    return problem.sd_start**2, problem.sd_end**2
