"""Shin & McKay 1986: dynamic programming over the path parameter (s, s').

Speed grid: Nv levels uniform in s' from 0 to the largest speed the joint velocity limits allow
anywhere on the path.  Uniform in s' (not s'^2) so that the first level is reachable from rest with
a finite acceleration; levels above the velocity-limit curve at a node are inadmissible there.
All joints' torque and velocity limits are checked on every transition; any J(kappa).
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.dp.core import bellman
from solvers.problem import Problem, Solution

# The speed grid's top where no velocity limit is finite at any node, i.e. where q' = 0 along the
# whole path (velocity_bound is infinite where a joint does not move): no joint moves, so the
# levels' top bounds nothing physical and any value gives the same answer.
NO_MOTION_TOP = 10.0


class Shin(Solver):
    name = "shin"
    family = "dp"
    description = "Shin & McKay 1986 DP over (s, s'), constant s'' per segment"
    supports = Supports(mixed_cost=True, final_time=False, boundary_speeds=True)
    params = {"grid": 80, "nv": 80, "check": "interior"}
    bytes_per_cell = 120

    def _solve(self, problem: Problem, dyn: PathDynamics, *, grid: int, nv: int,
               check: str = "interior") -> Solution:
        vlc = problem.speed_limit(dyn)
        top = float(np.max(vlc[np.isfinite(vlc)])) if np.isfinite(vlc).any() else NO_MOTION_TOP
        lv = np.linspace(0.0, top, nv)
        levels = np.broadcast_to(lv, (grid + 1, nv))
        valid = levels <= vlc[:, None] * (1 + 1e-12)
        info = {"speed_levels_max": top}  # and the sweep's counts (transitions, interior checks)
        cost, sd = bellman(problem, dyn, levels=levels, valid=valid, check=check, stats=info)
        if sd is None:
            return Solution(self.name, "infeasible", message="no admissible path through the grid",
                            info=info)
        return Solution(self.name, "optimal", s=dyn.s, sd=sd, claimed_cost=cost,
                        info=info)
