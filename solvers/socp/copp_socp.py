"""copp-socp: copp-py's COPP2-SOCP with its Time and ThermalEnergy objectives (solvers/copp_backend.py
says how the rows and the inverse dynamics reach copp)."""

from __future__ import annotations

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.copp_backend import (
    COPP_STATUS,
    PathInverseDynamics,
    a_boundary,
    copp,
    copp_error,
    copp_profile,
    copp_robot,
)
from solvers.problem import Problem, Solution
from solvers.socp.common import cost_from_b
from solvers.status_map import map_status


class CoppSocp(Solver):
    name = "copp-socp"
    backends = ("copp_py",)
    family = "socp"
    description = "copp-py COPP2-SOCP, Time + ThermalEnergy objectives (Clarabel)"
    supports = Supports(mixed_cost=True, final_time=False, boundary_speeds=True)
    params = {"grid": 400}
    bytes_per_node = 2.6e4

    def _solve(self, problem: Problem, dyn: PathDynamics, grid) -> Solution:
        kappa = problem.kappa
        robot = copp_robot(problem, dyn, PathInverseDynamics(problem, dyn) if kappa < 1 else None)
        objectives = []
        if kappa > 0:
            objectives.append(copp.objective.Time(kappa))
        if kappa < 1:
            objectives.append(copp.objective.ThermalEnergy(1 - kappa, 1.0 / problem.tau_max))
        N = len(dyn.s) - 1
        try:
            res = copp.solver.copp2_socp.solve_expert(
                copp.solver.copp2_socp.Problem(robot, objectives, (0, N), a_boundary(problem)))
        except copp.CoppError as e:
            return copp_error(self.name, e)
        raw = str(res.solver_status)
        kind = map_status(COPP_STATUS, raw)
        a = getattr(res, "a", None)
        if a is None or kind not in ("optimal", "inaccurate"):  # no answer to judge
            return Solution(self.name, "failed" if kind in ("optimal", "inaccurate") else kind,
                            message=f"copp/clarabel: {raw}" + (", no profile" if a is None else ""))
        sd, T = copp_profile(dyn, a)
        J, _ = cost_from_b(problem, dyn, sd**2)
        return Solution(self.name, kind, s=dyn.s, sd=sd, claimed_cost=J,
                        message="" if kind == "optimal" else f"copp/clarabel: {raw}",
                        info={"claimed_time": T})
