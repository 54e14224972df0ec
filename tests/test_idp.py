"""Issue 13: the iterative DP -- its reachable band against closed forms and against every profile
the interior-checked DPs find, its answers against the fine-grid SOCP and the referee."""

import re

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from robots import Kinematic
from solvers import get_solver
from solvers.dp.idp import reachable_top
from solvers.dp.interior import interior_rows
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
                get_solver("idp").solve(pr, grid=80, refine=0, warmup=False)]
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
            for kw in ({"passes": 1, "refine": 0}, {"passes": 4, "refine": 0}, {"refine": 0},
                       {"grid": 800, "refine": 0})]
    assert gaps[0] > gaps[1] > gaps[2] > gaps[3] >= 0, gaps
    assert gaps[0] > 0.01 and gaps[3] < 0.001, gaps


@pytest.mark.parametrize("params, needle", [({"shrink": 0.0}, "shrink must be a number in (0, 1]"),
                                            ({"passes": 0}, "passes must be a whole number >= 1"),
                                            ({"grid_schedule": (4, 2)}, "ending in 1"),
                                            ({"grid_schedule": (2, 4, 1)}, "descending"),
                                            ({"tol": -1.0}, "tol must be a number in [0, 1)"),
                                            ({"refine": -1}, "refine must be an integer >= 0"),
                                            ({"refine": 1.5}, "refine must be an integer >= 0"),
                                            ({"refine_tol": -1e-4}, "refine_tol must be >= 0")])
def test_bad_parameters_are_named(params, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        get_solver("idp").check_params(params)


def test_the_schedule_is_read_from_the_command_line_form():
    assert get_solver("idp").check_params({"grid_schedule": "4,2,1"})["grid_schedule"] == (4, 2, 1)


def test_one_joint_closed_form_with_a_schedule_that_keeps_the_breakpoint_node():
    """A path with breakpoints keeps its breakpoint nodes on every coarse grid (the band changes
    there); the answer still meets the trapezoid time on a straight joint path."""
    from solvers.dp.idp import subgrid

    pr = Problem.make(Kinematic(1), straight(1.0), vmax=2.0, amax=5.0, amin=-3.0)
    dyn = pr.grid_dynamics(400)
    keep = np.array([137, 263])
    for n in (50, 100, 200):
        idx = subgrid(dyn, n, keep)
        assert set(keep) <= set(idx) and idx[0] == 0 and idx[-1] == 400 and np.all(np.diff(idx) > 0)
    row, _ = solve_and_judge(pr, "idp", "straight", warmup=False)
    assert row["cost"] == pytest.approx(trapezoid(L, 2.0, 5.0, 3.0), rel=2e-3)


def test_a_split_grid_has_the_dynamics_and_interior_rows_of_a_fresh_evaluation(problems):
    """The refinement reuses the old nodes' dynamics and the unsplit segments' interior rows: the
    result must be what evaluating the split grid from scratch gives (adept: breakpoints, whose
    left limits are kept)."""
    from solvers.dp.idp_refine import refined_inside, split

    for fx in ("spring", "adept"):
        pr = problems[fx]
        dyn = pr.grid_dynamics(40)
        joints = np.arange(3)
        inside = interior_rows(pr, dyn.s, joints, True)
        segs = np.array([0, 1, 7, 20, 39])
        d, halves = split(pr, dyn, segs)
        assert len(d.s) == len(dyn.s) + len(segs) and np.all(np.diff(d.s) > 0)
        fresh = pr.node_dynamics(d.s)
        for k in ("q", "dq", "ddq", "m", "c", "g"):
            np.testing.assert_allclose(getattr(d, k), getattr(fresh, k), rtol=1e-12, atol=1e-12)
            if fresh.left is not None:  # a midpoint's left limit: the path is smooth there
                np.testing.assert_allclose(getattr(d.end, k), getattr(fresh.end, k), rtol=1e-6,
                                           atol=1e-8)
        got = refined_inside(pr, joints, inside, dyn_new=d, s_old=dyn.s, segs=segs, halves=halves)
        for x, y in zip(got, interior_rows(pr, d.s, joints, True), strict=True):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)


def test_the_loss_estimate_adds_up_to_the_time_difference(problems):
    """Per fine segment, the coarse profile's time minus the fine one's: over the path they add up
    to the difference of the two travel times (the coarse profile's own time, exact)."""
    from solvers.dp.idp_refine import loss_estimate, segment_times, segments_to_split

    pr = problems["spring"]
    coarse = get_solver("idp").solve(pr, grid=100, refine=0, warmup=False)
    fine = get_solver("idp").solve(pr, grid=200, refine=0, warmup=False)
    assert set(coarse.s) <= set(fine.s)
    loss = loss_estimate(fine.s, fine.sd, coarse.s, coarse.sd)
    t_c, t_f = segment_times(coarse.s, coarse.sd).sum(), segment_times(fine.s, fine.sd).sum()
    assert loss.sum() == pytest.approx(t_c - t_f, rel=1e-9)
    assert np.all(loss_estimate(fine.s, fine.sd, fine.s, fine.sd) == 0)
    segs = segments_to_split(loss)
    w = np.abs(loss)
    assert 0 < len(segs) < len(loss) and w[segs].sum() >= 0.7 * w.sum()


def test_refinement_brings_kappa_1_within_0p1_percent_of_the_best_known_optimum(problems):
    """At kappa = 1 the best known optimum is the lower of TOPP-RA (copp-ra) at N = 4000 and the
    SOCP (clarabel) at N = 1600, both judged by the referee (on adept the SOCP is 0.03 % lower).
    Without the refinement idp misses 0.1 % on spring (0.17 %); with it (the defaults) it is
    within 0.1 % on spring and adept, unrepaired, and better than without."""
    for fx in ("spring", "adept"):
        pr = problems[fx]
        refs = [solve_and_judge(pr, name, fx, warmup=False, grid=g)[0]
                for name, g in (("copp-ra", 4000), ("socp-clarabel", 1600))]
        assert all(r["status"] == "optimal" and r["repair_scale"] == 1.0 for r in refs), refs
        best = min(r["cost"] for r in refs)
        plain, _ = solve_and_judge(pr, "idp", fx, warmup=False, refine=0)
        row, sol = solve_and_judge(pr, "idp", fx, warmup=False)
        assert row["status"] == "optimal" and row["repair_scale"] == 1.0, row
        gap = row["cost"] / best - 1
        assert -1e-5 <= gap <= 0.001 and row["cost"] < plain["cost"], (fx, gap)
        if fx == "spring":
            assert plain["cost"] / best - 1 > 0.001
        assert sol.info["final_segments"] > 400 and len(sol.s) == sol.info["final_segments"] + 1
