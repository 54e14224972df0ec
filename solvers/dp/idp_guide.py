"""idp's optional guide (`guide = "ra"`): at kappa = 1, ra-certified's time-optimal profile on idp's
final grid in place of the coarse grids' passes.

ra-certified solves the time-optimal problem on the same grid with constant s'' per segment and
every limit certified on the whole segment (margins included), more than idp's sweep asks (its
rows at 8 points inside each segment and at the sharp peaks): its profile lies in idp's band, and
a pass that keeps it among its levels can only improve on it.  idp then runs one pass on the
schedule's last coarse grid around it (the coarse answer the refinement measures its loss
against; ra-certified's own answer on that grid is no stand-in, its margins put 1 % of loss at one
corner of adept), and the final grid's passes around it.  Measured (docs/solvers.md): smaller
gaps at kappa = 1 than the band, at more time, ra-certified's solve being 0.2-0.8 of idp's whole
solve; for kappa < 1 the same profile (the fastest motion) seeding the coarsest grid changed the
cost by under 0.002 % at 1.3-2x the time, so below kappa = 1 the guide is not used.
"""

from __future__ import annotations

import time

import numpy as np

from robots.base import PathDynamics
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


def seed(problem: Problem, dyn: PathDynamics, guide: str, clock: dict) -> np.ndarray | None:
    """With `guide` "ra" at kappa = 1, ra-certified's s' at the nodes of dyn (idp's final grid),
    its time in clock["guide"]; else, or without a profile on the same nodes, None."""
    t0 = time.perf_counter()
    got = ra_profile(problem, len(dyn.s) - 1) if guide == "ra" and problem.kappa == 1 else None
    clock["guide"] = time.perf_counter() - t0
    if got is None or len(got[0]) != len(dyn.s) or not np.allclose(got[0], dyn.s, rtol=0, atol=1e-12):
        return None
    return got[1]
