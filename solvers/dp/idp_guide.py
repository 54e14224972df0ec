"""idp's optional first guide (`guide = "ra"`): ra-certified's time-optimal profile on idp's final
grid, in place of the coarse grids' passes.

At kappa = 1 ra-certified solves the time-optimal problem on the same grid with constant s'' per
segment and every limit certified on the whole segment (margins included), a subset of what idp's
sweep accepts (its rows at 8 points inside each segment and at the sharp peaks): its profile lies
in idp's band, and the first pass on the final grid, which keeps the guide as a level at every
node, can only improve on it.  For kappa < 1 the same profile (of the problem with kappa = 1,
the fastest admissible motion) seeds the coarsest grid's first pass instead of levels spread over
the whole band.
"""

from __future__ import annotations

import numpy as np

from solvers.phase_plane import RaCertified
from solvers.problem import Problem

GUIDES = ("band", "ra")  # band: pass 0 spreads its levels over [0, top]; ra: as above


def ra_profile(problem: Problem, grid: int):
    """ra-certified's answer on `grid` segments (Problem.grid) as (s, s', its time), or None when
    it has none (infeasible, failed): idp then starts from the band as without a guide."""
    sol = RaCertified().solve(problem, warmup=False, grid=grid)
    if sol.status != "optimal" or sol.sd is None:
        return None
    return np.asarray(sol.s, dtype=float), np.asarray(sol.sd, dtype=float), float(sol.claimed_cost)
