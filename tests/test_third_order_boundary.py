"""Third order with boundary speeds, and ruckig as an exact peer on straight joint-space lines.

The oracle: Biagiotti & Melchiorri (2008) sec. 3.4, the double-S from (v0, a0 = 0) to (v1, a1 = 0)
under symmetric velocity, acceleration and jerk limits (paths.stress.double_s_time), in its two
closed-form cases with v0, v1 != 0 (vmax reached; vmax not reached but amax reached in both
phases); ruckig, an independent implementation, agrees with it to 1e-9.  Rest to rest it is
checked against test_third_order's own formula and simulation."""

from dataclasses import replace

import numpy as np
import pytest
from test_third_order import JointLine, double_s_time

from bench.judge.referee import judge
from bench.judge.row import solve_and_judge
from paths import get_fixture
from paths.csv_path import read_path_csv
from paths.stress import ProfilePath
from paths.stress import double_s_time as double_s
from robots import get_robot
from robots.kinematic import Kinematic
from solvers import get_solver
from solvers.problem import Problem

pytest.importorskip("ruckig")


# (h, vmax, amax, jmax, v0, v1): one cruises at vmax, one does not reach it (but reaches amax)
CASES = {"cruise": (1.5, 1.0, 2.0, 5.0, 0.4, 0.2), "no-cruise": (2.0, 3.0, 2.0, 5.0, 0.4, 0.2)}


def _line(case):
    h, v, a, j, v0, v1 = CASES[case]
    return Problem.make(Kinematic(1), JointLine(h), vmax=v, amax=a, jmax=j, sd_start=v0 / h,
                        sd_end=v1 / h), double_s(h, v, a, j, v0, v1)


def test_one_case_reaches_vmax_and_the_other_does_not():
    for case, binds in (("cruise", True), ("no-cruise", False)):
        h, v, a, j, v0, v1 = CASES[case]
        T, free = double_s(h, v, a, j, v0, v1), double_s(h, 10 * v, a, j, v0, v1)
        assert (T > free * (1 + 1e-3)) if binds else T == pytest.approx(free, rel=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_ruckig_is_the_closed_form_and_the_referee_reads_it_exactly(case):
    """ruckig's duration = B&M to 1e-9; the referee's time of its converted profile = its duration
    to 1e-9 (the conversion loses nothing), certified feasible with s'' = 0 at the moving ends."""
    pr, T = _line(case)
    row, sol = solve_and_judge(pr, "ruckig", "line", warmup=False)
    assert sol.status == "optimal" and sol.info["duration"] == pytest.approx(T, rel=1e-9)
    assert row["feasible"] and row["travel_time"] == pytest.approx(sol.info["duration"], abs=1e-9)
    assert abs(sol.sdd[0]) < 1e-12 and abs(sol.sdd[-1]) < 1e-12


@pytest.mark.parametrize("solver", ["socp3-clarabel", "copp-topp3-socp", "copp-topp3-lp",
                                    "copp-copp3-socp"])
@pytest.mark.parametrize("case", CASES)
def test_every_third_order_solver_against_the_double_s_with_boundary_speeds(solver, case):
    """Certified, the boundary speeds met, never below the proven minimum, and within 2 % of it at
    60 segments (measured 1.0 % and 1.8 %: the representation's jerk s' ds''/ds varies along a
    segment, so the loss is first order in the grid: 0.26 % and 0.45 % at 200)."""
    pr, T = _line(case)
    row, sol = solve_and_judge(pr, solver, "line", grid=60, warmup=False)
    assert row["status"] == "optimal" and row["feasible"], row
    assert sol.sd[0] == pytest.approx(pr.sd_start, rel=1e-9)
    assert sol.sd[-1] == pytest.approx(pr.sd_end, rel=1e-9)
    assert T * (1 - 1e-9) <= row["travel_time"] <= 1.02 * T, (row["travel_time"], T)


def test_ruckig_on_a_collinear_7_joint_csv_is_the_limiting_joints_double_s(tmp_path):
    """Rest to rest along a 7-joint line whose joint 3 is the tightest in speed, acceleration
    and jerk (relative to its travel): the time is that joint's own double-S (B&M sec. 3.4, v0 = v1
    = 0).  With random limits, where different joints limit different orders, it is the double-S
    of the path's limits (the tightest of each), slower than every joint's own."""
    rng = np.random.default_rng(7)
    q0, d = rng.uniform(-1, 1, 7), rng.uniform(-1.5, 1.5, 7)
    rows = q0 + np.outer(np.linspace(0, 1, 11), d)
    f = tmp_path / "line7.csv"
    with open(f, "w") as fh:
        fh.write(",".join(f"q{i + 1}" for i in range(7)) + "\n")
        fh.writelines(",".join(repr(float(x)) for x in r) + "\n" for r in rows)
    path = read_path_csv(f, interp="quintic")
    v, a, j = 4 * np.abs(d), 8 * np.abs(d), 30 * np.abs(d)
    v[2], a[2], j[2] = abs(d[2]), 2 * abs(d[2]), 5 * abs(d[2])  # joint 3: the limiting one
    pr = Problem.make(Kinematic(7), path, vmax=v, amax=a, jmax=j)
    row, sol = solve_and_judge(pr, "ruckig", "line7", warmup=False)
    T3 = double_s_time(abs(d[2]), v[2], a[2], j[2])
    assert sol.status == "optimal" and row["feasible"], row
    assert sol.info["duration"] == pytest.approx(T3, rel=1e-9)
    assert row["travel_time"] == pytest.approx(T3, rel=1e-9)
    v, a, j = rng.uniform(0.8, 1.2, 7), rng.uniform(1.5, 3, 7), rng.uniform(4, 12, 7)
    pr = Problem.make(Kinematic(7), path, vmax=v, amax=a, jmax=j)
    row, sol = solve_and_judge(pr, "ruckig", "line7", warmup=False)
    T = double_s_time(1.0, *(float(np.min(x / np.abs(d))) for x in (v, a, j)))
    assert row["feasible"] and row["travel_time"] == pytest.approx(T, rel=1e-9)
    assert T > max(double_s_time(abs(d[i]), v[i], a[i], j[i]) for i in range(7))


def test_ruckig_refuses_a_path_that_is_not_a_straight_line():
    bent = ProfilePath("bent", np.zeros(2), [(np.array([1.0, 0.0]), [1.0, 0.0]),
                                             (np.array([0.0, 0.5]), [1.0, 0.0, 0.0])])
    sol = get_solver("ruckig").solve(Problem.make(Kinematic(2), bent, vmax=1.0, amax=2.0, jmax=5.0),
                                     warmup=False)
    assert sol.status == "unsupported" and "straight joint-space lines" in sol.message
    assert "leaves the line" in sol.message


THIRD = ["socp3-clarabel", "copp-topp3-socp", "copp-topp3-lp", "copp-copp3-socp", "ruckig"]


@pytest.mark.parametrize("solver", THIRD)
def test_a_moving_end_whose_acceleration_breaks_a_limit_at_s_dd_0_is_infeasible(solver):
    """q = L (s + s^2): at s = 0 the joint acceleration is q' s'' + q'' s'^2, and s'' = 0 at a
    moving end leaves 2 L sd^2 = 4 > 3 rad/s^2 (some s'' < 0 would allow it: the second-order
    pre-check is silent)."""
    path = ProfilePath("bowl", np.zeros(1), [(np.array([1.0]), [1.0, 1.0, 0.0])])
    pr = Problem.make(Kinematic(1), path, vmax=10.0, amax=3.0, jmax=50.0, sd_start=np.sqrt(2.0))
    sol = get_solver(solver).solve(pr, grid=40, warmup=False)
    if solver == "ruckig":
        assert sol.status == "unsupported"  # not a line: q'' != 0
        return
    assert sol.status == "infeasible", sol.message
    assert "s'' = 0" in sol.message and "joint 1's acceleration is 4" in sol.message


def test_a_moving_end_whose_jerk_no_path_jerk_fixes_is_infeasible():
    """Joint 2 is q2 = c s^3: q2' = 0 at s = 0, so its jerk there is 6 c sd^3 whatever s'''."""
    path = ProfilePath("cubic", np.zeros(2), [(np.array([1.0, 0.0]), [1.0, 0.0]),
                                              (np.array([0.0, 1.0]), [1.0, 0.0, 0.0, 0.0])])
    pr = Problem.make(Kinematic(2), path, vmax=10.0, amax=50.0, jmax=5.0, sd_start=1.0)
    sol = get_solver("socp3-clarabel").solve(pr, grid=40, warmup=False)
    assert sol.status == "infeasible" and "joint 2's jerk is 6 rad/s^3 whatever" in sol.message


def test_the_referee_refuses_an_acceleration_at_a_moving_end():
    """A profile of constant s'' = c from sd_start (b = b0 + 2 c s: every relation holds) jumps
    in s'' at its moving start: not feasible, whatever else it keeps."""
    pr, _ = _line("cruise")
    s = np.linspace(0, 1, 41)
    for c, ok in ((0.0, True), (0.05, False)):
        sd = np.sqrt(pr.sd_start**2 + 2 * c * s)
        v = judge(replace(pr, sd_end=float(sd[-1])), s, sd, sdd=np.full_like(s, c))
        assert v.feasible == ok, v.message
    assert "at the moving start" in v.message


def test_the_energy_socp3_optimises_at_moving_ends_is_its_profiles_own():
    """kappa = 0.5 on the DELTA arch, leaving at 30 % and arriving at 20 % of the velocity-limit
    curve: Clarabel's objective is sum dt_k (kappa + (1 - kappa) mean |u|^2 at the segment's two
    ends), dt_k = 2 ds / (s'_k + s'_k+1).  Recomputed from the returned profile with the robot's
    own torques at the nodes -- the moving ends' s'^2 included -- it agrees to 1e-6; leaving the
    ends' s'^2 out of the end torques' constants (a bug this caught) moves it by 1e-4."""
    robot, path = get_robot("delta"), get_fixture("arch")
    cap = Problem.make(robot, path).speed_limit(robot.path_dynamics(*path.evaluate(np.array([0.0, 1.0]))))
    pr = Problem.make(robot, path, kappa=0.5, jmax=1e7, sd_start=0.3 * cap[0], sd_end=0.2 * cap[1])
    sol = get_solver("socp3-clarabel").solve(pr, grid=40, warmup=False)
    assert sol.status == "optimal"
    dyn = pr.dynamics(sol.s)
    u2 = (((dyn.m * sol.sdd[:, None] + dyn.c * sol.sd[:, None] ** 2 + dyn.g) / pr.tau_max) ** 2).sum(1)
    dt = 2 * np.diff(sol.s) / (sol.sd[:-1] + sol.sd[1:])
    J = float((dt * (0.5 + 0.5 * (u2[:-1] + u2[1:]) / 2)).sum())
    assert J == pytest.approx(sol.info["screening"][-1]["objective"], rel=1e-6)


def test_ruckig_refuses_what_it_cannot_state():
    line = JointLine(1.0)
    for kw, why in (({}, "no jerk limits"), ({"jmax": 5.0, "jmin": -4.0}, "symmetric")):
        sol = get_solver("ruckig").solve(Problem.make(Kinematic(1), line, vmax=1.0, amax=2.0, **kw),
                                         warmup=False)
        assert sol.status == "unsupported" and why in sol.message


def test_ruckig_says_why_a_boundary_speed_cannot_be():
    """Over the velocity limit: the pre-check's reason.  Braking 2 rad/s to rest at 0.3 rad/s^2
    needs more than the 4 rad path (2^2 / 0.6 = 6.7 rad even without the jerk limit): ruckig's
    fastest motion overshoots and comes back, and its fastest speed change needs > 1 of the path."""
    line = JointLine(4.0)
    over = Problem.make(Kinematic(1), line, vmax=2.0, amax=5.0, jmax=50.0, sd_start=0.6)
    sol = get_solver("ruckig").solve(over, warmup=False)
    assert sol.status == "infeasible" and "sd_start = 0.6 moves joint 1 at 2.4 rad/s" in sol.message
    brake = Problem.make(Kinematic(1), line, vmax=2.0, amax=0.3, jmax=50.0, sd_start=0.5)
    sol = get_solver("ruckig").solve(brake, warmup=False)
    assert sol.status == "infeasible" and "needs" in sol.message and not sol.has_profile


def test_screening_changes_nothing_at_moving_ends():
    """Row screening (a relaxation checked against every row) gives the full problem's answer at
    moving ends too: the same cost to 1e-6, the same pass count within one (measured 2e-8)."""
    pr, _ = _line("cruise")
    on, off = (get_solver("socp3-clarabel").solve(pr, grid=40, warmup=False, screen=sc)
               for sc in (True, False))
    assert on.status == off.status == "optimal"
    assert on.claimed_cost == pytest.approx(off.claimed_cost, rel=1e-6)
    assert abs(on.info["passes"] - off.info["passes"]) <= 1
