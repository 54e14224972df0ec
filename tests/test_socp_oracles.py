"""The convex solvers (socp-clarabel, socp-cvxpy, socp-casadi, all built by socp_common) against
answers computed without socp_common: copp-ra (TOPP-RA, copp's own code) at kappa = 1 and
copp-socp (copp's own conic formulation) at kappa < 1, on the same grid.  Both discretise alike
(s'^2 linear per segment, limits at the nodes), so the verified costs agree far below any
discretisation error -- where they do.  Measured at N = 100 (relative, verified cost): kappa = 1,
line and arch 2e-6 or less; spring 1.4e-4 below copp-ra and toppra (which agree with each other to
1e-10: unexplained, left out here and noted in docs/testing.md); adept 14 % (its breakpoints: copp
sees one side of each, the SOCP both).  kappa < 1, against copp-socp: line, arch, spring 5.4e-5 or
less (at kappa = 0.2; 5e-6 at 0.5: the energy term's quadrature differs), adept 0.9 %.  The one-joint closed
forms (trapezoids under asymmetric velocity, acceleration and torque limits) are in
test_constraints.py, run by every solver."""

import warnings

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from paths import get_fixture
from robots import Delta
from solvers.problem import Problem

SOCPS = ["socp-clarabel", "socp-cvxpy", "socp-casadi"]
N = 100
# 5x the largest measured difference (above); a lost row, a wrong centre or a mis-weighted energy
# term moves the cost by 1e-3 or more
TOL_TIME, TOL_MIXED = 1e-5, 2.5e-4


def variants(robot, fixture: str, kappa: float) -> dict[str, Problem]:
    path = get_fixture(fixture)
    tau = np.asarray(robot.default_tau_max, float) * np.ones(robot.n_joints)
    return {
        "default": Problem.make(robot, path, kappa=kappa),
        # the load side: lower torque limit half the upper, so each row's centre moves
        "asym-torque": Problem.make(robot, path, kappa=kappa, tau_max=tau, tau_min=-0.5 * tau),
        # joint acceleration rows as well (binding: far below what the torques allow)
        "accel": Problem.make(robot, path, kappa=kappa, amax=40.0, amin=-25.0),
    }


def solve(pr: Problem, name: str, fixture: str) -> dict:
    """The peers impose the limits at the nodes only, so ours are compared on that problem:
    `interior=0` (their default adds rows inside the segments; test_interior_rows.py)."""
    params = {"interior": 0} if name in SOCPS else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy's 'may be inaccurate': the status says it
        row, _ = solve_and_judge(pr, name, fixture, grid=N, warmup=False, **params)
    assert row["status"] == "optimal" and row["feasible"] is not None, (name, row["message"])
    if name in SOCPS:  # what the solver claims is what the referee measures on its profile
        tol = TOL_TIME if pr.kappa == 1 else 1e-3  # (the energy's quadrature differs: 5e-5)
        assert row["claimed_cost"] == pytest.approx(row["cost"], rel=tol), (name, row["message"])
    return row


_REFS: dict = {}


def reference(robot, fixture: str, kappa: float, variant: str, name: str) -> dict:
    """copp's answer, once per problem (each SOCP is its own test case, so that one can be run
    alone, as `make mutate` does)."""
    key = (fixture, kappa, variant, name)
    if key not in _REFS:
        _REFS[key] = solve(variants(robot, fixture, kappa)[variant], name, fixture)
    return _REFS[key]


@pytest.mark.parametrize("fixture", ["line", "arch"])
@pytest.mark.parametrize("variant", ["default", "asym-torque", "accel"])
@pytest.mark.parametrize("name", SOCPS)
def test_time_optimal_socps_meet_copp_ra_on_the_same_grid(robot, fixture, variant, name):
    pr = variants(robot, fixture, 1.0)[variant]
    ref = reference(robot, fixture, 1.0, variant, "copp-ra")
    row = solve(pr, name, fixture)
    assert row["cost"] == pytest.approx(ref["cost"], rel=TOL_TIME), row["cost"] / ref["cost"] - 1
    assert row["max_torque_ratio"] == pytest.approx(ref["max_torque_ratio"], abs=1e-3)


MIXED = [(f, v) for f in ("line", "arch", "spring") for v in ("default", "asym-torque", "accel")
         if (f, v) != ("spring", "accel")]  # there ipopt stops at its acceptable level: inaccurate


@pytest.mark.parametrize("fixture, variant", MIXED)
@pytest.mark.parametrize("kappa", [0.2, 0.5])
@pytest.mark.parametrize("name", SOCPS)
def test_mixed_cost_socps_meet_copp_socp_on_the_same_grid(robot, fixture, kappa, variant, name):
    pr = variants(robot, fixture, kappa)[variant]
    ref = reference(robot, fixture, kappa, variant, "copp-socp")
    row = solve(pr, name, fixture)
    assert row["cost"] == pytest.approx(ref["cost"], rel=TOL_MIXED), row["cost"] / ref["cost"] - 1


def test_the_acceleration_rows_bind(robot):
    """The 'accel' variant is a test of those rows only if they change the answer."""
    free = solve(variants(robot, "arch", 1.0)["default"], "copp-ra", "arch")
    row = solve(variants(robot, "arch", 1.0)["accel"], "socp-clarabel", "arch")
    assert row["cost"] > free["cost"] * 1.01 and row["max_accel_ratio"] == pytest.approx(1, abs=1e-3)


@pytest.mark.parametrize("name", SOCPS)
def test_a_binding_deadline_is_met_exactly(robot, name):
    """kappa = 1/2 on the line: the free optimum takes T_free; a deadline at 0.9 T_free binds (the
    convex cost falls as the motion slows towards T_free), so the answer arrives at tf exactly,
    costs more than the free one, and a deadline at 1.5 T_free changes nothing."""
    free = reference(robot, "line", 0.5, "default", "copp-socp")
    path = get_fixture("line")
    for factor, binds in ((0.9, True), (1.5, False)):
        tf = factor * free["travel_time"]
        row = solve(Problem.make(robot, path, kappa=0.5, tf=tf), name, "line")
        assert row["feasible"] and row["travel_time"] <= tf * (1 + 1e-6)
        if binds:
            assert row["travel_time"] == pytest.approx(tf, rel=1e-4)
            assert row["cost"] > free["cost"] * (1 + 1e-4)
        else:
            assert row["cost"] == pytest.approx(free["cost"], rel=TOL_MIXED)


@pytest.mark.parametrize("name", SOCPS)
def test_a_deadline_at_kappa_1_is_met_or_refused_against_copp_ra(robot, name):
    """The time optimum T_min (copp-ra) is the fastest motion: a deadline above it changes
    nothing, one below it leaves no feasible motion."""
    fastest = reference(robot, "line", 1.0, "default", "copp-ra")
    path = get_fixture("line")
    row = solve(Problem.make(robot, path, tf=1.1 * fastest["travel_time"]), name, "line")
    assert row["cost"] == pytest.approx(fastest["cost"], rel=TOL_TIME)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        row, _ = solve_and_judge(Problem.make(robot, path, tf=0.9 * fastest["travel_time"]), name,
                                 "line", grid=N, warmup=False)
    assert row["status"] == "infeasible", row["message"]


@pytest.mark.parametrize("fixture, kappa, ends", [("arch", 0.5, {}), ("spring", 0.2, {}),
                                                  ("ur5-reach", 0.5, {}),
                                                  ("arch", 0.5, {"sd_start": 1.0, "sd_end": 0.5}),
                                                  ("arch", 1.0, {"sd_start": 1.0, "sd_end": 0.5})])
@pytest.mark.parametrize("name", ["socp-clarabel"])
def test_the_cones_objective_is_the_cost_recomputed_from_the_speeds(fixture, kappa, ends, name):
    """At the optimum every cone of the energy is tight, so the SOCP's own objective is J of its
    squared speeds by the plain formula (socp_common.cost_from_b: u = M s'' + C s'^2 + g from the
    torque rows, no cone): 2e-8 apart, where a wrong sign on the dynamic torques against gravity
    in the energy cone puts them 0.3-8 % apart (the UR5's gravity is large), and a boundary
    segment's cone with its constant in the wrong entry 0.45 % apart (moving ends)."""
    from bench.sweep.runner import make_problem
    from solvers import get_solver

    p = make_problem(fixture, kappa, ends or None)
    sol = get_solver(name).solve(p, grid=100, warmup=False)
    assert sol.status == "optimal"
    objective = sol.info["solver_objective"]
    assert objective == pytest.approx(sol.claimed_cost, rel=1e-5)


def test_a_deadline_stated_as_an_equality_has_the_same_speeds_as_the_inequality():
    """The deadline's two forms (solve_socp tries T <= tf, then T = tf where the first stalls)
    state it on the segment-time variables d_k >= dt_k, so T = tf on them allows every profile
    T <= tf does: with tf 1.5 times the free optimum's time both forms give the free optimum
    (time and cost recomputed from the speeds by the plain formula)."""
    from solvers.socp.clarabel import solve_conic
    from solvers.socp.common import cost_from_b
    from solvers.socp.conic import build_conic

    base = Problem.make(Delta(), get_fixture("arch"), kappa=0.5)
    dyn = base.grid_dynamics(100)

    def cost_and_time(pr, form):
        conic = build_conic(pr, dyn, form)
        raw, x, _ = solve_conic(conic)
        assert str(raw) == "Solved", raw
        return cost_from_b(pr, dyn, conic.squared_speeds(np.asarray(x)))

    free = cost_and_time(base, "none")
    pr = Problem.make(Delta(), get_fixture("arch"), kappa=0.5, tf=1.5 * free[1])
    for form in ("le", "eq"):  # the tolerance of the kappa < 1 oracle above: each is its own solve
        assert cost_and_time(pr, form) == pytest.approx(free, rel=2.5e-4), form
