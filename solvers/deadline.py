"""A deadline below the minimum time is `infeasible`, settled by the time-optimal solve first.

Stated as a constraint, a deadline no motion can meet left the interior-point solvers stalling
(Clarabel "InsufficientProgress" at tf = 0.05 s, failures of cvxpy and IPOPT at tf = 1e-300):
`failed`, where the answer is known.  So the time-optimal problem without the deadline is solved
first: its time T_min is exact on the solver's grid; tf < T_min is infeasible with the reason,
and for kappa = 1 a T_min <= tf makes that answer the optimum itself (it meets the deadline).
"""

from __future__ import annotations

from dataclasses import replace

from solvers.problem import Problem, Solution


def below_minimum(name: str, tf: float, fastest: Solution) -> Solution | None:
    """`infeasible` if the time optimum `fastest` (an answer with info["claimed_time"]) is slower
    than tf; its own non-answer if it has none; None if tf can be met."""
    if fastest.status not in ("optimal", "inaccurate") or not fastest.has_profile:
        return fastest
    t_min = fastest.info.get("claimed_time", fastest.claimed_cost)
    if t_min > tf:
        return Solution(name, "infeasible", message=f"deadline tf = {tf:.6g} s is below the minimum "
                        f"time: the minimum time is {t_min:.6g} s on this grid")
    return None


def time_optimal(problem: Problem) -> Problem:
    """The same path and limits, kappa = 1 and no deadline."""
    return replace(problem, kappa=1.0, tf=None)
