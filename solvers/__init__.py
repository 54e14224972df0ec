"""Solver registry.  Adding a solver = one module with a `Solver` subclass + one line here.

The modules import their backends lazily (`solvers.base.Backend`), so importing the registry needs
none of them; `Solver.unavailable()` says which cannot run here and why."""

from __future__ import annotations

from solvers.base import Solver, Supports
from solvers.copp import CoppRA, CoppSOCP
from solvers.copp3 import CoppCopp3SOCP, CoppTopp3LP, CoppTopp3SOCP
from solvers.idp import IterativeDP
from solvers.shin import ShinDP
from solvers.singh import SinghAll, SinghModified, SinghOriginal
from solvers.socp3_clarabel import SocpThird
from solvers.socp_casadi import SocpCasadi
from solvers.socp_clarabel import SocpClarabel
from solvers.socp_cvxpy import SocpCvxpy
from solvers.topp_ra import ToppraSolver

REGISTRY: dict[str, type[Solver]] = {
    cls.name: cls
    for cls in (SinghOriginal, SinghAll, SinghModified, ShinDP, IterativeDP, ToppraSolver, SocpCvxpy,
                SocpClarabel, SocpCasadi, CoppRA, CoppSOCP, SocpThird,
                CoppTopp3SOCP, CoppTopp3LP, CoppCopp3SOCP)
}


def get_solver(name: str) -> Solver:
    try:
        return REGISTRY[name]()
    except KeyError:
        raise ValueError(f"unknown solver {name!r}; valid: {', '.join(REGISTRY)}") from None


__all__ = ["REGISTRY", "Solver", "Supports", "get_solver"]
