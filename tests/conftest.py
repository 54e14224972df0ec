import warnings

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from paths import get_fixture
from robots import Delta
from solvers.problem import Problem


@pytest.fixture(scope="session")
def robot():
    return Delta()


@pytest.fixture(scope="session")
def problems(robot):
    """Time-optimal problems on every fixture, built once."""
    return {name: Problem.make(robot, get_fixture(name)) for name in ("line", "arch", "spring",
                                                                       "adept")}


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture(scope="session")
def reference():
    """The N = 2000 SOCP's verified cost per (fixture, kappa), computed once per test session."""
    cache = {}

    def get(robot, fixture, kappa=1.0):
        key = (fixture, kappa)
        if key not in cache:
            pr = Problem.make(robot, get_fixture(fixture), kappa=kappa)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # cvxpy's 'may be inaccurate' (message kept in row)
                row, _ = solve_and_judge(pr, "socp-cvxpy", fixture, grid=2000)
            assert row["status"] == "optimal" and row["feasible"], row
            cache[key] = row["cost"]
        return cache[key]

    return get
