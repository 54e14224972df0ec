"""Every solver against the fine-grid SOCP and the referee (issue 3's 'what must hold')."""


import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from paths import get_fixture
from solvers import REGISTRY, get_solver
from solvers.dp.singh import abs_diff_sums, criterion_pick
from solvers.problem import Problem

FIXTURES = ["line", "arch", "spring", "adept"]
# Measured gaps of the DPs at 80 x 80 against the N = 2000 SOCP (README, "DP bounds"): shin <= 3.4 %,
# singh-all <= 4.7 % at kappa = 1.  The bound is one level spacing in s' (top speed / 79) worth of
# time lost where the optimal profile rides the limit curve between levels.
DP_BOUND = {"shin": 0.04, "singh-all": 0.05}
DP_BOUND_MIXED = {"shin": 0.015, "singh-all": 0.015}  # kappa = 0.5, measured <= 1.2 %


def gap(row, ref):
    return (row["cost"] - ref) / ref


@pytest.mark.parametrize("fixture", FIXTURES)
@pytest.mark.parametrize("solver", ["toppra", "socp-clarabel", "socp-cvxpy", "socp-casadi", "copp-ra",
                                    "copp-socp"])
def test_convex_and_phase_plane_within_half_a_percent(robot, reference, fixture, solver):
    pr = Problem.make(robot, get_fixture(fixture))
    row, _ = solve_and_judge(pr, solver, fixture, grid=400)
    assert row["status"] == "optimal", row["message"]
    assert row["repair_scale"] >= 0.98
    assert abs(gap(row, reference(robot, fixture))) <= 0.005, row


@pytest.mark.parametrize("fixture", FIXTURES)
@pytest.mark.parametrize("solver", ["shin", "singh-all"])
def test_dp_within_measured_bound(robot, reference, fixture, solver):
    pr = Problem.make(robot, get_fixture(fixture))
    row, _ = solve_and_judge(pr, solver, fixture, grid=80, nv=80)
    assert row["status"] == "optimal" and row["repair_scale"] >= 0.98
    g = gap(row, reference(robot, fixture))
    assert -0.001 <= g <= DP_BOUND[solver], g


def test_singh_modified_is_singh_all_at_the_criterion_joint(robot, problems):
    """The same DP: singh-modified's answer is singh-all's cost for the joint Criterion 1 picks."""
    for fx, pr in problems.items():
        mod, _ = solve_and_judge(pr, "singh-modified", fx, grid=80, nv=80)
        al, _ = solve_and_judge(pr, "singh-all", fx, grid=80, nv=80)
        assert mod["ref_joint"] == al["criterion_joint"]
        assert mod["claimed_cost"] == pytest.approx(al["joint_costs"][mod["ref_joint"]], rel=1e-12)
        assert mod["max_torque_ratio"] <= 1.02 and mod["max_velocity_ratio"] <= 1.02


@pytest.mark.parametrize("fixture", ["arch", "spring"])
def test_dp_converges_as_the_grid_refines(robot, reference, fixture):
    pr = Problem.make(robot, get_fixture(fixture))
    ref = reference(robot, fixture)
    gaps = []
    for np_, nv in [(40, 40), (80, 160), (160, 640)]:  # Nv grows faster than Np
        row, _ = solve_and_judge(pr, "shin", fixture, grid=np_, nv=nv)
        gaps.append(gap(row, ref))
    assert gaps[0] > gaps[1] > gaps[2] > -0.001, gaps
    assert gaps[2] < 0.01


def test_dp_with_fixed_levels_gets_worse_when_only_the_path_refines(robot, reference):
    """REFERENCE.md's pitfall, reproduced: the acceleration step grows as ds shrinks."""
    pr = Problem.make(robot, get_fixture("arch"))
    coarse, _ = solve_and_judge(pr, "shin", "arch", grid=40, nv=20)
    fine, _ = solve_and_judge(pr, "shin", "arch", grid=320, nv=20)
    assert fine["cost"] > coarse["cost"]


def test_singh_all_reproduces_the_paper_table_shape(robot, problems):
    for fx in ("arch", "spring"):
        row, _ = solve_and_judge(problems[fx], "singh-all", fx, grid=80, nv=80)
        assert set(row["joint_costs"]) == {1, 2, 3}
        assert len(row["abs_diff_sums_deg"]) == 3
        assert set(row["joint_costs_verified"]) == {1, 2, 3}
        claimed = row["joint_costs"]  # singh-all keeps the best joint by the DP's own cost
        assert row["best_joint"] == min(claimed, key=claimed.get)
        assert 1 <= row["criterion_joint"] <= 3  # agreement with best_joint is a finding


def test_criterion_one():
    sums = np.array([15.2207, 28.8829, 19.0677])  # the paper's Table 2: joint 1
    assert criterion_pick(np.deg2rad(sums)) == 0
    sums = np.array([11.7408, 11.0382, 11.9253])  # Table 3: joint 2 has the lowest sum
    assert criterion_pick(np.deg2rad(sums)) == 1
    # a joint whose sum is tiny is not comparable and is skipped; a stationary one too
    assert criterion_pick(np.array([0.01, 1.0, 0.9])) == 2
    assert criterion_pick(np.array([0.0, 1.0, 0.9])) == 2
    q = np.array([[0, 0, 0], [1, 2, -1], [0, 3, -3.0]])
    np.testing.assert_allclose(abs_diff_sums(q), [2, 3, 3])


def test_original_singh_can_break_another_joint_modified_never_does(robot, problems):
    broke = 0
    for fx, pr in problems.items():
        for j in (1, 2, 3):
            orig, _ = solve_and_judge(pr, "singh", fx, grid=80, nv=80, ref_joint=j)
            if orig["status"] == "infeasible" and orig["max_torque_ratio"] is not None:
                assert "Step 17" in orig["message"]
                assert max(orig["max_torque_ratio"], orig["max_velocity_ratio"]) > 1.05
                broke += 1
            mod, _ = solve_and_judge(pr, "singh-modified", fx, grid=80, nv=80, ref_joint=j)
            assert mod["status"] == "optimal"
            assert mod["max_torque_ratio"] <= 1.02 and mod["max_velocity_ratio"] <= 1.02
    assert broke > 0


@pytest.mark.parametrize("fixture", ["arch", "adept"])
def test_mixed_cost_dp_and_socp_agree(robot, reference, fixture):
    pr = Problem.make(robot, get_fixture(fixture), kappa=0.5)
    ref = reference(robot, fixture, 0.5)
    for solver in ("shin", "singh-all"):
        row, _ = solve_and_judge(pr, solver, fixture, grid=80, nv=80)
        assert -0.001 <= gap(row, ref) <= DP_BOUND_MIXED[solver]
    for solver in ("socp-casadi", "copp-socp"):
        row, _ = solve_and_judge(pr, solver, fixture, grid=400)
        assert abs(gap(row, ref)) <= 0.005


def test_minimum_energy_dp_approaches_socp(robot, reference):
    """kappa = 0: the DP's gap is large on a coarse speed grid (slow optimum) and shrinks."""
    pr = Problem.make(robot, get_fixture("arch"), kappa=0.0)
    ref = reference(robot, "arch", 0.0)
    gaps = [gap(solve_and_judge(pr, "shin", "arch", grid=g, nv=v)[0], ref)
            for g, v in [(40, 40), (80, 160), (160, 640)]]
    assert gaps[0] > gaps[1] > gaps[2] > -0.001 and gaps[0] < 0.15, gaps


def test_socp_meets_a_fixed_final_time(robot, reference):
    free = Problem.make(robot, get_fixture("arch"), kappa=0.0)
    T_free = solve_and_judge(free, "socp-cvxpy", "arch", grid=200)[0]["travel_time"]
    tf = 0.6 * T_free
    for solver in ("socp-clarabel", "socp-cvxpy", "socp-casadi"):
        pr = Problem.make(robot, get_fixture("arch"), kappa=0.0, tf=tf)
        row, _ = solve_and_judge(pr, solver, "arch", grid=200)
        assert row["status"] == "optimal" and row["feasible"]
        assert row["travel_time"] == pytest.approx(tf, rel=1e-3)
        assert row["cost"] > reference(robot, "arch", 0.0)  # hurrying costs energy


@pytest.mark.parametrize("solver", list(REGISTRY))
def test_infeasible_problem_gives_infeasible_never_a_profile(robot, solver):
    pr = Problem.make(robot, get_fixture("arch"), tau_max=0.3)  # gravity needs ~0.65 Nm
    sol = get_solver(solver).solve(pr, grid=40, warmup=False)
    if not REGISTRY[solver].supports.torque_limits:  # ruckig: kinematic limits only
        assert sol.status == "unsupported" and not sol.has_profile
        return
    # Drake's Toppra states torque limits only through a MultibodyPlant, which the DELTA has not
    expected = "unsupported" if solver == "drake-toppra" else "infeasible"
    assert sol.status == expected, (sol.status, sol.message)
    assert not sol.has_profile


def test_time_only_solvers_refuse_mixed_cost(robot):
    pr = Problem.make(robot, get_fixture("arch"), kappa=0.5)
    for name in ("toppra", "copp-ra"):
        assert get_solver(name).solve(pr).status == "unsupported"


def test_a_solver_that_raises_is_recorded_as_failed(robot, monkeypatch):
    solver = get_solver("shin")
    monkeypatch.setattr(type(solver), "_solve", lambda *a, **k: 1 / 0)
    sol = solver.solve(Problem.make(robot, get_fixture("arch")))
    assert sol.status == "failed" and "ZeroDivisionError" in sol.message


def test_unknown_parameter_is_an_error(robot):
    with pytest.raises(ValueError, match="unknown parameter"):
        get_solver("toppra").solve(Problem.make(robot, get_fixture("arch")), nv=10)


def test_turning_reference_joint_needs_the_floor(robot, problems):
    """Without the floor, a reference joint that turns back leaves only 'stop here' at its turning
    point: the DP finds no path (line, joints 2 and 3) or a slower one; with it, always a path."""
    lost = 0
    for fx, pr in problems.items():
        for j in (1, 2, 3):
            floored, _ = solve_and_judge(pr, "singh-modified", fx, warmup=False, ref_joint=j)
            raw, _ = solve_and_judge(pr, "singh-modified", fx, warmup=False, ref_joint=j, turn_floor=0.0)
            assert floored["status"] == "optimal"
            if raw["status"] == "infeasible":
                lost += 1
            else:
                assert raw["cost"] >= floored["cost"] * (1 - 1e-9)
    assert lost >= 2


def test_dp_answers_hold_between_nodes_and_need_no_repair(robot):
    """Issue 12: with the interior check (the default) the modified Singh DPs and Shin's give
    profiles that the referee finds feasible without repair, on every fixture and on random paths
    at vmax = 5 rad/s; the papers' node-only check (check="nodes") needs repair on most of those."""
    from paths.random_paths import random_path

    cases = [Problem.make(robot, get_fixture(fx), kappa=k) for fx in FIXTURES for k in (1.0, 0.5)]
    cases += [Problem.make(robot, random_path(0, i, robot), vmax=5.0) for i in range(15)]
    counts = {"interior": 0, "nodes": 0}
    total = 0
    for pr in cases:
        for solver in ("singh-modified", "singh-all", "shin"):
            for check in counts:
                row, _ = solve_and_judge(pr, solver, pr.name, grid=80, nv=80, warmup=False,
                                         check=check)
                assert row["status"] == "optimal", (pr.name, solver, check)
                counts[check] += row["repair_scale"] < 1
            total += 1
    assert counts["interior"] <= 0.01 * total, counts
    assert counts["nodes"] >= 0.3 * total, counts  # the check is what removes the repairs


@pytest.mark.parametrize("grid, nv, fewer", [(80, 80, 1.5), (320, 640, 3.5)])
def test_the_first_level_search_visits_fewer_transitions_for_the_same_answer(problems, grid, nv,
                                                                             fewer):
    """Issue 13's sweep change: each start level binary-searches its first end level whose s''
    passes the start window, instead of scanning from level 0 -- the same optimum, bit for bit."""
    from solvers.dp.core import bellman

    pr = problems["spring"]
    dyn = pr.grid_dynamics(grid)
    vlc = pr.speed_limit(dyn)
    levels = np.broadcast_to(np.linspace(0, vlc[np.isfinite(vlc)].max(), nv), (grid + 1, nv))
    valid = levels <= vlc[:, None] * (1 + 1e-12)
    out = {}
    for search in (False, True):
        stats = {}
        cost, sd = bellman(pr, dyn, levels=levels, valid=valid, loop_joints=np.arange(3),
                           check="nodes", search=search, stats=stats)
        out[search] = (cost, sd, stats["transitions"])
    assert out[True][0] == out[False][0] and np.array_equal(out[True][1], out[False][1])
    assert out[False][2] >= fewer * out[True][2]
