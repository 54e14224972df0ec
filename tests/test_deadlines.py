"""Every SOCP adapter on the deadline grid of issue 8: fixture x kappa x tf x N.

tf runs over {0.3, 0.6, 0.9, 1.5, 3, 1e3} x T_free(kappa), the free optimum's time.  Below the time
optimum T_min (copp's TOPP2-RA on the same grid, an independent peer) the answer must be
`infeasible`; from 1.02 T_min up it must be `optimal`, feasible for the referee, on time, and on
time *exactly* where the deadline binds (a convex cost falls as the motion slows towards T_free).
Every case is solved a second time with the dynamics perturbed by 1e-9 and the limits by 1e-12
(issue 8's test of "passes on every machine"): no status may change, no cost move by 1e-6.
"""

import warnings

import pytest
from perturb import assert_same_outcome, perturbed_problem

from bench.judge.row import solve_and_judge
from paths import get_fixture
from solvers.problem import Problem

FIXTURES = ["line", "arch", "spring", "adept"]
FACTORS = [0.3, 0.6, 0.9, 1.5, 3.0, 1e3]
SOLVERS = ["socp-clarabel", "socp-cvxpy", "socp-casadi"]
# adept's corner arcs at N = 200: the deadline-bound profile breaks a torque limit between nodes
# by 0.5 % (every adapter alike: the discretisation imposes s'' at segment ends only); N = 800
# resolves it.  There the referee's repair is asserted small instead of absent.
BETWEEN_NODES = {("adept", 0.5, 0.9, 200)}


@pytest.fixture(scope="module")
def times(robot):
    cache = {}

    def get(fixture, kappa, grid):
        key = (fixture, kappa, grid)
        if key not in cache:
            pr = Problem.make(robot, get_fixture(fixture), kappa=kappa)
            solver = "copp-ra" if kappa == 1 else "socp-casadi"
            row, _ = solve_and_judge(pr, solver, fixture, grid=grid, warmup=False)
            assert row["status"] == "optimal", row
            cache[key] = row["travel_time"]
        return cache[key]

    return get


def deadline_cases():
    return [(fx, kappa, f, grid) for grid in (200, 800) for fx in FIXTURES for kappa in (0.0, 0.5)
            for f in FACTORS]


@pytest.mark.parametrize("fixture, kappa, factor, grid", deadline_cases(),
                         ids=[f"{fx}-k{k:g}-x{f:g}-N{g}" for fx, k, f, g in deadline_cases()])
def test_every_socp_meets_every_deadline(robot, times, fixture, kappa, factor, grid):
    t_min, t_free = times(fixture, 1.0, grid), times(fixture, kappa, grid)
    tf = factor * t_free
    if t_min <= tf < 1.02 * t_min:
        pytest.skip(f"tf = {tf:.5g} s is within 2 % above the time optimum {t_min:.5g} s (N = {grid}): "
                    "the admissible profiles are a sliver around the time optimum, where this "
                    "test claims no status")
    pr = Problem.make(robot, get_fixture(fixture), kappa=kappa, tf=tf)
    for solver in SOLVERS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cvxpy's own 'inaccurate' warning: the status says it
            row, _ = solve_and_judge(pr, solver, fixture, grid=grid, warmup=False)
            again, _ = solve_and_judge(perturbed_problem(pr), solver, fixture, grid=grid,
                                       warmup=False)
        assert_same_outcome(row, again)
        if tf < t_min:
            assert row["status"] == "infeasible", (solver, row["status"], row["message"])
            continue
        assert row["status"] == "optimal", (solver, row["message"])
        if (fixture, kappa, factor, grid) in BETWEEN_NODES:
            assert row["repair_scale"] >= 0.995, (solver, row["message"])
        else:
            assert row["feasible"], (solver, row["message"])
        assert row["travel_time"] <= tf * (1 + 1e-6), solver
        if tf < t_free * (1 - 1e-3):  # binding: the optimum spends exactly the time allowed
            assert row["travel_time"] == pytest.approx(tf, rel=1e-4), solver


def test_copp_socp_declares_it_takes_no_deadline(robot):
    pr = Problem.make(robot, get_fixture("arch"), kappa=0.5, tf=1.0)
    row, _ = solve_and_judge(pr, "copp-socp", "arch", grid=100, warmup=False)
    assert row["status"] == "unsupported" and "final time" in row["message"]
