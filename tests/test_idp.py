"""Issue 13: the iterative DP -- its reachable band against closed forms and against every profile
the interior-checked DPs find, its answers against the fine-grid SOCP and the referee."""

import re

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from robots import Kinematic
from solvers import get_solver
from solvers.dp_core import interior_rows
from solvers.idp import reachable_top
from solvers.problem import Problem
from tests.test_constraints import L, straight, trapezoid


def _top(pr, grid):
    dyn = pr.grid_dynamics(grid)
    return dyn, reachable_top(pr, dyn, interior_rows(pr, dyn.s, np.arange(pr.robot.n_joints), True))


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["up", "down"])
def test_the_band_top_is_the_closed_form_reach_of_one_joint(sign):
    """q = +-L s, v in [-1, 2], a in [-3, 5]: s'^2 is linear in s under constant s'', so the
    discrete reach is the continuous one, min(2 a_up s, 2 a_down (1 - s), v^2) / L^2, exactly."""
    pr = Problem.make(Kinematic(1), straight(sign), vmax=2.0, vmin=-1.0, amax=5.0, amin=-3.0)
    v, a_up, a_dn = (2.0, 5.0, 3.0) if sign > 0 else (1.0, 3.0, 5.0)
    dyn, top = _top(pr, 200)
    s = dyn.s
    exact = np.sqrt(np.minimum(np.minimum(2 * a_up * s * L, 2 * a_dn * (1 - s) * L), v * v)) / L
    np.testing.assert_allclose(top, exact, rtol=1e-9, atol=1e-12)


def test_the_band_contains_every_profile_the_checked_dps_find(robot, problems):
    """A profile of an interior-checked DP on the same grid keeps every limit the band's bound
    uses, so it never lies above the top; and the top is not loose: at kappa = 1 some node of the
    time-optimal answer lies within 0.5 % of it."""
    for fx, pr in problems.items():
        dyn, top = _top(pr, 80)
        sols = [get_solver("shin").solve(pr, grid=80, nv=80, warmup=False),
                get_solver("singh-modified").solve(pr, grid=80, nv=80, warmup=False),
                get_solver("idp").solve(pr, grid=80, warmup=False)]
        for sol in sols:
            assert sol.status == "optimal", (fx, sol.solver)
            assert np.all(sol.sd <= top * (1 + 1e-9)), (fx, sol.solver)
        idp = sols[-1].sd
        assert np.max(idp[1:-1] / top[1:-1]) >= 0.995, fx


def test_idp_meets_the_fine_grid_optimum_without_repair(robot, reference, problems):
    """At N = 400 with its defaults: within 0.25 % of the N = 2000 SOCP on the four DELTA fixtures
    at kappa 1 and 0.5 (measured <= 0.15 %: the rest is constant s'' per segment, which copp-socp
    at N = 400 pays alike, 0.14 % on spring), no repair, and better than shin at 80 x 80."""
    for fx in problems:
        for kappa in (1.0, 0.5):
            pr = Problem.make(robot, problems[fx].path, kappa=kappa)
            row, sol = solve_and_judge(pr, "idp", fx, warmup=False)
            ref = reference(robot, fx, kappa)
            assert row["status"] == "optimal" and row["repair_scale"] == 1.0, row
            assert 0 <= row["cost"] / ref - 1 <= 0.0025, (fx, kappa, row["cost"] / ref - 1)
            shin, _ = solve_and_judge(pr, "shin", fx, warmup=False, grid=80, nv=80)
            assert row["cost"] < shin["cost"]
            # the previous optimum is among each pass's levels: on one grid the cost never rises
            final = [h["cost"] for h in sol.info["history"] if h["grid"] == 400]
            assert all(b <= a * (1 + 1e-12) for a, b in zip(final, final[1:], strict=False)), final


def test_more_passes_and_a_finer_grid_get_closer(robot, reference, problems):
    """One pass is a plain DP over the band; the passes and the schedule are what reach the
    optimum; and a finer final grid gets closer still where constant s'' costs most (spring)."""
    pr = problems["spring"]
    ref = reference(robot, "spring")
    gaps = [solve_and_judge(pr, "idp", "spring", warmup=False, **kw)[0]["cost"] / ref - 1
            for kw in ({"passes": 1}, {"passes": 4}, {}, {"grid": 800})]
    assert gaps[0] > gaps[1] > gaps[2] > gaps[3] >= 0, gaps
    assert gaps[0] > 0.01 and gaps[3] < 0.001, gaps


@pytest.mark.parametrize("params, needle", [({"shrink": 0.0}, "shrink must lie in (0, 1]"),
                                            ({"passes": 0}, "passes must be an integer >= 1"),
                                            ({"grid_schedule": (4, 2)}, "ending in 1"),
                                            ({"grid_schedule": (2, 4, 1)}, "descending"),
                                            ({"tol": -1.0}, "tol must be >= 0")])
def test_bad_parameters_are_named(params, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        get_solver("idp").check_params(params)


def test_the_schedule_is_read_from_the_command_line_form():
    assert get_solver("idp").check_params({"grid_schedule": "4,2,1"})["grid_schedule"] == (4, 2, 1)


def test_one_joint_closed_form_with_a_schedule_that_keeps_the_breakpoint_node():
    """A path with breakpoints keeps its breakpoint nodes on every coarse grid (the band changes
    there); the answer still meets the trapezoid time on a straight joint path."""
    from solvers.idp import subgrid

    pr = Problem.make(Kinematic(1), straight(1.0), vmax=2.0, amax=5.0, amin=-3.0)
    dyn = pr.grid_dynamics(400)
    keep = np.array([137, 263])
    for n in (50, 100, 200):
        idx = subgrid(dyn, n, keep)
        assert set(keep) <= set(idx) and idx[0] == 0 and idx[-1] == 400 and np.all(np.diff(idx) > 0)
    row, _ = solve_and_judge(pr, "idp", "straight", warmup=False)
    assert row["cost"] == pytest.approx(trapezoid(L, 2.0, 5.0, 3.0), rel=2e-3)
