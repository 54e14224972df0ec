"""copp-py 0.2.3's third-order solvers: TOPP3-SOCP, TOPP3-LP and COPP3-SOCP, as three adapters.

copp's naming is swapped against ours (its `a` is s'^2, its `b` is s'').  Its jerk rows are
linearised around a reference `a`: pass 1 takes TOPP2-RA's answer (copp's own examples do), every
next pass copp's previous answer with its `b` (`b_linearization`, which copp recommends where
`a` approaches zero), until the time changes by less than 1e-7 relative or after `passes`; the
pass count and every pass's time are reported.

What copp's profile is (checked on its answers, docs/third_order.md): on every segment between
moving stations a and b obey our representation exactly, a_k+1 - a_k = ds (b_k + b_k+1)
(residual ~1e-17); its `num_stationary` = (1, 1) end segments follow constant path jerk from
rest, a_1 = 3/2 ds b_1, and copp's own `s_to_t_topp3` times them as 3 ds / s'_1 -- the
representation's rest segments.  So sd = sqrt(a), sdd = b converts exactly; the referee checks
the relations anyway.  The claimed cost is copp's own: `s_to_t_topp3`'s time (kappa = 1), or
COPP3's objective value.

Boundary speeds: copp's a_boundary = (sd_start^2, sd_end^2) for the TOPP2-RA seed and every pass,
b_boundary = (0, 0): a moving end is the state (s', s'' = 0), as in socp3-clarabel
(solvers/third_order/boundary.py refuses, as `infeasible`, a state the limits forbid).
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.copp_backend import PathInverseDynamics, copp, copp_error, copp_robot
from solvers.problem import Problem, Solution
from solvers.third_order.boundary import boundary_reason

REL_STOP = 1e-7


def _robot3(problem: Problem, dyn: PathDynamics, callback=None):
    """copp's robot with q''' and every limit: velocities, the centred rows, jerks."""
    robot = copp_robot(problem, dyn, callback)
    n = len(dyn.s)
    if problem.j_hi is not None:  # Problem.dynamics gives the third derivative for jerk problems
        robot.set_q(dyn.q, dyn.dq, dyn.ddq, 0, dddq=dyn.dddq)
        robot.add_jerk_limits(np.tile(problem.j_hi, (n, 1)), np.tile(problem.j_lo, (n, 1)),
                              start_idx_s=0, length=n)
    return robot


class _Copp3(Solver):
    backends = ("copp_py",)
    family = "socp"
    supports = Supports(mixed_cost=False, final_time=False, jerk_limits=True, boundary_speeds=True)
    params = {"grid": 1000, "passes": 12}
    bytes_per_node = 3e4

    topp3 = ""  # the copp_py.solver module of a TOPP3 adapter: topp3_socp or topp3_lp

    def _problem(self, robot, a_lin, b_lin):
        module = getattr(copp.solver, self.topp3)
        return module.Problem(robot.constraints, a_lin, b_linearization=b_lin, **self._ends)

    def _run(self, pr, robot):
        return getattr(copp.solver, self.topp3).solve(pr), None

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, passes) -> Solution:
        if not (isinstance(passes, int) and passes >= 1):
            raise ValueError(f"{self.name}: passes must be an integer >= 1, got {passes!r}")
        why = boundary_reason(problem)
        if why:
            return Solution(self.name, "infeasible", message=why)
        robot = self._robot(problem, dyn)
        N = len(dyn.s) - 1
        a_ends = (problem.sd_start**2, problem.sd_end**2)
        self._ends = {"a_boundary": a_ends, "b_boundary": (0.0, 0.0)}
        try:
            a_lin = np.asarray(copp.solver.topp2_ra.solve(copp.solver.topp2_ra.Problem(
                robot.constraints, (0, N), a_ends)), float).ravel()
        except copp.CoppError as e:
            sol = copp_error(self.name, e)
            sol.message = f"TOPP2-RA seed: {sol.message}"
            return sol
        b_lin, history, best, failure = None, [], None, None
        for _ in range(passes):
            try:
                prof, cost = self._run(self._problem(robot, a_lin, b_lin), robot)
            except copp.CoppError as e:
                failure = copp_error(self.name, e)
                break
            T = float(copp.interpolation.s_to_t_topp3(dyn.s, prof)[0])
            history.append(T)
            best = (prof, cost)
            a_lin, b_lin = np.asarray(prof.a, float), np.asarray(prof.b, float)
            if len(history) > 1 and abs(history[-2] - T) <= REL_STOP * T:
                break
        if best is None:
            failure.info["passes"] = 0
            return failure
        prof, cost = best
        converged = len(history) > 1 and abs(history[-2] - history[-1]) <= REL_STOP * history[-1]
        a, b = np.asarray(prof.a, float), np.asarray(prof.b, float)
        sd = np.sqrt(np.maximum(a, 0.0))
        msg = "" if converged else (failure.message if failure else
                                    f"no fixed point after {len(history)} pass(es)")
        return Solution(self.name, "optimal" if converged else "inaccurate", s=dyn.s, sd=sd,
                        sdd=b.copy(), claimed_cost=cost if cost is not None else history[-1],
                        message=msg,
                        info={"passes": len(history), "pass_times": history,
                              "claimed_time": history[-1], "converged": converged,
                              "num_stationary": tuple(prof.num_stationary)})

    def _robot(self, problem, dyn):
        return _robot3(problem, dyn)


class CoppTopp3Socp(_Copp3):
    name = "copp-topp3-socp"
    description = "copp-py TOPP3-SOCP: jerk rows linearised at TOPP2-RA, re-linearised (Clarabel)"
    topp3 = "topp3_socp"


class CoppTopp3Lp(_Copp3):
    name = "copp-topp3-lp"
    description = "copp-py TOPP3-LP: jerk rows linearised at TOPP2-RA, re-linearised (Clarabel)"
    topp3 = "topp3_lp"


class CoppCopp3Socp(_Copp3):
    name = "copp-copp3-socp"
    description = "copp-py COPP3-SOCP, Time + ThermalEnergy objectives, jerk rows re-linearised"
    supports = Supports(mixed_cost=True, final_time=False, jerk_limits=True, boundary_speeds=True)

    def _solve(self, problem, dyn, grid, passes):
        self._kappa, self._tau_max = problem.kappa, problem.tau_max
        return super()._solve(problem, dyn, grid, passes)

    def _robot(self, problem, dyn):
        cb = PathInverseDynamics(problem, dyn) if problem.kappa < 1 else None
        return _robot3(problem, dyn, cb)

    def _problem(self, robot, a_lin, b_lin):
        obj = []
        if self._kappa > 0:
            obj.append(copp.objective.Time(self._kappa))
        if self._kappa < 1:
            obj.append(copp.objective.ThermalEnergy(1 - self._kappa, 1.0 / self._tau_max))
        return copp.solver.copp3_socp.Problem(robot, obj, a_lin, b_linearization=b_lin,
                                              **self._ends)

    def _run(self, pr, robot):
        res = copp.solver.copp3_socp.solve_expert(pr)
        if res.profile is None:
            raise copp.CoppError(f"clarabel: {res.solver_status}")
        return res.profile, (None if res.objective_value is None else float(res.objective_value))
