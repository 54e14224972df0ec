"""The SOCP family: Verscheure's convex formulation (conic.py builds it, interior.py adds the rows
inside the segments, common.py solves it) behind four adapters.  What another family may use of
it is exported here, and only here (the third-order SOCP builds on the same conic and solve)."""

from solvers.socp.clarabel import clarabel, solve_conic
from solvers.socp.common import CLARABEL_SETTINGS, clarabel_status, cost_from_b, solve_socp
from solvers.socp.conic import Conic, cost_scale

__all__ = ["CLARABEL_SETTINGS", "Conic", "clarabel", "clarabel_status", "cost_from_b", "cost_scale",
           "solve_conic", "solve_socp"]
