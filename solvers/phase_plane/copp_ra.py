"""copp-ra: copp-py's TOPP2-RA, reachability analysis with a Rust core (solvers/copp_backend.py
says how the rows reach copp)."""

from __future__ import annotations

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.copp_backend import a_boundary, copp, copp_error, copp_profile, copp_robot
from solvers.problem import Problem, Solution


class CoppRa(Solver):
    name = "copp-ra"
    backends = ("copp_py",)
    family = "phase-plane"
    description = "copp-py TOPP2-RA (reachability analysis, Rust core)"
    supports = Supports(mixed_cost=False, final_time=False, boundary_speeds=True)
    params = {"grid": 400}
    bytes_per_node = 2e3

    def _solve(self, problem: Problem, dyn: PathDynamics, grid) -> Solution:
        robot = copp_robot(problem, dyn)
        N = len(dyn.s) - 1
        try:
            a = copp.solver.topp2_ra.solve(
                copp.solver.topp2_ra.Problem(robot.constraints, (0, N), a_boundary(problem)))
        except copp.CoppError as e:
            return copp_error(self.name, e)
        sd, T = copp_profile(dyn, a)
        return Solution(self.name, "optimal", s=dyn.s, sd=sd, claimed_cost=T)
