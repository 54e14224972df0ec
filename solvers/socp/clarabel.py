"""Verscheure's SOCP written straight to Clarabel's Python API: no modelling layer.

The rows and cones are `conic.build_conic`'s, handed over as they are; `socp-cvxpy` states
the same rows through cvxpy, so the two differ only in the modelling layer's cost.
"""

from __future__ import annotations

import scipy.sparse as sp

from robots.base import PathDynamics
from solvers.base import Backend, Solver, Supports
from solvers.problem import Problem, Solution
from solvers.socp.certify import SOCP_PARAMS
from solvers.socp.common import CLARABEL_SETTINGS, solve_socp

clarabel = Backend("clarabel")


def solve_conic(conic):
    """(raw status, x, objective) of Clarabel on a `Conic`."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for k, v in CLARABEL_SETTINGS.items():
        setattr(settings, k, v)
    cones = [clarabel.ZeroConeT(conic.n_zero)] if conic.n_zero else []
    cones.append(clarabel.NonnegativeConeT(conic.n_nonneg))
    for dim, count in conic.soc_blocks:
        cones += [clarabel.SecondOrderConeT(dim)] * count
    n = len(conic.q)
    P = sp.csc_matrix((n, n))
    sol = clarabel.DefaultSolver(P, conic.q, conic.A, conic.b, cones, settings).solve()
    return str(sol.status), sol.x, sol.obj_val


class SocpClarabel(Solver):
    name = "socp-clarabel"
    backends = ("clarabel",)
    family = "socp"
    description = "Verscheure 2009 SOCP in (a, b), written directly to Clarabel's API"
    supports = Supports(mixed_cost=True, final_time=True, boundary_speeds=True)
    params = dict(SOCP_PARAMS)  # a copy each: a class's params are its own
    bytes_per_node = 6.4e4  # measured 51 kB a node with interior=8 (18 kB with 0), +25 %

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, interior, lazy, certify) -> Solution:
        return solve_socp(self.name, problem, dyn, solve_conic, interior=interior, lazy=lazy,
                          certify=certify)
