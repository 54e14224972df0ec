"""Verscheure's SOCP through cvxpy (the modelling layer), solved by Clarabel.

The rows are `conic.build_conic`'s -- the same problem `socp-clarabel` hands to Clarabel
directly -- stated as cvxpy constraints: A_nn x <= b_nn and one vectorised `cp.SOC` per block of
equal cones, so the two adapters differ only by cvxpy's canonicalisation.
"""

from __future__ import annotations

from robots.base import PathDynamics
from solvers.base import Backend, Solver, Supports
from solvers.problem import Problem, Solution
from solvers.socp.certify import SOCP_PARAMS
from solvers.socp.common import CLARABEL_SETTINGS, solve_socp
from solvers.status_map import map_status

cp = Backend("cvxpy")

# every status constant of cvxpy.settings -> the suite's status (cvxpy reports Clarabel's
# AlmostSolved as optimal_inaccurate); unknown ones are `failed` (solvers/status_map.py)
CVXPY_STATUS = {
    "optimal": "optimal",
    "optimal_inaccurate": "inaccurate",
    "infeasible": "infeasible", "infeasible_inaccurate": "infeasible",
    "unbounded": "failed", "unbounded_inaccurate": "failed",  # a cost >= 0 cannot be unbounded
    "infeasible_or_unbounded": "failed",
    "user_limit": "failed",  # an iteration or time cap
    "solver_error": "failed",
}


def cvxpy_status(raw) -> str:
    return map_status(CVXPY_STATUS, raw)


def build(conic):
    """The cvxpy problem and its variable for a `Conic`."""
    x = cp.Variable(len(conic.q))
    A = conic.A.tocsr()
    z, r = conic.n_zero, conic.n_zero + conic.n_nonneg
    cons = [A[z:r] @ x <= conic.b[z:r]]
    if z:  # a deadline known to bind
        cons.append(A[:z] @ x == conic.b[:z])
    for dim, count in conic.soc_blocks:
        rows = slice(r, r + dim * count)
        z = cp.reshape(conic.b[rows] - A[rows] @ x, (dim, count), order="F")  # column j: cone j
        cons.append(cp.SOC(z[0], z[1:], axis=0))
        r += dim * count
    return cp.Problem(cp.Minimize(conic.q @ x), cons), x


class SocpCvxpy(Solver):
    name = "socp-cvxpy"
    backends = ("cvxpy", "clarabel")
    family = "socp"
    description = "Verscheure 2009 SOCP in (a, b), modelled in cvxpy, solved by Clarabel"
    supports = Supports(mixed_cost=True, final_time=True, boundary_speeds=True)
    params = dict(SOCP_PARAMS)  # a copy each: a class's params are its own
    bytes_per_node = 9e4  # measured 72 kB a node with interior=8 (25 kB with 0), +25 %

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, interior, lazy, certify) -> Solution:
        return solve_socp(self.name, problem, dyn, run, status_of=cvxpy_status, interior=interior,
                          lazy=lazy, certify=certify)


def run(conic):
    """(status, x, objective) of cvxpy + Clarabel on a `Conic`."""
    prob, x = build(conic)
    try:
        prob.solve(solver=cp.CLARABEL, **CLARABEL_SETTINGS)
    except cp.SolverError as e:  # cvxpy raises where Clarabel stalls
        return f"solver_error ({e})", None, float("nan")
    return prob.status, x.value, prob.value
