"""Certified rows across a path's knots (solvers.interior_peaks.knot_segments, and the worst-point
search's starts at the knots): a row's curvature jumps at a spline knot, and the chord bound's
margins (second differences of samples within the segment) see a knot only through stencils that
straddle it.  On CSV splines that ring around two near-repeated rows, before the knots were
refined, ra-certified and socp-clarabel (certify) broke an acceleration limit beside a knot: on
the robustness suite's near-repeated-waypoints path by 0.1 % at 100 segments, 0.4 % at 200 and
0.2 % at 300 (the knot in a segment's middle there), and by 1.6e-5 at 100 on the same kind of
path with the rows near its start, where the search zoomed in on the scan's best point beside
one knot and missed the higher peak beside the next.  The referee passed them all, the audit did
not."""

import numpy as np
import pytest

from bench.judge.audit import audit
from bench.judge.referee import judge
from bench.sweep.robustness import CASES
from paths.csv_path import SplinePath
from robots.kinematic import Kinematic
from solvers import get_solver
from solvers.interior_peaks import knot_segments
from solvers.problem import Problem


def _near_repeat(at: int):
    """Three joints through 12 CSV rows, two of them 2.5e-3 of the step apart after row `at`."""
    u = np.linspace(0.0, 1.0, 11)
    pts = np.stack([0.8 * u, 0.5 * np.sin(np.pi * u), 0.3 * u**2], axis=1)
    step = np.linalg.norm(pts[at + 1] - pts[at])
    pts = np.insert(pts, at + 1, pts[at] + 2.5e-3 * step * np.array([0.6, 0.8, 0.0]), axis=0)
    return Problem.make(Kinematic(3), SplinePath("near", pts, space="joint"), vmax=1.0, amax=2.0)


CERTIFIED = [("ra-certified", {}), ("socp-clarabel", {"certify": True})]


@pytest.mark.parametrize("grid", [100, 200, 300])
@pytest.mark.parametrize("solver, params", CERTIFIED)
def test_certified_answers_hold_across_the_knots(solver, params, grid):
    _holds(CASES["near-repeated-waypoints"].problem(), solver, params, grid)


@pytest.mark.parametrize("solver, params", CERTIFIED)
def test_the_search_looks_beside_every_knot(solver, params):
    _holds(_near_repeat(2), solver, params, 100)


def _holds(pr, solver, params, grid):
    sol = get_solver(solver).solve(pr, grid=grid, warmup=False, **params)
    assert sol.status == "optimal", sol.message
    verdict = judge(pr, sol.s, sol.sd)
    assert verdict.feasible and verdict.repair_scale == 1.0
    found = audit(pr, sol.s, sol.sd)
    assert found.worst <= 1 + 1e-7, found


def _problem(knots):
    """A one-joint natural cubic spline through rows at the given s (its knots)."""
    s = np.asarray(knots, float)
    q = np.sin(3 * s)[:, None]
    path = SplinePath("knots", q, s=s, space="joint")
    return Problem.make(Kinematic(1), path, vmax=1.0, amax=1.0)


def test_a_segment_is_flagged_where_a_knot_lies_inside_it():
    grid = np.linspace(0.0, 1.0, 11)  # segments 0.1 wide
    pr = _problem([0.0, 0.314, 0.555, 0.72, 0.7231, 1.0])
    assert np.flatnonzero(knot_segments(pr, grid)).tolist() == [3, 5, 7]
    # a knot on a node (to rounding) is no knot inside a segment
    assert not knot_segments(_problem([0.0, 0.3, 0.6, 1.0]), grid).any()
    # a finer grid: the same knots, in their own segments
    assert np.flatnonzero(knot_segments(pr, np.linspace(0.0, 1.0, 101))).tolist() == [31, 55, 72]


def test_a_path_without_pieces_flags_nothing():
    from paths import get_fixture
    from robots import Delta

    pr = Problem.make(Delta(), get_fixture("arch"))
    assert pr.path.pieces() is None
    assert not knot_segments(pr, np.linspace(0.0, 1.0, 41)).any()


def _tent(G: int):
    """A joint path whose q'' is a tent (smoothed over 1e-3 of a sample step) peaking in the
    middle of a sub-interval of segment G / 2, where q' = 0 and the profile rides the limit: no
    pieces, no bumpy samples (the tent's step is 1.8 % of the peak), so only the margins hold it.
    At MARGIN = 2 both certified solvers broke the acceleration limit there by 0.9 %."""
    from paths.base import FunctionPath

    h = 1 / (8 * G)
    m, c, e = 2 * 0.018 / h, (G // 2 + 3.5 / 8) / G, 1e-3 * h

    def parts(s):
        t = s - c
        R, ash = np.sqrt(t * t + e * e), np.arcsinh(t / e)
        return (t * t / 2 - m / 2 * (R**3 / 3 + e * e * (t * ash - R)),
                t - m / 2 * (t * R + e * e * ash), 1.0 - m * R)

    zero = np.zeros_like
    path = FunctionPath("tent", lambda s: np.stack([parts(s)[0], s, zero(s)], -1),
                        lambda s: np.stack([parts(s)[1], np.ones_like(s), zero(s)], -1),
                        lambda s: np.stack([parts(s)[2], zero(s), zero(s)], -1))
    path.space = "joint"
    return Problem.make(Kinematic(3), path, vmax=[1e3, 1.2, 100.0], amax=[1.0, 100.0, 100.0])


@pytest.mark.parametrize("solver, params", CERTIFIED)
def test_a_kink_in_a_row_between_two_points_holds(solver, params):
    _holds(_tent(100), solver, params, 100)


def test_a_profile_standing_still_on_a_segment_is_never_optimal():
    """220 random-walk CSV rows at 150 segments: ra-certified's greedy pass ends with s' = 0 at
    both nodes of the last segment (its controllable set's top there admits only a stop).  It
    reported that `optimal` with a travel time of 1e298 (a 1e-300 floor under s'_i + s'_i+1);
    an answer must have a finite time or say why not."""
    rng = np.random.default_rng(7)
    rng.normal(size=(8, 3))
    rows = np.cumsum(rng.normal(size=(220, 3)) * 0.05, axis=0)
    pr = Problem.make(Kinematic(3), SplinePath("walk", rows, space="joint"), vmax=1.0, amax=1.0)
    sol = get_solver("ra-certified").solve(pr, grid=150, warmup=False)
    if sol.status == "optimal":
        assert np.all(sol.sd[:-1] + sol.sd[1:] > 0) and np.isfinite(sol.claimed_cost)
        assert sol.claimed_cost < 1e6
    else:
        assert "stops on the segment" in sol.message, sol.message
