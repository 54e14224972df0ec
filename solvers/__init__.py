"""Solver registry.  Adding a solver = one module with a `Solver` subclass + one line here.

The contract sits at the top of the package (problem.py, base.py, feasibility.py, status_map.py);
each family is a subpackage with its shared machinery inside it: dp/, socp/, phase_plane/,
third_order/.  A class is named for its registry name in CamelCase (tests/test_layout.py checks).
The modules import their backends lazily (`solvers.base.Backend`), so importing the registry needs
none of them; `Solver.unavailable()` says which cannot run here and why."""

from __future__ import annotations

from solvers.base import Solver, Supports
from solvers.dp.idp import Idp
from solvers.dp.shin import Shin
from solvers.dp.singh import Singh, SinghAll, SinghModified
from solvers.phase_plane.bobrow import Bobrow
from solvers.phase_plane.copp_ra import CoppRa
from solvers.phase_plane.drake_toppra import DrakeToppra
from solvers.phase_plane.ra_certified import RaCertified
from solvers.phase_plane.toppra import Toppra
from solvers.phase_plane.totg import Totg
from solvers.socp.casadi import SocpCasadi
from solvers.socp.clarabel import SocpClarabel
from solvers.socp.copp_socp import CoppSocp
from solvers.socp.cvxpy import SocpCvxpy
from solvers.third_order.copp3 import CoppCopp3Socp, CoppTopp3Lp, CoppTopp3Socp
from solvers.third_order.ruckig import Ruckig
from solvers.third_order.socp3_clarabel import Socp3Clarabel

REGISTRY: dict[str, type[Solver]] = {
    cls.name: cls
    for cls in (Singh, SinghAll, SinghModified, Shin, Idp, Toppra, SocpCvxpy,
                SocpClarabel, SocpCasadi, CoppRa, CoppSocp, Socp3Clarabel,
                CoppTopp3Socp, CoppTopp3Lp, CoppCopp3Socp, DrakeToppra, RaCertified, Ruckig,
                Totg, Bobrow)
}


def get_solver(name: str) -> Solver:
    try:
        return REGISTRY[name]()
    except KeyError:
        raise ValueError(f"unknown solver {name!r}; valid: {', '.join(REGISTRY)}") from None


__all__ = ["REGISTRY", "Solver", "Supports", "get_solver"]
