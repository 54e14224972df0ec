"""Certified rows across a path's knots (solvers.interior_peaks.narrow_pieces): a row's curvature
jumps at a spline knot, and the chord bound's margins (second differences of samples within the
segment) do not see the far side of a knot near a segment's end.  On the robustness suite's
near-repeated-waypoints CSV path the spline rings, and before the knots were refined ra-certified
and socp-clarabel (certify) broke joint 2's acceleration by 0.1 % at 100 segments and 0.4 % at
200 inside a segment with a knot a fifth of a segment from its end; the referee passed them, the
audit did not."""

import numpy as np
import pytest

from bench.judge.audit import audit
from bench.judge.referee import judge
from bench.sweep.robustness import CASES
from paths.csv_path import SplinePath
from robots.kinematic import Kinematic
from solvers import get_solver
from solvers.interior_peaks import NARROW, narrow_pieces
from solvers.problem import Problem


@pytest.mark.parametrize("grid", [100, 200])
@pytest.mark.parametrize("solver, params", [("ra-certified", {}), ("socp-clarabel", {"certify": True})])
def test_certified_answers_hold_across_the_knots(solver, params, grid):
    pr = CASES["near-repeated-waypoints"].problem()
    sol = get_solver(solver).solve(pr, grid=grid, warmup=False, **params)
    assert sol.status == "optimal", sol.message
    verdict = judge(pr, sol.s, sol.sd)
    assert verdict.feasible and verdict.repair_scale == 1.0
    found = audit(pr, sol.s, sol.sd)
    assert found.worst <= 1 + 1e-6, found


def _problem(knots):
    """A one-joint natural cubic spline through rows at the given s (its knots)."""
    s = np.asarray(knots, float)
    q = np.sin(3 * s)[:, None]
    path = SplinePath("knots", q, s=s, space="joint")
    return Problem.make(Kinematic(1), path, vmax=1.0, amax=1.0)


def test_a_segment_is_flagged_where_a_knot_sits_near_its_end_or_its_neighbour():
    k, grid = 8, np.linspace(0.0, 1.0, 11)  # segments 0.1 wide, sample steps 0.0125
    step = 0.1 / k
    near_end = 0.3 + 0.5 * (NARROW - 1) * step  # inside segment 3, closer than NARROW - 1 steps
    middle = 0.55  # segment 5, in its middle
    pair = (0.72, 0.72 + 0.5 * NARROW * step)  # segment 7, two knots closer than NARROW steps
    pr = _problem([0.0, near_end, middle, *pair, 1.0])
    got = narrow_pieces(pr, grid, k)
    assert np.flatnonzero(got).tolist() == [3, 7]
    # a knot on a node is no knot inside a segment
    assert not narrow_pieces(_problem([0.0, 0.3, 0.6, 1.0]), grid, k).any()


def test_a_path_without_pieces_flags_nothing():
    from paths import get_fixture
    from robots import Delta

    pr = Problem.make(Delta(), get_fixture("arch"))
    assert pr.path.pieces() is None
    assert not narrow_pieces(pr, np.linspace(0.0, 1.0, 41), 8).any()
