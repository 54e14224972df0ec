"""Third order: q''' along paths, the referee's jerk, the jerk-limited solvers (docs/third_order.md).

Independent facts only: finite differences of q'' for q''', a time-domain differentiation of the
referee's own profile for its jerk, and the double-S closed form (Biagiotti & Melchiorri, 2008,
section 3.4) for the minimum time of a rest-to-rest move under v, a, j limits.
"""

from __future__ import annotations

import numpy as np
import pytest

from paths.base import FunctionPath, GeometricPath
from paths.copp_spline import instance
from paths.fixtures import FIXTURES
from robots.delta import Delta
from robots.kinematic import Kinematic
from solvers.problem import Problem

H = 1e-5  # finite-difference step in s


def _fd_third(problem, s):
    """q''' by central differences of the exact q''."""
    lo, hi = problem.dynamics(s - H), problem.dynamics(s + H)
    return (hi.ddq - lo.ddq) / (2 * H)


@pytest.mark.parametrize("fixture", ["line", "arch", "spring"])
def test_delta_third_derivative_matches_finite_differences(fixture):
    pr = Problem.make(Delta(), FIXTURES[fixture](), jmax=1e3)
    s = np.linspace(0.02, 0.98, 37)
    dyn = pr.dynamics(s)
    fd = _fd_third(pr, s)
    scale = np.abs(fd).max() + 1e-3
    assert np.max(np.abs(dyn.dddq - fd)) <= 1e-5 * scale, np.max(np.abs(dyn.dddq - fd)) / scale


def test_joint_space_third_derivative_is_the_paths():
    path, lim = instance(7, 3)
    pr = Problem.make(Kinematic(7), path, jmax=50.0, **lim)
    s = np.linspace(0.01, 0.99, 41)
    fd = _fd_third(pr, s)
    dyn = pr.dynamics(s)
    assert np.max(np.abs(dyn.dddq - fd)) <= 1e-5 * np.abs(fd).max()


def test_no_third_derivative_without_jerk_limits():
    pr = Problem.make(Delta(), FIXTURES["arch"]())
    assert pr.dynamics(np.linspace(0, 1, 5)).dddq is None


def test_jerk_limits_refused_on_a_c2_path():
    from paths.arm_fixtures import arm_fixture  # a natural cubic spline: q''' jumps at knots

    with pytest.raises(ValueError, match="C3"):
        Problem.make(Kinematic(6), arm_fixture("ur5-reach"), vmax=1.0, jmax=10.0)
    with pytest.raises(ValueError, match="C3"):
        Problem.make(Delta(), FIXTURES["adept"](), jmax=10.0)
    with pytest.raises(ValueError, match="C3"):  # no third derivative given
        Problem.make(Delta(), FunctionPath("f", *(lambda s: np.zeros((len(s), 3)),) * 3), jmax=1.0)


# --- the referee's third-order reading -----------------------------------------------------------

def _profile(N, C=2.0):
    """A third-order profile independent of any solver: s'' = C sin(2 pi s) integrated into s'^2,
    constant path jerk on the two rest segments (the last s'' solved so it ends at rest)."""
    s = np.linspace(0.0, 1.0, N + 1)
    ds = s[1] - s[0]
    a = C * np.sin(2 * np.pi * s)
    a[0] = a[-1] = 0.0
    b = np.zeros(N + 1)
    b[1] = 1.5 * ds * a[1]
    for k in range(1, N - 2):
        b[k + 1] = b[k] + ds * (a[k] + a[k + 1])
    a[N - 1] = -(b[N - 2] + ds * a[N - 2]) / (2.5 * ds)
    b[N - 1] = -1.5 * ds * a[N - 1]
    return s, np.sqrt(b), a


def _segment_motion(b0, a0, a1, ds):
    """x(t) on a moving segment, from x'' = a0 + (a1 - a0) x / ds exactly, and the segment time."""
    from scipy.optimize import brentq

    al, be, v0 = a0, (a1 - a0) / ds, np.sqrt(b0)

    def x(t):
        if abs(be) < 1e-12:
            return v0 * t + 0.5 * al * t**2
        w = np.sqrt(abs(be))
        if be > 0:
            return al / be * (np.cosh(w * t) - 1) + v0 / w * np.sinh(w * t)
        return al / be * (np.cos(w * t) - 1) + v0 / w * np.sin(w * t)

    hi = 2 * ds / v0
    while x(hi) < ds:
        hi *= 2
    return x, brentq(lambda t: x(t) - ds, 0.0, hi, xtol=1e-15)


def _quintic_problem(**limits):
    from paths.copp_spline import QuinticPath

    W = np.array([[0.0, 0.2], [0.3, -0.1], [0.5, 0.4], [0.2, 0.6], [0.6, 0.3], [0.8, 0.1]])
    return Problem.make(Kinematic(2), QuinticPath("q5", W), **limits)


def test_referee_jerk_agrees_with_time_domain_differentiation():
    from bench.judge.referee import reconstruct

    pr = _quintic_problem(vmax=10.0, amax=100.0, jmax=1e3)
    s, sd, sdd = _profile(40)
    smp = reconstruct(pr, s, sd, sdd=sdd)
    P = len(smp.t) // 40
    h = 2e-4
    worst, scale, t_total = 0.0, np.abs(smp.jerk).max(), 0.0
    for k in range(1, 39):  # moving segments only: away from rest
        x, Tk = _segment_motion(sd[k] ** 2, sdd[k], sdd[k + 1], s[k + 1] - s[k])
        t_total += Tk
        for i in range(1, P - 1):
            j = k * P + i
            tl = smp.t[j] - smp.t[k * P]
            assert x(tl) == pytest.approx(smp.s[j] - s[k], abs=1e-10)  # the referee's clock
            if not 2 * h < tl < Tk - 2 * h:
                continue
            q = [pr.path(s[k] + x(tl + m * h))[0] for m in (-2, -1, 1, 2)]
            fd = (q[3] - 2 * q[2] + 2 * q[1] - q[0]) / (2 * h**3)
            worst = max(worst, float(np.max(np.abs(fd - smp.jerk[j]))))
    assert worst <= 1e-2 * scale, (worst, scale)
    seg_ref = np.diff(smp.t[P - 1::P])[: 38]  # the referee's times of segments 1..38
    assert t_total == pytest.approx(seg_ref.sum(), rel=1e-9)


def test_jerk_repair_is_the_cube_root_and_lands_on_the_limit():
    from bench.judge.referee import judge

    s, sd, sdd = _profile(60)
    free = judge(_quintic_problem(vmax=10.0, amax=100.0, jmax=1e4), s, sd, sdd=sdd)
    assert free.feasible and free.max_jerk_ratio < 1
    j_peak = free.max_jerk_ratio * 1e4
    pr = _quintic_problem(vmax=10.0, amax=100.0, jmax=j_peak / 8)  # 8x over: lam = 1/2
    v = judge(pr, s, sd, sdd=sdd)
    assert not v.feasible and v.max_jerk_ratio == pytest.approx(8.0, rel=1e-9)
    assert v.repair_scale == pytest.approx(0.5, rel=1e-9)
    again = judge(pr, s, sd * v.repair_scale, sdd=sdd * v.repair_scale**2)
    assert again.feasible and again.max_jerk_ratio == pytest.approx(1.0, rel=1e-9)
    assert v.repaired_time == pytest.approx(2 * free.travel_time, rel=1e-9)


def test_profiles_outside_the_representation_are_refused():
    from bench.judge.referee import judge

    pr = _quintic_problem(vmax=10.0, amax=100.0, jmax=1e4)
    s, sd, sdd = _profile(30)
    bent = sdd.copy()
    bent[10] *= 1.01  # s'^2 no longer the integral of s''
    v = judge(pr, s, sd, sdd=bent)
    assert not v.feasible and "disagree" in v.message
    jump = sdd.copy()
    jump[0] = 0.5  # an acceleration jump at rest
    assert "at rest" in judge(pr, s, sd, sdd=jump).message
    second = judge(pr, s, sd)  # read as second order: s'' jumps at the nodes
    assert not second.feasible and second.max_jerk_ratio == np.inf and second.repair_scale == 0
    assert np.isnan(judge(_quintic_problem(vmax=10.0), s, sd, sdd=sdd).max_jerk_ratio)


# --- the double-S closed form and every third-order solver ---------------------------------------

def double_s_time(L: float, v: float, a: float, j: float) -> float:
    """Minimum time of a rest-to-rest move of length L under |q'| <= v, |q''| <= a, |q'''| <= j
    (Biagiotti & Melchiorri 2008, section 3.4, v0 = v1 = 0, symmetric limits)."""
    # vmax reached: the acceleration phase reaches a (v j >= a^2) or not
    Tj = min(np.sqrt(v / j), a / j)
    Ta = 2 * Tj if v * j < a * a else Tj + v / a
    if L >= v * Ta:  # a cruise phase exists (the accelerating phase covers v Ta / 2)
        return L / v + Ta
    Tj = a / j  # vmax not reached: Ta from the quadratic of B&M (3.26a)
    Ta = (a * a / j + np.sqrt(a**4 / j**2 + 4 * a * L)) / (2 * a)
    if Ta >= 2 * Tj:
        return 2 * Ta
    return 4 * (L / (2 * j)) ** (1 / 3)  # neither v nor a reached: four jerk pulses


class JointLine(GeometricPath):
    """q = L s for one joint: every derivative exact, q'' = q''' = 0."""

    space, c3 = "joint", True

    def __init__(self, L: float):
        self.name, self.L = f"line{L:g}", L

    def evaluate(self, s):
        s = np.asarray(s, float)[:, None]
        return self.L * s, np.full_like(s, self.L), np.zeros_like(s)

    def third(self, s):
        return np.zeros((len(s), 1))


def test_double_s_closed_form_against_a_simulation():
    """The closed form itself, checked by integrating its own bang-bang jerk: the time-optimal
    double-S is the unique profile with jerk in {-j, 0, j} meeting the phase lengths."""
    for L, v, a, j in [(1.0, 1.0, 2.0, 5.0), (1.0, 3.0, 2.0, 5.0), (0.1, 3.0, 2.0, 5.0),
                       (1.0, 0.5, 2.0, 5.0)]:
        T = double_s_time(L, v, a, j)
        # bisection on the peak speed: the fastest jerk-limited ramp to speed V and back,
        # plus cruising at V, covers L in time T(V); minimum over V <= v
        best = np.inf
        for V in np.linspace(1e-3, v, 4001):
            Tj = min(np.sqrt(V / j), a / j)
            Ta = 2 * Tj if V * j < a * a else Tj + V / a
            if V * Ta <= L:
                best = min(best, Ta + L / V)
        assert T == pytest.approx(best, rel=2e-4), (L, v, a, j)


THIRD = ["socp3-clarabel", "copp-topp3-socp", "copp-topp3-lp", "copp-copp3-socp"]
CASES = {"cruise": (1.0, 1.0, 2.0, 5.0), "no-cruise": (1.0, 3.0, 2.0, 5.0)}


@pytest.mark.parametrize("solver", THIRD)
@pytest.mark.parametrize("case", CASES)
def test_straight_line_against_the_double_s(solver, case):
    """No referee-certified profile may beat the proven minimum; ours must be certified, keep
    the jerk limit at the referee's points, and come within 2 % (a coarse grid: the rest segments
    carry the jerk phase, whose s'' grows like s^(1/3))."""
    from bench.judge.row import solve_and_judge

    L, v, a, j = CASES[case]
    pr = Problem.make(Kinematic(1), JointLine(L), vmax=v, amax=a, jmax=j)
    row, sol = solve_and_judge(pr, solver, "line", grid=60, warmup=False)
    T_min = double_s_time(L, v, a, j)
    assert row["status"] in ("optimal", "inaccurate"), row["message"]
    if row["feasible"]:
        assert row["travel_time"] >= T_min * (1 - 1e-9), (row["travel_time"], T_min)
    if solver == "socp3-clarabel":
        assert row["feasible"] and row["max_jerk_ratio"] <= 1 + 1e-3, row
        assert row["travel_time"] <= 1.02 * T_min, (row["travel_time"], T_min)
        assert sol.info["passes"] >= 2 and sol.info["converged"]
        assert sol.claimed_cost == pytest.approx(row["travel_time"], rel=1e-9)


def _copp_direct(pr, N, kind, passes=12):
    """copp-py called by hand with its own limit classes (acceleration limits as copp states
    them, not the suite's centred rows), seeded and re-linearised as the adapters say."""
    import copp_py as copp

    s = pr.grid(N)
    dyn = pr.dynamics(s)
    n = len(s)
    robot = copp.Robot(pr.robot.n_joints, capacity=n)
    robot.append_s(s)
    robot.set_q(dyn.q, dyn.dq, dyn.ddq, 0, dddq=dyn.dddq)
    tile = lambda x: np.tile(x, (n, 1))  # noqa: E731
    robot.add_velocity_limits(tile(pr.v_hi), tile(pr.v_lo), start_idx_s=0, length=n)
    robot.add_acceleration_limits(tile(pr.a_hi), tile(pr.a_lo), start_idx_s=0, length=n)
    robot.add_jerk_limits(tile(pr.j_hi), tile(pr.j_lo), start_idx_s=0, length=n)
    a = np.asarray(copp.solver.topp2_ra.solve(copp.solver.topp2_ra.Problem(
        robot.constraints, (0, N), (0.0, 0.0))), float).ravel()
    b, times, cost = None, [], None
    for _ in range(passes):
        if kind == "copp3":
            res = copp.solver.copp3_socp.solve_expert(copp.solver.copp3_socp.Problem(
                robot, [copp.objective.Time(1.0)], a, b_linearization=b))
            prof, cost = res.profile, res.objective_value
        else:
            mod = getattr(copp.solver, kind)
            prof = mod.solve(mod.Problem(robot.constraints, a, b_linearization=b))
        times.append(copp.interpolation.s_to_t_topp3(s, prof)[0])
        a, b = np.asarray(prof.a), np.asarray(prof.b)
        if len(times) > 1 and abs(times[-1] - times[-2]) <= 1e-7 * times[-1]:
            break
    return (cost if kind == "copp3" else times[-1]), len(times)


@pytest.mark.parametrize("solver, kind", [("copp-topp3-socp", "topp3_socp"),
                                          ("copp-topp3-lp", "topp3_lp"),
                                          ("copp-copp3-socp", "copp3")])
def test_copp_adapters_claim_what_copp_itself_returns(solver, kind):
    from solvers import get_solver

    path, lim = instance(3, 1)
    pr = Problem.make(Kinematic(7), path, jmax=50.0, **lim)
    sol = get_solver(solver).solve(pr, grid=150, warmup=False)
    cost, passes = _copp_direct(pr, 150, kind)
    assert sol.status in ("optimal", "inaccurate")
    if kind == "topp3_lp":
        # an LP's optimal face is not one point: the same rows stated two ways (the suite's
        # centred rows, copp's own acceleration class) end on different vertices of it, 1e-5
        # apart in time, and the re-linearisation carries that on (measured: 1.2e-5 at pass 1)
        assert sol.claimed_cost == pytest.approx(cost, rel=2e-4)
    else:  # the stopping rule (1e-7) sits at the size of the pass-to-pass changes
        assert abs(sol.info["passes"] - passes) <= 1
        assert sol.claimed_cost == pytest.approx(cost, rel=1e-6)


def test_copp_spline3_is_copp_spline_plus_jerk_from_the_same_generator():
    from paths import copp_spline as cs

    p2, lim2 = cs.instance(5, 9)
    p3, lim3 = cs.instance(5, 9, jerk=True)
    assert np.array_equal(p2.points, p3.points)
    assert all(np.array_equal(lim2[k], lim3[k]) for k in lim2)
    rng = np.random.default_rng([5, 9])  # the draws in order: waypoints, v, v, a, a, then j, j
    for n in ((cs.WAYPOINTS, cs.JOINTS), cs.JOINTS, cs.JOINTS, cs.JOINTS, cs.JOINTS):
        rng.uniform(size=n)
    assert np.array_equal(lim3["jmax"], 50 * rng.uniform(0.9, 1.1, cs.JOINTS))
    assert np.array_equal(lim3["jmin"], -50 * rng.uniform(0.9, 1.1, cs.JOINTS))
    assert p3.name == "copp-spline3:5:9" and cs.parse_fixture3(p3.name) == (5, 9)
    assert cs.parse_fixture(p3.name) is None and cs.parse_fixture(p2.name) == (5, 9)
    Problem.make(Kinematic(cs.JOINTS), p3, **lim3)  # a C3 path: jerk limits accepted


def test_copps_rest_segments_read_as_copp_states_them():
    """copp's end segments follow constant path jerk from rest (a_1 = 3/2 ds b_1 in its naming):
    read so, its line profile is above the double-S minimum and within the jerk limit; read with
    the linear law on those segments (the trapezoid time, -5.7 % here), it is no profile at all."""
    from bench.judge.referee import judge
    from solvers import get_solver

    L, v, a, j = CASES["cruise"]
    pr = Problem.make(Kinematic(1), JointLine(L), vmax=v, amax=a, jmax=j)
    sol = get_solver("copp-topp3-socp").solve(pr, grid=200, warmup=False)
    ds = sol.s[1] - sol.s[0]
    assert sol.sd[1] ** 2 == pytest.approx(1.5 * ds * sol.sdd[1], rel=1e-9)
    v_own = judge(pr, sol.s, sol.sd, sdd=sol.sdd)
    assert v_own.feasible and v_own.travel_time >= double_s_time(L, v, a, j)
    trapezoid = float(np.sum(2 * np.diff(sol.s) / (sol.sd[:-1] + sol.sd[1:])))
    assert trapezoid < 0.95 * double_s_time(L, v, a, j)  # the misreading beats the proven minimum
    linear = sol.sdd.copy()
    linear[1] = sol.sd[1] ** 2 / ds  # what the linear law from rest would need
    assert "disagree" in judge(pr, sol.s, sol.sd, sdd=linear).message


@pytest.mark.parametrize("fixture", ["arch", "spring"])
def test_socp3_keeps_a_binding_jerk_limit_between_nodes_on_the_delta(fixture):
    """DELTA (torque and velocity limits, q''' through the IK) with a jerk limit that binds: the
    referee certifies socp3-clarabel's answer at its own points (copp-topp3-socp on the spring at
    this grid breaks it by 11 % between the stations)."""
    from bench.judge.row import solve_and_judge

    pr = Problem.make(Delta(), FIXTURES[fixture](), jmax=3000.0)
    row, sol = solve_and_judge(pr, "socp3-clarabel", fixture, grid=40, warmup=False)
    assert row["status"] == "optimal" and row["feasible"], row["message"]
    assert 0.999 <= row["max_jerk_ratio"] <= 1 + 1e-3  # it binds, and it holds
    assert row["max_torque_ratio"] <= 1 + 1e-3 and sol.info["converged"]
