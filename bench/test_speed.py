"""Side-by-side speed of the solvers in one run (pytest-benchmark): `make bench-speed`.

Not part of `make test`: timings are measured and compared as ratios, never asserted in a unit test.
The issue's target: singh-modified and shin at 80 x 80 on `arch` within 2x of the toppra adapter at
N = 80 (and <= 10 ms); the path dynamics at N = 400 in a few milliseconds.
"""

import pytest

from bench.problem import Problem
from paths import get_fixture
from robots import Delta
from solvers import get_solver

CASES = [("singh-modified", {"grid": 80, "nv": 80}), ("shin", {"grid": 80, "nv": 80}),
         ("singh-all", {"grid": 80, "nv": 80}), ("toppra", {"grid": 80}),
         ("copp-ra", {"grid": 80}), ("socp-cvxpy", {"grid": 80}), ("socp-casadi", {"grid": 80}),
         ("copp-socp", {"grid": 80}), ("socp-clarabel", {"grid": 80}), ("toppra", {"grid": 400}),
         ("copp-ra", {"grid": 400}), ("socp-cvxpy", {"grid": 400}), ("socp-clarabel", {"grid": 400}),
         ("copp-socp", {"grid": 400}), ("socp-clarabel", {"grid": 1600}),
         ("socp-cvxpy", {"grid": 1600}), ("copp-socp", {"grid": 1600})]


# the SOCPs again on the mixed cost, where the energy cones make the problem larger
MIXED = [(n, {"grid": g}) for g in (400, 1600) for n in ("socp-clarabel", "socp-cvxpy", "copp-socp")]


@pytest.fixture(scope="module")
def problem():
    return Problem.make(Delta(), get_fixture("arch"))


@pytest.mark.parametrize("name, params", CASES, ids=[f"{n}-{p['grid']}" for n, p in CASES])
def test_solve_speed(benchmark, problem, name, params):
    _bench(benchmark, problem, name, params, f"solve arch, grid {params['grid']}")


@pytest.mark.parametrize("name, params", MIXED, ids=[f"{n}-{p['grid']}" for n, p in MIXED])
def test_mixed_cost_speed(benchmark, name, params):
    problem = Problem.make(Delta(), get_fixture("arch"), kappa=0.5)
    _bench(benchmark, problem, name, params, f"solve arch kappa=0.5, grid {params['grid']}")


def _bench(benchmark, problem, name, params, group):
    solver = get_solver(name)
    dyn = problem.node_dynamics(solver.grid_nodes(problem, **{**solver.params, **params}))
    full = solver.check_params(params)
    solver._solve(problem, dyn, **full)  # warm-up (JIT, imports)
    benchmark.group = group
    sol = benchmark(solver._solve, problem, dyn, **full)
    assert sol.status == "optimal"


@pytest.mark.parametrize("n", [80, 400, 2000])
def test_path_dynamics_speed(benchmark, problem, n):
    import numpy as np

    s = np.linspace(0, 1, n + 1)
    benchmark.group = "path dynamics"
    benchmark(problem.dynamics, s)
