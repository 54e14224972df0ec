"""Passes on every machine (issue 8): the suite's SOCP problems solved again under another machine's
rounding -- path dynamics perturbed by a random relative 1e-9, limits by 1e-12.  No status may
change and no verified cost may move by more than 1e-6.  (The deadline grid gets the same check in
tests/test_deadlines.py.)  A status that flips here is a defect of the formulation, not bad luck.
"""

import warnings

import pytest
from perturb import assert_same_outcome, perturbed_problem

from bench.judge.row import solve_and_judge
from paths import get_fixture
from solvers.problem import Problem

SOCPS = ["socp-clarabel", "socp-cvxpy", "socp-casadi", "copp-socp"]
CASES = [(fx, kappa, grid) for fx in ("line", "arch", "spring", "adept") for kappa in (1.0, 0.5, 0.0)
         for grid in (100, 400)]


@pytest.mark.parametrize("fixture, kappa, grid", CASES,
                         ids=[f"{fx}-k{k:g}-N{g}" for fx, k, g in CASES])
def test_socp_outcomes_survive_rounding(robot, fixture, kappa, grid):
    pr = Problem.make(robot, get_fixture(fixture), kappa=kappa)
    for seed in (0, 1):
        other = perturbed_problem(pr, seed=seed)
        for solver in SOCPS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                row, _ = solve_and_judge(pr, solver, fixture, grid=grid, warmup=False)
                again, _ = solve_and_judge(other, solver, fixture, grid=grid, warmup=False)
            if solver == "copp-socp":
                # the peer, judged as it is: its Clarabel ends AlmostSolved or Solved depending on
                # rounding on some problems (line, kappa 0.5, N 400), so only its answer is held
                # to the margin, not its status -- ours are held to both
                if row["cost"] is not None and again["cost"] is not None:
                    assert again["cost"] == pytest.approx(row["cost"], rel=1e-6), solver
                continue
            assert_same_outcome(row, again)
            assert row["status"] == "optimal", (solver, row["message"])


def test_the_perturbation_is_real(robot):
    """The perturbed problem differs from the original (or the test above could not fail)."""
    import numpy as np

    pr = Problem.make(robot, get_fixture("arch"))
    other = perturbed_problem(pr)
    a, b = pr.dynamics(np.linspace(0, 1, 50)), other.dynamics(np.linspace(0, 1, 50))
    rel = np.abs(b.m / a.m - 1)
    assert 1e-11 < rel.max() <= 1e-9 and not np.array_equal(pr.tau_max, other.tau_max)
