"""Verscheure's SOCP built with cvxpy and solved by Clarabel (time and mixed cost J(kappa)).

Cones (all vectorised, so canonicalisation stays cheap at N = 2000):
    c_k^2 <= b_k                      (c = sqrt b, the concave hypograph)
    1 <= d_k (c_k + c_k+1)            (d_k >= 1 / (sqrt b_k + sqrt b_k+1): dt_k = 2 ds_k d_k)
    |u_k|^2 / 2 <= e_k (c_k + c_k+1)  (energy of segment k = 2 ds_k e_k, u at both ends)
written as rotated cones x^2 <= y z  <=>  |(2x, y - z)| <= y + z.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from bench.problem import Problem, Solution
from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.socp_common import OBJECTIVE_SCALE, b_scale, b_upper, cost_from_b, torque_rows


def build(problem: Problem, dyn: PathDynamics):
    """The cvxpy problem and its b variable (in units of `scale`: b = scale * bt)."""
    N = len(dyn.s) - 1
    ds = np.diff(dyn.s)
    Ms, Cs, Gs, Me, Ce, Ge = torque_rows(problem, dyn)
    ub = b_upper(problem, dyn)
    scale = b_scale(ub)
    bt, a = cp.Variable(N + 1), cp.Variable(N)
    c, d = cp.Variable(N + 1), cp.Variable(N)  # c = sqrt(bt), dt_k = 2 ds_k d_k / sqrt(scale)
    b = scale * bt
    sig = c[:-1] + c[1:]
    cons = [bt >= 0, bt <= ub / scale, c >= 0,
            b[1:] - b[:-1] == 2 * cp.multiply(ds, a),
            cp.SOC(bt + 1, cp.vstack([2 * c, bt - 1])),
            cp.SOC(d + sig, cp.vstack([2 * np.ones(N), d - sig]))]
    # u_start[k, i] = Ms[k, i] a_k + Cs[k, i] b_k + Gs[k, i]; likewise at the segment end
    us = cp.multiply(Ms, a[:, None]) + cp.multiply(Cs, b[:-1, None]) + Gs
    ue = cp.multiply(Me, a[:, None]) + cp.multiply(Ce, b[1:, None]) + Ge
    cons += [cp.abs(us) <= 1, cp.abs(ue) <= 1]
    w = 2 * ds / np.sqrt(scale)
    T = w @ d
    obj = problem.kappa * T
    if problem.kappa < 1:
        e = cp.Variable(N)  # energy of segment k = w_k e_k
        u = cp.hstack([us, ue]).T * np.sqrt(0.5)  # (2n, N)
        cons.append(cp.SOC(e + sig, cp.vstack([2 * u, e - sig])))
        obj = obj + (1 - problem.kappa) * (w @ e)
    if problem.tf is not None:
        cons.append(T <= problem.tf)
    return cp.Problem(cp.Minimize(OBJECTIVE_SCALE * obj), cons), bt, scale


class SocpCvxpy(Solver):
    name = "socp-cvxpy"
    family = "socp"
    description = "Verscheure 2009 SOCP in (a, b), modelled in cvxpy, solved by Clarabel"
    supports = Supports(mixed_cost=True, final_time=True)
    params = {"grid": 400}

    def _solve(self, problem: Problem, dyn: PathDynamics, grid) -> Solution:
        prob, bt, scale = build(problem, dyn)
        try:
            prob.solve(solver=cp.CLARABEL)
        except cp.SolverError as e:
            return Solution(self.name, "failed", message=f"clarabel: {e}")
        if prob.status in ("infeasible", "infeasible_inaccurate"):
            return Solution(self.name, "infeasible", message=f"clarabel: {prob.status}")
        if prob.status not in ("optimal", "optimal_inaccurate") or bt.value is None:
            return Solution(self.name, "failed", message=f"clarabel: {prob.status}")
        bv = np.maximum(bt.value * scale, 0.0)
        bv[0] = bv[-1] = 0.0
        J, T = cost_from_b(problem, dyn, bv)
        return Solution(self.name, "optimal", s=dyn.s, sd=np.sqrt(bv), claimed_cost=J,
                        message="" if prob.status == "optimal" else prob.status,
                        info={"solver_objective": float(prob.value) / OBJECTIVE_SCALE, "claimed_time": T})
