"""The same Verscheure problem through casadi: an NLP in (b, c) solved by IPOPT.

casadi's conic interface has no Clarabel plugin here (`casadi.has_conic('clarabel')` is False), so
the convex problem is handed to IPOPT in smooth form: variables b and c = sqrt(b) relaxed to
c^2 <= b (tight at the optimum because the cost falls as c grows), segment time
2 ds / (c_k + c_k+1), energy 2 ds |u_k|^2 / 2 / (c_k + c_k+1), the same scaled torque rows at both
ends of every segment, the same velocity bounds and the same scaling of b and time as the conic
adapters (`common.py`).  Convex, so IPOPT's local optimum is the global one.  IPOPT's
return status goes through IPOPT_STATUS ("Solved_To_Acceptable_Level" is `inaccurate`).
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.base import Backend, Solver, Supports
from solvers.deadline import below_minimum, time_optimal
from solvers.problem import Problem, Solution
from solvers.socp.certify import SOCP_PARAMS, imposed_rows
from solvers.socp.common import cost_from_b
from solvers.socp.conic import b_upper, boundary_b, limit_rows, speed_guess, torque_rows
from solvers.status_map import map_status

ca = Backend("casadi")

# every ApplicationReturnStatus string casadi's IPOPT plugin reports -> the suite's status (the
# test reads them out of libcasadi_nlpsol_ipopt); unknown ones are `failed`
IPOPT_STATUS = {
    "Solve_Succeeded": "optimal",
    "Solved_To_Acceptable_Level": "inaccurate",  # IPOPT's reduced ("acceptable") tolerances
    "Feasible_Point_Found": "failed",  # a feasible point, nothing said about optimality
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_CpuTime_Exceeded": "timeout", "Maximum_WallTime_Exceeded": "timeout",
    **dict.fromkeys((
        "Search_Direction_Becomes_Too_Small", "Diverging_Iterates", "User_Requested_Stop",
        "Maximum_Iterations_Exceeded", "Restoration_Failed", "Error_In_Step_Computation",
        "Not_Enough_Degrees_Of_Freedom", "Invalid_Problem_Definition", "Invalid_Option",
        "Invalid_Number_Detected", "Unrecoverable_Exception", "NonIpopt_Exception_Thrown",
        "Insufficient_Memory", "Internal_Error"), "failed"),
}


class SocpCasadi(Solver):
    name = "socp-casadi"
    backends = ("casadi",)
    family = "socp"
    description = "Verscheure 2009 problem modelled in casadi, solved by IPOPT"
    supports = Supports(mixed_cost=True, final_time=True, boundary_speeds=True)
    params = dict(SOCP_PARAMS)  # a copy each: a class's params are its own
    bytes_per_node = 7.3e4  # measured 58 kB a node with interior=8 (17 kB with 0), +25 %

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, interior, lazy, certify) -> Solution:
        # the interior rows, lazily (socp.interior.solve_lazy), certified or not (socp.certify)
        impose = imposed_rows(problem, dyn, interior, certify=certify, lazy=lazy)
        if problem.tf is not None:  # the time optimum first (solvers/deadline.py)
            fastest = impose(lambda it: self._ipopt(time_optimal(problem), dyn, it))
            verdict = below_minimum(self.name, problem.tf, fastest)
            if verdict is not None or problem.kappa == 1:
                return verdict or fastest
        return impose(lambda it: self._ipopt(problem, dyn, it))

    def _ipopt(self, problem: Problem, dyn: PathDynamics, it=None) -> Solution:
        N = len(dyn.s) - 1
        ds = np.diff(dyn.s)
        ub = b_upper(problem, dyn)
        scale = float(np.median(speed_guess(problem, dyn, ub)[1:-1]))
        opti = ca.Opti()
        bt = opti.variable(N + 1)  # b / scale
        c = opti.variable(N + 1)  # sqrt(bt)
        b = scale * bt
        a = (b[1:] - b[:-1]) / (2 * ds)
        sig = c[:-1] + c[1:]
        w = 2 * ds  # time in units of 1 / sqrt(scale): every term O(1)
        T = ca.sum1(w / sig)
        obj = problem.kappa * T

        def rows(Ms, Cs, Gs, Me, Ce, Ge):  # the rows at each segment's start and end
            r = Ms.shape[1]
            return (ca.repmat(a, 1, r) * Ms + ca.repmat(b[:-1], 1, r) * Cs + Gs,
                    ca.repmat(a, 1, r) * Me + ca.repmat(b[1:], 1, r) * Ce + Ge)

        ws, we = rows(*limit_rows(problem, dyn))  # every limit, scaled to |w| <= 1
        if problem.kappa < 1:
            us, ue = rows(*torque_rows(problem, dyn))  # the energy's u = tau / tau_max
            u2 = 0.5 * (ca.sum2(us**2) + ca.sum2(ue**2))
            obj = obj + (1 - problem.kappa) * ca.sum1(w * u2 / sig)
        opti.minimize(obj)
        # the boundary speeds are fixed by bounds lo = up at both ends (an equality on top of a
        # bound made the constraints degenerate: IPOPT then stopped "acceptable")
        b0, bN = boundary_b(problem)
        lb = np.zeros(N + 1)
        lb[0], lb[-1] = b0 / scale, bN / scale
        opti.subject_to(opti.bounded(lb, bt, ub / scale))
        opti.subject_to(c >= 0)
        opti.subject_to(c[0] == np.sqrt(b0 / scale))
        opti.subject_to(c[N] == np.sqrt(bN / scale))
        opti.subject_to(c**2 <= bt)
        if ws.numel():
            opti.subject_to(opti.bounded(-1, ca.vec(ws), 1))
            opti.subject_to(opti.bounded(-1, ca.vec(we), 1))
        _interior_constraints(opti, it, a, bt, scale)
        if problem.tf is not None:
            opti.subject_to(T / (problem.tf * np.sqrt(scale)) <= 1)
        # start inside: a slow, feasible-looking profile, 10 % of the velocity-limit curve
        guess = 0.01 * np.minimum(ub / scale, 1.0)  # ub = inf where no joint moves
        guess[0], guess[-1] = b0 / scale, bN / scale
        opti.set_initial(bt, guess)
        opti.set_initial(c, np.sqrt(guess))
        opti.solver("ipopt", {"print_time": False},
                    {"print_level": 0, "sb": "yes", "tol": 1e-9, "max_iter": 500})
        try:
            sol = opti.solve()
        except RuntimeError as e:
            raw = opti.stats().get("return_status", str(e))
            kind = map_status(IPOPT_STATUS, raw)
            # a status that would carry an answer cannot here: casadi raised without one
            return Solution(self.name, kind if kind not in ("optimal", "inaccurate") else "failed",
                            message=f"ipopt: {raw}")
        raw = opti.stats().get("return_status", "")
        kind = map_status(IPOPT_STATUS, raw)
        if kind not in ("optimal", "inaccurate"):
            return Solution(self.name, kind, message=f"ipopt: {raw}")
        # the ends as IPOPT left them (to its tolerance): the referee checks them against the problem
        bv = np.maximum(np.asarray(sol.value(bt)).ravel() * scale, 0.0)
        J, Tc = cost_from_b(problem, dyn, bv)
        return Solution(self.name, kind, s=dyn.s, sd=np.sqrt(bv), claimed_cost=J,
                        message="" if kind == "optimal" else f"ipopt: {raw}",
                        info={"solver_objective": float(sol.value(obj)) / np.sqrt(scale),
                              "claimed_time": Tc,
                              "iterations": int(opti.stats().get("iter_count", -1))})


def _interior_constraints(opti, it, a, bt, scale: float) -> None:
    """The limit rows and joint velocities inside every segment (socp_interior.Interior; with lazy
    rows only the points imposed so far): linear in the segment's a and bt."""
    for p in range(0 if it is None else it.phi.shape[1]):  # the rows inside every segment
        on = np.flatnonzero(it.use[:, p]).tolist()  # a peak point only where there is one
        if not on:  # (lazy rows: none imposed at this point yet)
            continue
        ph = ca.DM(it.phi[on, p])
        bp = (1 - ph) * bt[:-1][on] + ph * bt[1:][on]  # s'^2 / scale: linear in s
        r = it.A.shape[2]
        if r:
            wp = ca.repmat(a[on], 1, r) * it.A[on, p] + ca.repmat(scale * bp, 1, r) \
                * it.Bc[on, p] + it.C[on, p]
            if it.sides is None:
                opti.subject_to(opti.bounded(-1, ca.vec(wp), 1))
            else:  # lazy rows: only the sides imposed so far (ca.vec is column-major)
                wv = ca.vec(wp)
                for side, sign in ((0, 1), (1, -1)):
                    sel = np.flatnonzero(it.sides[on, p, :, side].ravel(order="F")).tolist()
                    if sel:
                        opti.subject_to(sign * wv[sel] <= 1)
        ok = np.isfinite(it.ub[on, p]) & (True if it.vel is None else it.vel[on, p])
        fin = np.flatnonzero(ok)
        if fin.size:
            opti.subject_to(bp[fin.tolist()] <= it.ub[on, p][fin] / scale)
