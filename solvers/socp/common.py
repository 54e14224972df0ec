"""What the SOCP adapters share besides the conic (solvers.socp.conic): Clarabel's
settings, the statuses, the solve with its two re-solves, and the cost of a profile from b."""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.deadline import below_minimum, time_optimal
from solvers.problem import Problem, Solution
from solvers.socp.certify import imposed_rows
from solvers.socp.conic import Conic, boundary_b, build_conic, torque_rows
from solvers.socp.interior import Interior
from solvers.status_map import map_status

# Clarabel's settings that matter, in one place (both the direct and the cvxpy adapter use them).
# The duality-gap tolerances are 1e-6, not Clarabel's 1e-8.  The gap is the sum of s_i z_i over a
# barrier of degree ~1e4 at N = 800 (two per cone, one per linear row), so a relative gap of 1e-8
# needs every complementarity product near 1e-12 of the objective -- where the primal residual
# of these problems jumps from 1e-10 to 1e-7 within one iteration.  At 1e-8, 11 of 48 fixture x
# kappa x N problems ended "AlmostSolved" or not depending on rounding; at 1e-6 they stop two
# iterations before that edge.  1e-6 of the cost is far below the 1e-4 that any gap in this suite
# is read at; tests/test_robustness.py perturbs every problem by 1e-9 to show the margin.  An
# answer that meets only Clarabel's reduced tolerances ("AlmostSolved") is `inaccurate`, never
# `optimal`.
CLARABEL_SETTINGS = {
    "tol_gap_abs": 1e-6,  # duality gap, absolute (the objective is O(1) by construction) ...
    "tol_gap_rel": 1e-6,  # ... and relative
    "tol_feas": 1e-8,  # primal / dual residuals (relative): the default
    "max_iter": 200,  # converged problems take 15-40 iterations; a stall ends as `failed`
    "equilibrate_enable": True,  # Ruiz scaling of A on top of ours: rows mix 1/ds and O(1) entries
    # The KKT system's static regularisation, 1e-8 by default: near the optimum some scaled cone
    # entries fall below it and iterative refinement no longer recovers the step, which is where
    # the residual jumped; 1e-10 moved that edge out of reach (deadline set: 92 -> 94 of 94).
    "static_regularization_constant": 1e-10,
}


def cost_from_b(problem: Problem, dyn: PathDynamics, b: np.ndarray) -> tuple[float, float]:
    """(J, T) of the discretised problem for squared speeds b, recomputed from b alone."""
    b = np.maximum(np.asarray(b, float), 0.0)
    b[0], b[-1] = boundary_b(problem)  # the problem's, not the solver's: its J at those ends
    ds = np.diff(dyn.s)
    sq = np.sqrt(b)
    dt = 2 * ds / np.maximum(sq[:-1] + sq[1:], 1e-300)
    T = float(dt.sum())
    if problem.kappa == 1:
        return T, T
    a = np.diff(b) / (2 * ds)
    Ms, Cs, Gs, Me, Ce, Ge = torque_rows(problem, dyn)
    us = Ms * a[:, None] + Cs * b[:-1, None] + Gs
    ue = Me * a[:, None] + Ce * b[1:, None] + Ge
    E = float((dt * 0.5 * ((us**2).sum(1) + (ue**2).sum(1))).sum())
    return problem.kappa * T + (1 - problem.kappa) * E, T


# Every clarabel.SolverStatus member -> the suite's status (tests/test_hostile_input.py walks the
# enum; a status missing here is `failed`, never `optimal`: solvers/status_map.py).
CLARABEL_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "inaccurate",  # only the reduced tolerances were met: judged, never optimal
    "PrimalInfeasible": "infeasible", "AlmostPrimalInfeasible": "infeasible",  # no profile either
    # dual infeasible = unbounded: impossible for a cost >= 0, so numerics; MaxIterations a stall
    "DualInfeasible": "failed", "AlmostDualInfeasible": "failed", "MaxIterations": "failed",
    "MaxTime": "timeout", "NumericalError": "failed", "InsufficientProgress": "failed",
    "CallbackTerminated": "failed", "Unsolved": "failed",
}


def clarabel_status(raw) -> str:
    """The suite's status for a Clarabel outcome (a `clarabel.SolverStatus` or its name)."""
    return map_status(CLARABEL_STATUS, raw)


def solve_socp(name: str, problem: Problem, dyn: PathDynamics, run, *,
               status_of=clarabel_status, interior: int = 0, lazy: bool = True,
               certify: bool = False) -> Solution:
    """Build, solve with `run(conic) -> (raw status, x, objective)`, and read the answer
    (`status_of` maps the raw status through the backend's table); `interior` > 0 imposes every
    limit at that many points inside each segment too (conic.Interior), evaluated once here;
    with `lazy` they enter only where an answer breaks them (socp_interior.solve_lazy: the same
    optimum, usually one solve); with `certify` they hold on the whole segment instead
    (solvers.socp.certify: uniform points, tightened by the chord bound).

    Two things the a-priori scales cannot know, each settled by one more solve:
    - the speed of a kappa < 1 optimum: an energy-optimal motion is 3-6x slower than the
      time-optimal one, so B can be off 10-60x.  An answer that is not `optimal` is solved once
      more, scaled from its own iterate (that re-solve converged on every problem tried).
    - whether a deadline binds.  With kappa < 1 a deadline needs segment times apart from the
      cost: variables that cost nothing and so, where it does not bind, leave a whole face of
      optimal solutions (Clarabel then ended "AlmostSolved" on 20 of 94 deadline problems).  So
      the free problem is solved first: if it meets tf it is the answer (convexity); otherwise the
      deadline binds, prices every segment time, and is solved with it, scaled from the free
      answer sped up to tf.  Should that end short of `optimal`, the deadline is stated once more
      as an equality T = tf (it binds): the two forms stall on different problems (measured on
      the kappa = 0, N = 800 deadline set under 8 perturbations: 2 and 5 of 96, never both).
    """
    impose = imposed_rows(problem, dyn, interior, certify=certify, lazy=lazy)

    def phase(pr, deadline, scale=None):  # one solve, the interior rows entering lazily
        return impose(lambda it: _solve_rescaled(
            name, pr, dyn, run=run, deadline=deadline, scale=scale, status_of=status_of, it=it))

    if problem.tf is not None and problem.kappa == 1:  # solvers/deadline.py
        sol = phase(time_optimal(problem), "none")
        return below_minimum(name, problem.tf, sol) or sol
    two_phase = problem.tf is not None and problem.kappa < 1
    sol = phase(problem, "none" if two_phase else "le")
    if two_phase and sol.has_profile and sol.info["claimed_time"] > problem.tf:
        fastest = phase(time_optimal(problem), "none")
        verdict = below_minimum(name, problem.tf, fastest)
        if verdict is not None or fastest.status != "optimal":
            return verdict or fastest
        speedup = (sol.info["claimed_time"] / problem.tf) ** 2
        free = sol
        sol = phase(problem, "le", _scale_of(free, speedup))
        if sol.status != "optimal":
            sol = phase(problem, "eq", _scale_of(free, speedup))
            sol.info["deadline_as_equality"] = True
        sol.info["deadline_binds"] = True
    return sol


def _scale_of(sol: Solution, speedup: float = 1.0) -> tuple[np.ndarray, float]:
    """(b guess, J0) read off an answer: its own squared speeds, and its cost per second."""
    guess = sol.sd**2 * speedup
    return guess, max(sol.claimed_cost, 1e-300) / max(sol.info["claimed_time"], 1e-300)


def _solve_rescaled(name, problem, dyn, *, run, deadline, scale, status_of=clarabel_status,
                    it: Interior | None = None) -> Solution:
    conic = build_conic(problem, dyn, deadline, scale, it)
    raw, x, obj = run(conic)
    sol = socp_solution(name, problem, dyn, conic=conic, status=status_of(raw), raw=raw, x=x,
                        objective=obj)
    if sol.status != "optimal" and x is not None and np.all(np.isfinite(x)):
        iterate = socp_solution(name, problem, dyn, conic=conic, status="inaccurate", raw=raw, x=x,
                                objective=obj)
        conic = build_conic(problem, dyn, deadline, _scale_of(iterate), it)
        raw, x, obj = run(conic)
        sol = socp_solution(name, problem, dyn, conic=conic, status=status_of(raw), raw=raw, x=x,
                            objective=obj)
        sol.info["rescaled"] = True
    return sol


def socp_solution(name: str, problem: Problem, dyn: PathDynamics, *, conic: Conic, status: str,
                  raw: str, x, objective: float) -> Solution:
    """A Solution from a solver's vector x (b rebuilt, cost recomputed from b, never trusted)."""
    if status not in ("optimal", "inaccurate") or x is None:
        return Solution(name, status, message=f"clarabel: {raw}")
    b = conic.squared_speeds(np.asarray(x, float))
    J, T = cost_from_b(problem, dyn, b)
    return Solution(name, status, s=dyn.s, sd=np.sqrt(b), claimed_cost=J,
                    message="" if status == "optimal" else f"clarabel: {raw}",
                    info={"solver_objective": conic.objective_to_cost(objective), "claimed_time": T})
