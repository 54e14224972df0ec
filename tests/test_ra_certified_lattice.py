"""Where TOPP-RA's greedy pass is exact and where it is not: the rows' lattice property, and
ra-certified's exact optimum on a velocity-limited arc against a second method on the same rows."""

import numpy as np
import pytest
from numpy.polynomial import chebyshev, polynomial

from bench.sweep.runner import make_problem
from paths.copp_spline import fixture_name
from paths.stress import ProfilePath
from robots import Kinematic
from solvers import get_solver
from solvers.phase_plane.chain_ipm import node_rows, not_a_lattice
from solvers.problem import Problem


def _feasible(al, be, rho, a, b):
    return al * a + be * b <= rho + 1e-12


def test_rows_the_flag_keeps_are_closed_under_the_componentwise_max():
    rng = np.random.default_rng(7)
    al, be = rng.normal(size=2000), rng.normal(size=2000)
    al[:200], be[200:400] = 0.0, 0.0  # rows on one node only
    rho = rng.uniform(0.1, 2.0, 2000)
    flag = not_a_lattice(al, be)
    assert np.array_equal(flag, (al > 0) & (be > 0))
    for k in np.flatnonzero(~flag):
        p = rng.uniform(0, 5, (50, 2))
        p = p[_feasible(al[k], be[k], rho[k], p[:, 0], p[:, 1])]
        for i in range(len(p) - 1):
            hi = np.maximum(p[i], p[i + 1])
            assert _feasible(al[k], be[k], rho[k], *hi)
    for k in np.flatnonzero(flag)[:50]:  # each flagged row has two points whose max breaks it
        a, b = rho[k] / al[k], rho[k] / be[k]
        assert _feasible(al[k], be[k], rho[k], a, 0.0) and _feasible(al[k], be[k], rho[k], 0.0, b)
        assert not _feasible(al[k], be[k], rho[k], a, b)


def test_node_rows_are_the_stage_rows_in_node_variables():
    rng = np.random.default_rng(3)
    P, Q, R = rng.normal(size=(3, 5, 4))
    ds, x = rng.uniform(0.1, 1.0, 5), rng.uniform(0.0, 2.0, 6)
    al, be, rho = node_rows(P, Q, R, ds, np.full(6, 9.0))
    u = np.diff(x) / (2 * ds)
    np.testing.assert_allclose(al[:, :4] * x[:-1, None] + be[:, :4] * x[1:, None],
                               P * x[:-1, None] + Q * u[:, None], rtol=1e-12)
    assert np.all(rho[:, 4:] == 9.0)


def _wiggle():
    """One joint, q'(s) = 1 + T_8(2 s - 1) / 2: the velocity curve 1 / q'^2 between 0.44 and 4,
    four dips, each over a few segments of 24 -- a row without s'' binding on long arcs."""
    dq = chebyshev.cheb2poly([1.0, 0, 0, 0, 0, 0, 0, 0, 0.5])
    in_s = np.zeros(1)
    for k, c in enumerate(dq):
        in_s = polynomial.polyadd(in_s, c * polynomial.polypow([-1.0, 2.0], k))
    q = polynomial.polyint(in_s)
    return ProfilePath("wiggle", [0.0], [([1.0], q[::-1])])


def test_on_a_velocity_limited_arc_it_is_the_socps_optimum_and_the_greedy_pass_is_not():
    problem = Problem.make(Kinematic(1), _wiggle(), vmax=1.0, amax=50.0)
    socp = get_solver("socp-clarabel").solve(problem, warmup=False, grid=24, interior=8,
                                             lazy=False)
    assert socp.status == "optimal", socp.message
    solver = get_solver("ra-certified")
    ours = solver.solve(problem, warmup=False, grid=24, certify=False)
    greedy = solver.solve(problem, warmup=False, grid=24, certify=False, exact=False)
    assert ours.status == greedy.status == "optimal"
    assert ours.claimed_cost == pytest.approx(socp.claimed_cost, rel=1e-5)
    assert ours.info["exact_iterations"] > 0
    # the greedy pass on the same rows zig-zags along the arc: measured 2.5 % slower
    assert greedy.claimed_cost > socp.claimed_cost * (1 + 1e-2)
    assert greedy.claimed_cost == pytest.approx(ours.info["greedy_cost"], rel=1e-12)



@pytest.mark.parametrize("instance", [4, 6])
def test_the_exact_step_holds_where_its_few_rows_do_not_converge(instance):
    # the exact step solves over the rows on the stage polygons' edges; on copp-spline 0:4 the
    # interior-point method's restart after a cut fails on those, and it must then solve over
    # every row instead of keeping the greedy profile, about 1 % slower there (measured: without
    # the fall-back it kept the greedy one); 0:6 converges on the few rows
    problem = make_problem(fixture_name(0, instance), 1.0)
    sol = get_solver("ra-certified").solve(problem, warmup=False, grid=400)
    assert sol.status == "optimal", sol.message
    assert sol.info["exact_iterations"] > 0
    assert sol.claimed_cost < sol.info["greedy_cost"] * (1 - 5e-3)
