"""Non-zero path speeds at s = 0 and s = 1: every solver that takes them against the trapezoid's
closed form, the referee's handling of end speeds (checked, not repaired when fixed), and the
pre-check's reasons (a boundary speed over the velocity limits, gravity beyond a torque limit
where the robot stands still)."""

from dataclasses import replace

import numpy as np
import pytest

from bench.judge.referee import judge
from bench.judge.row import solve_and_judge
from paths import get_fixture
from paths.base import GeometricPath
from paths.csv_path import SplinePath
from robots import Delta, Kinematic
from solvers import REGISTRY, get_solver
from solvers.feasibility import infeasible_reason
from solvers.problem import Problem

L = 4.0  # rad: q = L s, so s' = 1 is 4 rad/s of the joint
A_UP, A_DOWN = 5.0, 3.0  # rad/s^2: the joint accelerates at 5 and brakes at 3 (limits [-3, 5])
N = 400
# ruckig takes jerk-limited problems only: its boundary speeds are tested with jerk limits
# (tests/test_third_order_boundary.py)
TAKERS = [name for name, cls in REGISTRY.items() if cls.supports.boundary_speeds and name != "ruckig"]
# the trapezoid is second order: a jerk-limited motion leaves a moving end with s'' = 0 (tested
# against the double-S with boundary speeds in tests/test_third_order_boundary.py)
SECOND_TAKERS = [name for name in TAKERS if not REGISTRY[name].supports.jerk_limits]
DPS = [name for name in TAKERS if REGISTRY[name].family == "dp"]  # speed levels: their own bound
REST_ONLY = [name for name in REGISTRY if name not in TAKERS and name != "ruckig"]


def straight() -> SplinePath:
    return SplinePath("straight", np.linspace(0, L, 5)[:, None], space="joint")  # q = L s exactly


def kinematic(vmax, v0, v1, amax=A_UP, amin=-A_DOWN):
    """The one-joint problem with joint speeds v0, v1 (rad/s) at the ends."""
    return Problem.make(Kinematic(1), straight(), vmax=vmax, vmin=-1.0, amax=amax, amin=amin,
                        sd_start=v0 / L, sd_end=v1 / L)


def trapezoid(v, v0, v1, d=L, a_up=A_UP, a_down=A_DOWN):
    """Time over d from speed v0 to v1 under the cap v, accelerating at a_up and braking at a_down,
    and the kinks of b = s'^2 in s: (s, jump of db/ds, b) at each switch."""
    ramp = (v * v - v0 * v0) / (2 * a_up) + (v * v - v1 * v1) / (2 * a_down)
    up, down = 2 * a_up / L, 2 * a_down / L  # db/ds while accelerating / braking
    if d >= ramp:
        kinks = [(s, jump, (v / L) ** 2) for s, jump in (
            ((v * v - v0 * v0) / (2 * a_up) / L, up), (1 - (v * v - v1 * v1) / (2 * a_down) / L, down))
            if 0 < s < 1]
        return (v - v0) / a_up + (v - v1) / a_down + (d - ramp) / v, kinks
    peak = np.sqrt((2 * a_up * a_down * d + a_down * v0 * v0 + a_up * v1 * v1) / (a_up + a_down))
    s_peak = (peak * peak - v0 * v0) / (2 * a_up) / L
    return (peak - v0) / a_up + (peak - v1) / a_down, [(s_peak, up + down, (peak / L) ** 2)]


def grid_excess(kinks, n=N, slope=2 * A_UP / L):
    """The most a grid of n uniform segments can add to the exact time.  The grid optimum has the
    exact b at its nodes (their chords meet every limit of this straight path), so it loses time
    only in a segment holding a kink, where its chord lies below the exact b by at most
    jump * ds / 4; with 1/sqrt(b) - 1/sqrt(b') <= (b' - b) / (2 b^1.5) that costs at most
    jump ds^2 / (16 b_min^1.5) per kink, b_min >= b_kink - slope ds."""
    ds = 1.0 / n
    return sum(jump * ds * ds / (16 * (b - slope * ds) ** 1.5) for _, jump, b in kinks)


# (vmax, v0, v1) and the number of switches: accelerate-cruise-brake, accelerate-brake, cruise-brake
CASES = {"cruise": (2.0, 1.0, 0.5, 2), "triangle": (5.0, 1.5, 3.0, 1),
         "start at the cap": (2.0, 2.0, 0.0, 1)}


@pytest.mark.parametrize("solver", [name for name in SECOND_TAKERS if name not in DPS])
@pytest.mark.parametrize("case", list(CASES))
def test_trapezoid_with_boundary_speeds(solver, case):
    """The referee's time against the closed form: never below it (beyond the solvers' 1e-6), and
    above it by no more than the grid can lose (`grid_excess`, ~6e-6 relative at N = 400) plus the
    1e-6 gap the interior-point solvers stop at."""
    vmax, v0, v1, switches = CASES[case]
    exact, kinks = trapezoid(vmax, v0, v1)
    assert len(kinks) == switches  # the cases are what they say
    row, sol = solve_and_judge(kinematic(vmax, v0, v1), solver, "straight", warmup=False, grid=N)
    assert row["status"] in ("optimal", "inaccurate") and row["feasible"], row
    assert sol.sd[0] * L == pytest.approx(v0, abs=1e-6) and sol.sd[-1] * L == pytest.approx(v1,
                                                                                          abs=1e-6)
    excess = row["cost"] - exact
    assert -1e-6 * exact <= excess <= grid_excess(kinks) + 1e-6 * exact, (excess, exact)
    assert row["max_accel_ratio"] <= 1 + 1e-3 and row["max_velocity_ratio"] <= 1 + 1e-3


@pytest.mark.parametrize("interior", [0, 3])
@pytest.mark.parametrize("v0, v1", [(2.0, 0.5), (0.5, 2.0)])
def test_the_velocity_rows_bind_beside_an_end_at_the_cap_socp(v0, v1, interior):
    """An end fixed at the velocity cap with the cruise running into it: the node rows bind up
    to the node beside that end, and (at the nodes alone, interior = 0) only they keep it from
    going faster (the closed form's time again; the referee's speed ratio is 1, not above)."""
    exact, kinks = trapezoid(2.0, v0, v1)
    row, sol = solve_and_judge(kinematic(2.0, v0, v1), "socp-clarabel", "straight", warmup=False,
                               grid=N, interior=interior)
    assert row["status"] in ("optimal", "inaccurate") and row["feasible"], row
    assert row["max_velocity_ratio"] <= 1 + 1e-6, row["max_velocity_ratio"]
    assert -1e-6 * exact <= row["cost"] - exact <= grid_excess(kinks) + 1e-6 * exact


DP_GRID, DP_NV = 40, 600
# idp as one plain DP over [0, the band's top] at each node: the bound below is for that
DP_PARAMS = {"idp": {"passes": 1, "grid_schedule": (1,), "refine": 0}}


def level_bound(vmax, v0, v1, n=DP_GRID, nv=DP_NV):
    """The most a DP with nv joint-speed levels spaced at most vmax / (nv - 1) (shin, the singh
    family, and idp's band [0, top_k] with top_k <= vmax) and the exact boundary speeds at the
    ends can add to the trapezoid's time on n segments.  Two adjacent levels differ in v^2 by at
    most delta = 2 vmax dv.  From v0 exactly, the highest level with v_k+1^2 <= v_k^2 + 2 a dq
    (dq = L / n) gains at least 2 a dq - delta per segment, so these forward levels F_k lie above
    the trapezoid accelerating at a' = a - delta / (2 dq); likewise backward levels B_k from v1
    braking at d'.  min(F, B) is a path through the levels that keeps every limit (where it
    switches from F to B, s'' lies between B's and F's own), and the cruise level vmax is a level.
    So the DP's optimum is at most the grid time of the trapezoid with a', d' (sampled at the
    nodes, which min(F, B) dominates), i.e. its closed form plus its `grid_excess`."""
    dq = L / n
    dv = vmax / (nv - 1)
    loss = 2 * vmax * dv / (2 * dq)
    slow, kinks = trapezoid(vmax, v0, v1, a_up=A_UP - loss, a_down=A_DOWN - loss)
    return slow + grid_excess(kinks, n, 2 * (A_UP - loss) / L) - trapezoid(vmax, v0, v1)[0]


@pytest.mark.parametrize("solver", DPS)
@pytest.mark.parametrize("case", list(CASES))
def test_trapezoid_with_boundary_speeds_for_the_dps(solver, case):
    """The DPs' start and end level sets hold the exact boundary speeds: the referee's time is the
    closed form's or above it by no more than the levels and the grid can lose (`level_bound`:
    0.31-2.8 % at 40 segments x 600 levels; measured 0.07-0.74 %).  A DP that rounds the boundary
    speed to a level fails the ends check; one that starts faster beats the closed form."""
    vmax, v0, v1, _ = CASES[case]
    exact, _ = trapezoid(vmax, v0, v1)
    row, sol = solve_and_judge(kinematic(vmax, v0, v1), solver, "straight", warmup=False,
                               grid=DP_GRID, nv=DP_NV, **DP_PARAMS.get(solver, {}))
    assert row["status"] == "optimal" and row["feasible"] and row["repair_scale"] == 1.0, row
    assert sol.sd[0] * L == pytest.approx(v0, rel=1e-12) and sol.sd[-1] * L == pytest.approx(
        v1, rel=1e-12, abs=1e-15)
    excess = row["cost"] - exact
    assert -1e-9 * exact <= excess <= level_bound(vmax, v0, v1), (excess, exact)


@pytest.mark.parametrize("case", list(CASES))
def test_idp_with_boundary_speeds_at_its_defaults(case):
    """idp as it runs (band passes, grid refinement) at 400 segments: exact end speeds, feasible,
    never below the closed form; its band passes have no a-priori bound, measured <= 5.1e-6
    relative above it, so 1e-4 here."""
    vmax, v0, v1, _ = CASES[case]
    exact, _ = trapezoid(vmax, v0, v1)
    row, sol = solve_and_judge(kinematic(vmax, v0, v1), "idp", "straight", warmup=False, grid=N)
    assert row["status"] == "optimal" and row["feasible"], row
    assert sol.sd[0] * L == pytest.approx(v0, rel=1e-12)
    assert -1e-9 * exact <= row["cost"] - exact <= 1e-4 * exact


def test_the_grid_bound_is_not_loose():
    """The tolerance above is a bound, not slack: a coarse grid's loss is near it (10-100 %)."""
    exact, kinks = trapezoid(2.0, 1.0, 0.5)
    row, _ = solve_and_judge(kinematic(2.0, 1.0, 0.5), "copp-ra", "straight", warmup=False, grid=40)
    assert 0.1 * grid_excess(kinks, 40) <= row["cost"] - exact <= grid_excess(kinks, 40)


def test_cruise_at_the_boundary_speed_by_hand():
    """s' = v everywhere, the problem's end speeds: T = 1 / v exactly, feasible, no repair."""
    pr = kinematic(2.0, 1.2, 1.2)
    s = np.linspace(0, 1, 57)
    v = judge(pr, s, np.full_like(s, 1.2 / L))
    assert v.feasible and v.ends_match and not v.rest_to_rest
    assert v.travel_time == pytest.approx(L / 1.2, rel=1e-12) and v.repair_scale == 1.0


def test_the_referee_checks_end_speeds():
    """A profile that starts at rest is not the answer to a problem that starts at 1 rad/s, and a
    profile at 1 rad/s is not the answer to a rest-to-rest problem."""
    moving, rest = kinematic(2.0, 1.0, 0.5), kinematic(2.0, 0.0, 0.0)
    row, sol = solve_and_judge(rest, "copp-ra", "straight", warmup=False, grid=100)
    assert row["feasible"]
    v = judge(moving, sol.s, sol.sd)
    assert not v.feasible and not v.ends_match and v.verified_cost == float("inf")
    assert "sd_start = 0.25" in v.message and "sd_end = 0.125" in v.message
    row, sol = solve_and_judge(moving, "copp-ra", "straight", warmup=False, grid=100)
    assert row["feasible"] and not judge(rest, sol.s, sol.sd).feasible


def test_a_solver_that_ignores_the_boundary_speeds_is_caught(monkeypatch):
    """socp-clarabel made to solve rest to rest (its boundary b forced to 0) still says optimal:
    the referee must refuse it."""
    import solvers.socp.common as common
    import solvers.socp.conic as conic

    for module in (common, conic):  # the conic's constants and the solution read from it
        monkeypatch.setattr(module, "boundary_b", lambda problem: (0.0, 0.0))
    row, sol = solve_and_judge(kinematic(2.0, 1.0, 0.5), "socp-clarabel", "straight",
                               warmup=False, grid=100)
    assert sol.status == "optimal" and sol.sd[0] == 0.0  # the solver did ignore them
    assert not row["feasible"] and row["cost"] is None and "fixes sd_start" in row["message"]


def test_no_repair_at_a_fixed_boundary_speed():
    """The same 10 % overspeed in the middle: repaired by lam ~ 1 / 1.1 at rest, not repaired when a
    boundary speed is fixed (the scale would change it)."""
    s = np.linspace(0, 1, 201)
    mid = np.clip(np.minimum(s, 1 - s) * 40, 0, 1)  # ramps to the cruise by s = 0.025
    for v0, expect_repair in ((0.0, True), (1.0, False)):
        pr = kinematic(2.0, v0, v0, amax=100.0, amin=-100.0)
        sd = (v0 + (2.2 - v0) * np.sqrt(mid)) / L  # 2.2 rad/s against the cap 2
        v = judge(pr, s, sd)
        assert not v.feasible and v.ends_match and v.max_velocity_ratio == pytest.approx(1.1)
        if expect_repair:
            assert v.repair_scale == pytest.approx(1 / 1.1, rel=1e-9)
            assert v.verified_cost < float("inf")
        else:
            assert v.repair_scale == 0.0 and v.verified_cost == float("inf")
            assert "not repaired" in v.message and "sd_start = 0.25" in v.message


@pytest.mark.parametrize("solver", [name for name in REGISTRY if name != "ruckig"])
def test_boundary_speed_over_the_velocity_limit(solver):
    """1 % over the cap at the end: infeasible before any solve, the joint and numbers named; the
    cap itself (and 1e-10 over it) is a problem like any other."""
    pr = kinematic(2.0, 0.0, 2.02)
    sol = get_solver(solver).solve(pr, grid=100, warmup=False)
    if solver in REST_ONLY:
        assert sol.status == "unsupported"
        return
    assert sol.status == "infeasible" and not sol.has_profile
    assert sol.message.startswith("sd_end = 0.505 moves joint 1 at 2.02 rad/s at s = 1, limit 2 ")
    at_cap = kinematic(2.0, 0.0, 2.0 * (1 + 1e-10))
    assert infeasible_reason(at_cap) is None
    assert get_solver(solver).solve(at_cap, grid=100, warmup=False).status in ("optimal",
                                                                                "inaccurate")


class Bowl(GeometricPath):
    """One joint, q = L s^2: q' = 0 at s = 0 (no velocity limit there), q'' = 2 L everywhere."""

    name, space = "bowl", "joint"

    def evaluate(self, s):
        s = np.asarray(s, float)[:, None]
        return L * s**2, 2 * L * s, np.full_like(s, 2 * L)


def test_a_start_speed_no_path_acceleration_allows():
    """At s = 0 the joint acceleration is q'' s'^2 = 8 s'^2 whatever s'' is (q' = 0): s' = 1 needs
    8 rad/s^2 against a limit of 5."""
    pr = Problem.make(Kinematic(1), Bowl(), vmax=100.0, amax=5.0, sd_start=1.0)
    why = infeasible_reason(pr)
    assert why == "at s = 0 with sd_start = 1, joint 1's acceleration is 8 rad/s^2 whatever the " \
                  "path acceleration, limits [-5, 5]"
    assert infeasible_reason(replace(pr, sd_start=np.sqrt(5 / 8))) is None


@pytest.mark.parametrize("solver", TAKERS)
def test_a_start_speed_that_cannot_be_braked_is_infeasible(solver):
    """2 rad/s braked at 0.3 rad/s^2 needs 6.7 rad, the path is 4: nothing at the ends forbids it
    (the pre-check is silent), so each solver must find it and say so itself."""
    pr = kinematic(2.0, 2.0, 0.0, amax=0.3, amin=-0.3)
    assert infeasible_reason(pr) is None
    sol = get_solver(solver).solve(pr, grid=100, warmup=False)
    assert sol.status == "infeasible" and not sol.has_profile, (sol.status, sol.message)
    assert sol.message and "precheck" not in sol.info


def test_gravity_beyond_a_torque_limit_where_the_delta_stands_still():
    """DELTA on the line: joint 3 holds 0.87 Nm against gravity at s = 0 (from the full model's
    inverse dynamics at rest, not the path dynamics); a 0.8 Nm limit there makes the problem
    infeasible for every solver, with that reason.  Joint 1's 0.80 Nm at s = 1 likewise."""
    robot, path = Delta(), get_fixture("line")
    q = robot.inverse_kinematics(path(np.array([0.0, 1.0])))
    hold = robot.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q))
    assert abs(hold[0, 2]) > 0.8 > np.max(np.abs(hold[0, :2])) and abs(hold[1, 0]) > 0.7
    pr = Problem.make(robot, path, tau_max=[35.2, 35.2, 0.8])
    expect = f"joint 3 needs {hold[0, 2]:.4g} Nm at s = 0 to hold still, limit -0.8"
    for name in (n for n, cls in REGISTRY.items() if cls.supports.torque_limits):  # not ruckig
        sol = get_solver(name).solve(pr, grid=40, warmup=False)
        if name == "drake-toppra":  # no Drake plant for the DELTA: its torque rows cannot be stated
            assert sol.status == "unsupported", sol.message
            continue
        assert sol.status == "infeasible" and sol.message.startswith(expect), (name, sol.message)
    why = infeasible_reason(Problem.make(robot, path, tau_max=[0.7, 35.2, 35.2]))
    assert why.startswith(f"joint 1 needs {hold[1, 0]:.4g} Nm at s = 1 to hold still, limit -0.7")


def test_within_limits_the_precheck_is_silent(problems):
    """Every fixture at its default limits, rest to rest and at half the velocity-limit curve."""
    for pr in problems.values():
        assert infeasible_reason(pr) is None
        d = pr.dynamics(np.array([0.0, 1.0]))
        half = 0.5 * pr.speed_limit(d)
        assert infeasible_reason(replace(pr, sd_start=half[0], sd_end=half[1])) is None


@pytest.mark.parametrize("solver", REST_ONLY)
def test_rest_to_rest_solvers_refuse_boundary_speeds(solver):
    sol = get_solver(solver).solve(kinematic(2.0, 1.0, 0.5), warmup=False)
    assert sol.status == "unsupported" and "rest to rest" in sol.message


MIXED = ["socp-clarabel", "socp-cvxpy", "socp-casadi", "copp-socp"]


@pytest.mark.parametrize("fixture", ["line", "arch"])
def test_mixed_cost_with_boundary_speeds_agrees_across_formulations(robot, fixture):
    """kappa = 0.5 on the DELTA, leaving at 30 % and arriving at 20 % of the velocity-limit curve:
    the conic SOCP (through Clarabel directly and through cvxpy), casadi's NLP and copp's own SOCP
    are three formulations of the boundary terms; the referee's costs agree to 1e-6 between ours
    (measured 1e-8) and to 1e-4 with copp's (measured 4e-6), all feasible without repair."""
    base = Problem.make(robot, get_fixture(fixture), kappa=0.5)
    vlc = base.speed_limit(base.dynamics(np.array([0.0, 1.0])))
    pr = replace(base, sd_start=0.3 * vlc[0], sd_end=0.2 * vlc[1])
    costs = {}
    for name in MIXED:
        row, _ = solve_and_judge(pr, name, fixture, warmup=False, grid=200)
        assert row["status"] == "optimal" and row["feasible"] and row["repair_scale"] == 1.0, row
        costs[name] = row["cost"]
    ours = costs["socp-casadi"]
    for name in ("socp-clarabel", "socp-cvxpy"):
        assert costs[name] == pytest.approx(ours, rel=1e-6), costs
    assert costs["copp-socp"] == pytest.approx(ours, rel=1e-4), costs


def _lp_margin(rows, X, k):
    """The largest t with |a u + b x + c| <= (1 - t) h for some u and x in [0, X] at sample k, by
    scipy's LP (HiGHS): > 0 a state exists with room, < 0 none exists."""
    from scipy.optimize import linprog

    a, b, c, h = rows.a[k], rows.b[k], rows.c[k], rows.h
    A = np.block([[a[:, None], b[:, None], h[:, None]], [-a[:, None], -b[:, None], h[:, None]]])
    res = linprog([0, 0, -1], A_ub=A, b_ub=np.r_[h - c, h + c],
                  bounds=[(None, None), (0, None if np.isinf(X[k]) else X[k]), (None, 1)],
                  method="highs")
    assert res.status == 0, res.message
    return -res.fun


@pytest.mark.parametrize("joint, limit, empty", [(1, 0.4, True), (2, 0.3, True), (1, 0.7, False),
                                                 (0, 0.5, True)])
def test_no_state_inside_the_path_agrees_with_an_lp(robot, joint, limit, empty):
    """The pre-check's elimination of s'' against an LP, on the spring with one joint's torque
    limit lowered (some of these have no state somewhere, some do): at every sample it calls empty
    and at every 8th of the others (an LP is 40 ms)."""
    from solvers.feasibility import _no_state, interior_samples

    tau = [35.2] * 3
    tau[joint] = limit
    s, rows, X = interior_samples(Problem.make(robot, get_fixture("spring"), tau_max=tau))
    none = _no_state(rows, X)
    assert none.any() == empty
    ks = np.union1d(np.flatnonzero(none), np.arange(0, len(s), 8))
    margin = np.array([_lp_margin(rows, X, k) for k in ks])
    clear = np.abs(margin) > 1e-6  # leave out samples on the edge, where both are rounding
    assert clear.mean() > 0.9
    np.testing.assert_array_equal(none[ks][clear], margin[clear] < 0)


def test_no_state_inside_the_path_is_infeasible_with_the_reason(robot):
    """Spring, joint 2 limited to 0.4 Nm, moving at both ends (s' = 1, where holding still is not
    asked): at s = 0.413 joint 2's path inertia m_2(s) crosses zero, so its torque is
    c s'^2 + g <= -0.52 Nm whatever s'' -- every solver that takes the problem says so, with the
    gravity it would need there."""
    pr = Problem.make(robot, get_fixture("spring"), tau_max=[35.2, 0.4, 35.2], sd_start=1.0,
                      sd_end=1.0)
    why = infeasible_reason(pr)
    assert why.startswith("joint 2 needs ") and "to hold still, limit -0.4, and no path speed" in why
    s_at = float(why.split(" at s = ")[1].split(" ")[0])
    q = robot.inverse_kinematics(pr.path(np.array([s_at])))
    hold = robot.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q))[0, 1]
    assert why.startswith(f"joint 2 needs {hold:.4g} Nm at s = ")
    m2 = pr.dynamics(np.array([s_at - 1e-3, s_at + 1e-3])).m[:, 1]
    assert m2[0] * m2[1] < 0  # s'' has no hold on joint 2 there
    for name in TAKERS:
        sol = get_solver(name).solve(pr, grid=40, warmup=False)
        if name == "drake-toppra" or not REGISTRY[name].supports.torque_limits:  # no plant; totg
            assert sol.status == "unsupported", sol.message
            continue
        assert sol.status == "infeasible" and sol.message == why, (name, sol.message)


def test_gravity_beyond_a_limit_inside_the_path_is_not_infeasible_by_itself(robot):
    """Spring, joint 2 limited to 0.7 Nm: holding still at s = 0.165 needs 0.77 Nm, yet a motion
    exists (momentum carries the joint through): the pre-check claims nothing and the solvers'
    profiles pass the referee."""
    path = get_fixture("spring")
    q = robot.inverse_kinematics(path(np.array([0.165])))
    assert abs(robot.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q))[0, 1]) > 0.76
    pr = Problem.make(robot, path, tau_max=[35.2, 0.7, 35.2])
    assert infeasible_reason(pr) is None
    for name in ("toppra", "copp-ra", "socp-clarabel"):
        row, _ = solve_and_judge(pr, name, "spring", warmup=False, grid=200)
        assert row["status"] == "optimal" and row["feasible"], row
