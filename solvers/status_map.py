"""Backend statuses -> the suite's STATUSES, through one table per backend.

Each adapter keeps its backend's table beside it (CLARABEL_STATUS in socp/common.py, CVXPY_STATUS in
socp_cvxpy, IPOPT_STATUS in socp_casadi, COPP_STATUS / COPP_ERRORS in copp, TOPPRA_STATUS in
phase_plane/toppra.py); tests/test_hostile_input.py enumerates each backend's statuses from the package itself
and checks that every one is in its table.  A raw status no table knows is `failed` -- never
`optimal` -- and the caller's message carries the raw status, so a new upstream status is seen.
"""

from __future__ import annotations

import re


def status_key(raw) -> str:
    """A backend status in one spelling: "AlmostSolved", "ALMOST_SOLVED",
    "ClarabelSolverStatus.ALMOST_SOLVED" and "almost_solved" all give "almostsolved"."""
    return re.sub(r"[^a-z0-9]", "", str(raw).rsplit(".", 1)[-1].lower())


def map_status(table: dict, raw) -> str:
    """The suite's status for `raw` through `table` (keys in any spelling `status_key` reads)."""
    known = {status_key(k): v for k, v in table.items()}
    return known.get(status_key(raw), "failed")


def known(table: dict, raw) -> bool:
    return status_key(raw) in {status_key(k) for k in table}
