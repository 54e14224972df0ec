"""`certify=True` of the SOCPs: the chord bound (solvers.chord_bound) against dense evaluation,
the same rows as ra-certified's, and answers the referee's dense audit passes where the rows at the
referee's points alone are repaired."""

import tempfile
from pathlib import Path

import numpy as np
import pytest

from bench.judge.audit import audit
from bench.judge.referee import judge
from bench.sweep.robustness import _A3, _DQ3, _V3, CASES
from paths import get_fixture
from paths.csv_path import read_path_csv, write_path_csv
from paths.stress import out_and_back, straight
from robots import Kinematic, get_robot
from solvers import chord_bound, get_solver
from solvers.chord_bound import chord_margins, uniform_fractions
from solvers.phase_plane import ra_certified
from solvers.problem import Problem
from solvers.socp.certify import certified_points
from solvers.socp.interior import interior_excess
from solvers.worst_point import worst_points

K = 8
TAU = np.linspace(0.0, 1.0, 513)


def _chord_gap(f, k=K, factor=1.0):
    """Per sub-interval j (k of them) the largest of |f - its chord| - factor * what the margins
    allow there, the margins at its two ends interpolated (what imposing f_j + m_j <= 1 at every
    point guarantees)."""
    fs = f(uniform_fractions(k))
    m = chord_margins(fs[None, :], k)[0]
    x = (np.arange(k)[:, None] + TAU) / k
    dev = np.abs(f(x.ravel()).reshape(k, -1) - ((1 - TAU) * fs[:-1, None] + TAU * fs[1:, None]))
    return (dev - factor * ((1 - TAU) * m[:-1, None] + TAU * m[1:, None])).max(axis=1)


def _sines(rng, top):
    om, ph, amp = rng.uniform(0, top, 4), rng.uniform(0, 2 * np.pi, 4), rng.normal(size=4)
    return lambda x: (amp * np.sin(np.outer(x, om) + ph)).sum(axis=1)


@pytest.mark.parametrize("seed", range(4))
def test_the_chord_bound_holds_on_random_smooth_rows(seed):
    # rows smooth on the scale of a segment: sums of sines with up to one wavelength a segment
    # (omega <= 2 pi on it), and cubics.  Inside the segment the bound holds; on its first and
    # last sub-interval the margin takes its neighbour's second difference (no sample beyond the
    # node) and |f''| may grow past it: measured up to 1.27 x the margin on 96 000 such rows, so
    # there the test holds it to 1.5 x (docs/solvers.md states it)
    rng = np.random.default_rng(seed)
    for _ in range(300):
        for f in (_sines(rng, 2 * np.pi), np.poly1d(rng.normal(size=4))):
            gap = _chord_gap(f)
            assert gap[1:-1].max() <= 1e-14
            assert _chord_gap(f, factor=1.5)[[0, -1]].max() <= 1e-14


def test_the_chord_bound_check_sees_a_bump_the_samples_miss():
    # a bump narrower than the points' spacing, centred between two: the margins do not bound it
    # (which is why a bumpy segment is refined at the profile's worst point instead)
    bump = lambda x: np.exp(-(((x - 1.5 / K) / 0.01) ** 2))  # noqa: E731
    assert _chord_gap(bump).max() > 0.5


def test_a_quadratic_gets_margin_times_its_bow():
    f = np.poly1d([3.0, -1.0, 0.5])  # f'' = 6: the bow over 1 / K is 6 / (8 K^2)
    m = chord_margins(f(uniform_fractions(K))[None, :], K)[0]
    assert np.allclose(m, chord_bound.MARGIN * 6 / (8 * K**2), rtol=1e-12)


@pytest.mark.parametrize("at", [0.5, 0.3, 0.1])
@pytest.mark.parametrize("j", [2, 4])
def test_a_kink_anywhere_in_a_sub_interval_is_bounded(j, at):
    """A row with one slope kink (its f'' a point mass, as a cubic spline's rows have at a knot
    and a smoothed tent in q'' gives) between two points j / K apart: the bow is at most a
    quarter of the slope's jump times the step, and the margins hold it wherever the kink sits.
    At MARGIN = 2 a kink in a sub-interval's middle bowed twice past them."""
    c = (j + at) / K
    f = lambda x: 0.3 * x + np.abs(np.asarray(x) - c)  # noqa: E731
    assert _chord_gap(f)[j] <= 1e-12
    if at == 0.5:  # in the middle the bound is tight: MARGIN = 4 is the least that holds it
        assert _chord_gap(f, factor=0.99)[j] > 0


def test_both_families_take_the_same_margin_function():
    # ra-certified imports solvers.chord_bound's function and keeps no copy of its own
    rng = np.random.default_rng(1)
    f = rng.normal(size=(50, K + 1, 3))
    theirs = ra_certified.chord_margins
    assert theirs is chord_margins and not hasattr(ra_certified, "_margins")
    assert ra_certified.MARGIN == chord_bound.MARGIN
    np.testing.assert_array_equal(theirs(f, K), chord_margins(f, K))


def test_both_families_search_the_same_worst_point():
    # ra-certified's refinement and the SOCPs' are one function (solvers.worst_point), and it
    # finds the worst point of a profile on a turning point
    problem = CASES["delta-turning-point"].problem()
    dyn = problem.dynamics(np.linspace(0.0, 1.0, 401))
    x = np.random.default_rng(0).uniform(1.5, 15.0, 401)  # ratios 0.3-1: near the limits
    segs = np.arange(190, 210)
    assert ra_certified.worst_points is worst_points
    theirs, ours = ra_certified.worst_points(problem, dyn, x, segs), worst_points(problem, dyn, x, segs)
    np.testing.assert_array_equal(theirs[0], ours[0])
    np.testing.assert_array_equal(theirs[1], ours[1])
    # and it is the worst point: no point of a dense scan is worse
    sig = np.linspace(1 / 257, 256 / 257, 4000)  # where the search looks (the nodes are imposed)
    d = problem.dynamics((dyn.s[segs, None] + sig * np.diff(dyn.s)[segs, None]).ravel())
    u = (x[segs + 1] - x[segs]) / (2 * np.diff(dyn.s)[segs])
    y = (x[segs, None] + 2 * sig * (np.diff(dyn.s)[segs] * u)[:, None]).ravel()
    rows = problem.limit_rows(d)
    dense = np.maximum(
        (np.abs(rows.a * np.repeat(u, len(sig))[:, None] + rows.b * y[:, None] + rows.c)
         / rows.h).max(axis=1),
        problem.velocity_ratio(d.dq * np.sqrt(y)[:, None]).max(axis=1)).reshape(len(segs), -1)
    assert np.all(ours[1] >= dense.max(axis=1) * (1 - 1e-9))


@pytest.mark.parametrize("fixture", ["arch", "spring"])
def test_the_socp_rows_are_ra_certifieds_rows(fixture):
    """At every stage and uniform point, the certified SOCP rows and ra-certified's half-planes
    break by the same amount at any (x, u): the same guarantee, the same margin."""
    problem = Problem.make(get_robot("delta"), get_fixture(fixture))
    N = 60
    dyn = problem.dynamics(np.linspace(0.0, 1.0, N + 1))
    b = get_solver("socp-clarabel").solve(problem, warmup=False, grid=N, interior=0).sd ** 2
    b = b * np.random.default_rng(2).uniform(0.7, 1.1, N + 1)  # off the optimum: rows break
    it, (refined, bumpy) = certified_points(problem, dyn, K)
    ours = interior_excess(it, dyn.s, b)[:, :K + 1]
    smooth = np.setdiff1d(np.arange(N), refined[bumpy])  # bumpy segments: exact rows, refinement
    assert len(smooth) >= N - 2
    pts = ra_certified.sample_points(problem, dyn, K, True)
    P, Q, R, _, ds, _, what, _ = ra_certified.stage_rows(problem, dyn, pts)
    x, u = b[:-1], np.diff(b) / (2 * ds)
    # ra-certified states each row with SLACK on R (a state on a limit is allowed)
    gap = P * x[:, None] + Q * u[:, None] - (R - ra_certified.SLACK)
    for j in range(K + 1):
        cols = [i for i, w in enumerate(what) if w[0] in ("row", "velocity") and w[2] == j]
        np.testing.assert_allclose(gap[smooth][:, cols].max(axis=1), ours[smooth, j], rtol=1e-9,
                                   atol=1e-12)


def _out_and_back_csv(rows: int) -> Problem:
    """The cusp of the robustness suite (three joints out and back along one line) given as a
    joint-space CSV of `rows` rows: the spline reverses over ~1e-3 of s, beside a node."""
    pts = out_and_back("c", _DQ3).evaluate(np.linspace(0.0, 1.0, rows))[0]
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "out-and-back.csv"
        write_path_csv(f, pts, space="joint")
        path = read_path_csv(f)
    return Problem.make(Kinematic(3), path, vmax=_V3, amax=_A3)


@pytest.mark.parametrize("rows, grid", [(41, 100), (41, 400), (21, 400)])
def test_the_out_and_back_csv_holds_between_nodes_only_certified(rows, grid):
    problem = _out_and_back_csv(rows)
    socp = get_solver("socp-clarabel")
    plain = socp.solve(problem, warmup=False, grid=grid, certify=False)
    sure = socp.solve(problem, warmup=False, grid=grid, certify=True)
    assert plain.status == sure.status == "optimal"
    vp, vs = judge(problem, plain.s, plain.sd), judge(problem, sure.s, sure.sd)
    # at the referee's points only: the rows break between them (by 2-10 % here)
    assert vp.repair_scale < 1 - 1e-3 or not audit(problem, plain.s, plain.sd).within
    assert vs.feasible and vs.repair_scale == 1.0
    assert audit(problem, sure.s, sure.sd).within
    # a motion that holds its limits everywhere: never faster than the repaired one by much more
    # than what the repair gave away
    assert vs.travel_time <= vp.repaired_time * (1 + 1e-6)


@pytest.mark.parametrize("robot, fixture", [("delta", "arch"), ("delta", "adept"),
                                            ("ur5", "ur5-reach")])
@pytest.mark.parametrize("kappa", [1.0, 0.5])
def test_certify_costs_a_little_more_never_less(robot, fixture, kappa):
    problem = Problem.make(get_robot(robot), get_fixture(fixture), kappa=kappa)
    socp = get_solver("socp-clarabel")
    plain = socp.solve(problem, warmup=False, grid=100, certify=False)
    sure = socp.solve(problem, warmup=False, grid=100, certify=True)
    assert plain.status == sure.status == "optimal"
    # the certified rows hold at the referee's points too: a smaller feasible set (to the
    # solver's 1e-6 gap), tightened by margins of ~(ds)^2 r''/256: measured +7e-6 to +7e-5 at N = 100
    assert sure.claimed_cost >= plain.claimed_cost * (1 - 1e-6)
    assert sure.claimed_cost <= plain.claimed_cost * (1 + 5e-4)


def test_the_three_socps_certify_alike():
    # the same certified rows through Clarabel direct, cvxpy and casadi/IPOPT: one optimum, each
    # passing the audit where the referee's points alone are repaired (scale 0.909 here)
    problem = _out_and_back_csv(41)
    costs = []
    for name in ("socp-clarabel", "socp-cvxpy", "socp-casadi"):
        sol = get_solver(name).solve(problem, warmup=False, grid=100, certify=True)
        assert sol.status == "optimal", (name, sol.message)
        v = judge(problem, sol.s, sol.sd)
        assert v.feasible and v.repair_scale == 1.0, name
        assert audit(problem, sol.s, sol.sd).within, name
        costs.append(v.verified_cost)
    assert costs[1] == pytest.approx(costs[0], rel=1e-6)
    assert costs[2] == pytest.approx(costs[0], rel=1e-6)


@pytest.mark.parametrize("name", ["socp-clarabel", "socp-cvxpy", "socp-casadi", "ra-certified"])
def test_certify_with_one_point_is_refused_as_bad_input(name):
    solver = get_solver(name)
    with pytest.raises(ValueError, match="certify needs interior >= 2"):
        solver.check_params({"interior": 1, "certify": True})
    assert solver.check_params({"interior": 1, "certify": False})["interior"] == 1


@pytest.mark.parametrize("v0, v1", [(0.0, 0.0), (0.5, 0.0), (1.0, 0.5)])
def test_certified_rows_keep_the_trapezoid_closed_form(v0, v1):
    # q = 2 s, |q'| <= 2, |q''| <= 4: V = 1, A = 2, switches on nodes of 400 segments; v0 = 1 starts
    # right on the velocity limit (the path's ends are imposed without margin)
    problem = Problem.make(Kinematic(1), straight("line", [2.0]), vmax=2.0, amax=4.0,
                           sd_start=v0, sd_end=v1)
    sol = get_solver("socp-clarabel").solve(problem, warmup=False, grid=400, certify=True)
    assert sol.status == "optimal", sol.message
    d0, d1 = (1 - v0 * v0) / 4, (1 - v1 * v1) / 4  # the distances to reach V = 1 at A = 2
    closed = (1 - v0) / 2 + (1 - v1) / 2 + (1 - d0 - d1)
    assert sol.claimed_cost == pytest.approx(closed, rel=1e-6)
    v = judge(problem, sol.s, sol.sd)
    assert v.feasible and v.repair_scale == 1.0
    assert audit(problem, sol.s, sol.sd).within
