"""ra-certified on a cusp right beside a node: the out-and-back joint CSV path, whose spline
reverses over ~1e-3 of s.  Its rows' samples inside a segment lie on a smooth curve; only with the
node's samples does the segment show as bumpy, and only refining it at the profile's worst point
keeps the answer within limits between nodes (before: the referee repaired it, scale 0.823)."""

import pytest
from test_socp_certify import _out_and_back_csv

from bench.judge.row import solve_and_judge


@pytest.mark.parametrize("rows, grid", [(41, 100), (81, 400), (41, 400)])
def test_the_out_and_back_csv_passes_the_referee_and_the_audit(rows, grid):
    problem = _out_and_back_csv(rows)
    row, sol = solve_and_judge(problem, "ra-certified", "out-and-back-csv", warmup=False,
                               audit=True, grid=grid)
    assert row["status"] == "optimal", row["message"]
    assert row["repair_scale"] == 1.0
    assert row["audit_within"], (row["audit_ratio"], row["audit_what"], row["audit_at"])


@pytest.mark.parametrize("rows, grid", [(41, 100), (81, 400)])
def test_the_cusp_beside_a_node_is_refined(rows, grid):
    # the segments beside the cusp are found among the nodes' samples, and refined
    problem = _out_and_back_csv(rows)
    _, sol = solve_and_judge(problem, "ra-certified", "out-and-back-csv", warmup=False, grid=grid)
    assert sol.info["refine_rounds"] > 0
