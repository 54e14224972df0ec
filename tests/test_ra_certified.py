"""ra-certified against closed forms, a second method on the same rows, and the referee's audit."""

import numpy as np
import pytest

from bench.judge.audit import audit
from bench.judge.referee import judge
from bench.sweep.robustness import CASES
from paths import get_fixture
from paths.stress import ProfilePath, straight
from robots import Delta, Kinematic
from solvers import get_solver
from solvers.phase_plane.ra_certified import sample_points, stage_rows
from solvers.problem import Problem


def _solve(problem, **params):
    sol = get_solver("ra-certified").solve(problem, warmup=False, **params)
    assert sol.status == "optimal", sol.message
    return sol


def _trapezoid(V, A, v0, v1):
    """Least time over s in [0, 1] from s' = v0 to s' = v1 with s' <= V and |s''| <= A."""
    d0, d1 = (V * V - v0 * v0) / (2 * A), (V * V - v1 * v1) / (2 * A)
    if d0 + d1 <= 1:
        return (V - v0) / A + (V - v1) / A + (1 - d0 - d1) / V
    top = np.sqrt(A + 0.5 * (v0 * v0 + v1 * v1))
    return (top - v0) / A + (top - v1) / A


@pytest.mark.parametrize("v0, v1", [(0.0, 0.0), (0.5, 0.5), (0.5, 0.0)])
@pytest.mark.parametrize("certify", [True, False])
def test_the_trapezoid_closed_form_on_a_one_joint_line(v0, v1, certify):
    # q = 2 s, |q'| <= 2, |q''| <= 4: V = 1, A = 2; the switches fall on nodes of 400 segments
    # (s = 0.25, 0.1875), where the constant-s'' profile is the closed form itself
    problem = Problem.make(Kinematic(1), straight("line", [2.0]), vmax=2.0, amax=4.0,
                           sd_start=v0, sd_end=v1)
    sol = _solve(problem, grid=400, certify=certify)
    assert sol.claimed_cost == pytest.approx(_trapezoid(1.0, 2.0, v0, v1), rel=1e-9)
    v = judge(problem, sol.s, sol.sd)
    assert v.feasible and v.travel_time == pytest.approx(sol.claimed_cost, rel=1e-12)
    assert audit(problem, sol.s, sol.sd).within


def test_the_cusp_is_never_faster_than_its_closed_form_and_close_to_it():
    case = CASES["cusp"]
    problem = case.problem()
    sol = _solve(problem, grid=400)
    v = judge(problem, sol.s, sol.sd)
    assert v.feasible and v.repair_scale == 1.0
    # limits that hold at every s make a real motion: it cannot beat the continuous optimum
    assert case.time * (1 - 1e-9) <= v.travel_time <= case.time * (1 + 0.01)
    assert audit(problem, sol.s, sol.sd).within


@pytest.mark.parametrize("fixture", ["arch", "spring"])
def test_without_interior_rows_it_is_copp_ra_node_for_node(fixture):
    """interior=0, exact=false: the node rows with each segment's s'' at both of its ends
    (TOPP-RA's interpolation discretisation) and the greedy pass, which is what copp's TOPP2-RA
    solves.  With the exact optimum over the same rows it can only be faster."""
    problem = Problem.make(Delta(), get_fixture(fixture))
    ours = _solve(problem, grid=400, interior=0, exact=False)
    copp = get_solver("copp-ra").solve(problem, warmup=False, grid=400)
    if copp.status != "optimal":
        pytest.skip(f"copp-ra: {copp.status} {copp.message}")
    b0, b1 = ours.sd**2, copp.sd**2
    np.testing.assert_allclose(b0, b1, rtol=1e-8, atol=1e-8 * b1.max())
    best = _solve(problem, grid=400, interior=0)
    assert best.claimed_cost <= copp.claimed_cost * (1 + 1e-9)


def test_with_interior_rows_it_meets_socp_clarabel_on_the_same_rows():
    """certify=False imposes socp-clarabel's interior=8 rows.  The SOCP's optimum keeps every one
    of them (the same feasible set): the two optima agree to the SOCP's tolerance."""
    problem = Problem.make(Delta(), get_fixture("arch"))
    ours = _solve(problem, grid=400, certify=False)
    socp = get_solver("socp-clarabel").solve(problem, warmup=False, grid=400, lazy=False,
                                             certify=False)
    assert socp.status == "optimal"
    dyn = problem.node_dynamics(ours.s)
    P, Q, R, _, ds, *_ = stage_rows(problem, dyn, sample_points(problem, dyn, 8, False))
    x = socp.sd**2
    excess = P * x[:-1, None] + Q * (np.diff(x) / (2 * ds))[:, None] - R
    assert excess.max() <= 1e-7
    assert ours.claimed_cost == pytest.approx(socp.claimed_cost, rel=1e-6)


def test_removing_the_interior_rows_shows_on_sparse_10():
    case = CASES["sparse-10"]
    problem = case.problem()
    full = _solve(problem, grid=case.grid)
    v = judge(problem, full.s, full.sd)
    assert v.feasible and v.repair_scale == 1.0
    assert audit(problem, full.s, full.sd).within
    bare = _solve(problem, grid=case.grid, interior=0)
    assert judge(problem, bare.s, bare.sd).repair_scale < 1 - 1e-3


@pytest.mark.parametrize("name", ["sparse-20", "delta-turning-point", "sharp-corner"])
def test_certified_answers_pass_the_audit(name):
    case = CASES[name]
    problem = case.problem()
    sol = _solve(problem, grid=case.grid or 400)
    v = judge(problem, sol.s, sol.sd)
    assert v.feasible and v.repair_scale == 1.0
    a = audit(problem, sol.s, sol.sd)
    assert a.within, a


def test_an_empty_controllable_set_says_where_and_why():
    # q' = 1 + 8 s (1 - s): the velocity curve dips to 1/3 at s = 1/2, and from there an
    # acceleration limit of 0.5 cannot reach s' = 1 at the end (the precheck does not see it)
    path = ProfilePath("dip", [0.0], [([1.0], [-8 / 3, 4.0, 1.0, 0.0])])
    problem = Problem.make(Kinematic(1), path, vmax=1.0, amax=0.5, sd_end=1.0)
    sol = get_solver("ra-certified").solve(problem, warmup=False, grid=100)
    assert sol.status == "infeasible"
    assert "controllable set is empty at s = " in sol.message
    assert 0.4 < sol.info["empty_at"] < 1.0
    assert "acceleration" in sol.message or "velocity" in sol.message


def test_kappa_below_one_is_unsupported():
    problem = Problem.make(Delta(), get_fixture("arch"), kappa=0.5)
    assert get_solver("ra-certified").solve(problem, warmup=False).status == "unsupported"


def test_a_spline_at_rest_at_both_ends_is_certified_and_beats_copp_ras_repair():
    """copp's random splines stop with q' = 0 at both ends: the velocity curve is unbounded
    there (a box far from the answer, which once cost the polygons their precision)."""
    from bench.sweep.runner import make_problem
    from paths.copp_spline import fixture_name

    name = fixture_name(0, 0)
    problem = make_problem(name, 1.0)
    sol = _solve(problem, grid=400)
    v = judge(problem, sol.s, sol.sd)
    assert v.feasible and v.repair_scale == 1.0 and audit(problem, sol.s, sol.sd).within
    copp = get_solver("copp-ra").solve(problem, warmup=False, grid=400)
    if copp.status == "optimal":
        assert v.verified_cost < judge(problem, copp.s, copp.sd).verified_cost
