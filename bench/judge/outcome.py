"""Whether a judged row gives a robustness case's expected outcome, and if not, how it fails.

A row is correct when its status is the one the case expects, its verified cost lies within the
case's tolerance of the expected cost, and, for an `optimal` answer, the referee needed no repair
(an optimal answer that breaks a limit between nodes is not optimal).  Otherwise one mark says
what went wrong, in this order: the run crashed or timed out, the solver failed or could not take
the problem, it answered a solvable problem with a profile that broke limits, or it gave the wrong
outcome (a wrong status, or a cost off by more than the tolerance).
"""

from __future__ import annotations

import math

MARKS = {"correct": "ok", "wrong outcome": "wrong", "broke limits": "limits", "failed": "failed",
         "crashed": "crashed", "timed out": "timeout", "unsupported": "n/a"}
# a verified cost may undercut a proven closed form only by rounding; a fine-grid reference (an
# upper bound on the optimum, to its own discretisation) by its stated accuracy
BELOW_PROVEN = 1e-6
BELOW_REFERENCE = 2e-3
NO_REPAIR = 1 - 1e-9  # repair_scale at or above this: the profile kept every limit as given


def expected_text(expect: str, cost: float | None, tol: float) -> str:
    """The expected outcome as results.csv states it."""
    if expect == "infeasible":
        return "infeasible"
    if cost is None:
        return f"{expect}: no reference"
    return f"{'closed form' if expect == 'time' else 'reference'} {cost:.6g} +{tol:.3g}"


def outcome(row: dict, expect: str, cost: float | None, tol: float,
            crashed: bool = False) -> tuple[str, bool]:
    """(mark, correct) for a row of a case expecting `expect` ("time", "reference" or
    "infeasible") at `cost` with relative tolerance `tol`."""
    status = row.get("status")
    if crashed:
        return "crashed", False
    if status == "timeout":
        return "timed out", False
    if status == "unsupported":
        return "unsupported", False
    if status == "failed":
        return "failed", False
    if expect == "infeasible":
        return ("correct", True) if status == "infeasible" else ("wrong outcome", False)
    if status != "optimal":  # infeasible or inaccurate on a problem with a known solution
        return "wrong outcome", False
    repair = row.get("repair_scale")
    if not row.get("feasible") or repair is None or not repair >= NO_REPAIR:
        return "broke limits", False
    verified = row.get("cost")
    if cost is None or verified is None or not math.isfinite(verified):
        return "wrong outcome", False
    gap = (verified - cost) / cost
    below = BELOW_PROVEN if expect == "time" else BELOW_REFERENCE
    if not -below <= gap <= tol:
        return "wrong outcome", False
    return "correct", True
