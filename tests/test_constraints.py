"""One constraint form for every limit (issue 10): rows lo <= a s'' + b s'^2 + c <= hi, checked on
one-joint problems whose time optimum is known in closed form, asymmetric limits included, by
every solver and the referee; joint-space CSV paths and their errors."""

import numpy as np
import pytest

from bench.cli import main
from bench.judge.referee import judge
from bench.judge.row import solve_and_judge
from paths import PathError, load_path, read_path_csv
from paths.csv_path import SplinePath
from robots import Kinematic
from robots.base import PathDynamics, Robot
from solvers.problem import Problem

L = 4.0  # rad: the joint moves from 0 to +-L along a straight joint-space path


def straight(sign: float, n: int = 1) -> SplinePath:
    pts = np.linspace(0, sign * L, 5)[:, None] * np.ones(n)
    return SplinePath("straight", pts, space="joint")  # collinear, evenly spaced: q = q0 + q' s


def trapezoid(dist: float, v: float, a_up: float, a_down: float) -> float:
    """Rest-to-rest time over `dist` at speed cap v, accelerating at a_up, braking at a_down."""
    ramp = v * v / (2 * a_up) + v * v / (2 * a_down)
    if dist >= ramp:
        return dist / v + v / (2 * a_up) + v / (2 * a_down)
    peak = np.sqrt(2 * dist * a_up * a_down / (a_up + a_down))
    return peak / a_up + peak / a_down


class Lift(Robot):
    """One joint lifting a load: tau = M q'' + G with q = L s (m = M L, c = 0, g = G), a joint-space
    robot with dynamics, so its torque rows are the only limit besides the velocity."""

    name, n_joints, space = "lift", 1, "joint"
    M, G = 2.0, 3.0
    default_tau_max, default_vmax = 10.0, 5.0  # the speed cap stays above the bang-bang peak

    def inverse_kinematics(self, p):
        return np.asarray(p, float)

    def path_dynamics(self, p, dp, ddp, s=None):
        q, dq, ddq = (np.asarray(x, float) for x in (p, dp, ddp))
        return PathDynamics(s=np.asarray(s, float), q=q, dq=dq, ddq=ddq, m=self.M * dq,
                            c=self.M * ddq, g=np.full_like(q, self.G))


# a DP's speed levels must be much finer than the largest speed step one segment allows
# (2 s' d(s') <= 2 s''_max ds): its answer then converges slowly from above (2.3 % over at 200 x
# 400 on the lift, 0.6 % at 100 x 1600; 2.8 % where it brakes 13x harder than it accelerates):
# within 4 %, still far from what a symmetric reading of the limits would give (a factor ~2)
DP = {"grid": 100, "nv": 1600}
DP_TOL = 0.04
SOLVERS = [("copp-ra", {}), ("toppra", {}), ("socp-clarabel", {}), ("socp-cvxpy", {}),
           ("socp-casadi", {}), ("copp-socp", {}), ("shin", DP), ("singh-modified", DP), ("idp", {})]


@pytest.mark.parametrize("solver, extra", SOLVERS, ids=[s for s, _ in SOLVERS])
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["up", "down"])
def test_asymmetric_velocity_and_acceleration_limits(solver, extra, sign):
    """v in [-1, 2], a in [-3, 5]: moving up, the cap is 2, it accelerates at 5 and brakes at 3;
    moving down, the cap is 1, it accelerates at 3 and brakes at 5."""
    pr = Problem.make(Kinematic(1), straight(sign), vmax=2.0, vmin=-1.0, amax=5.0, amin=-3.0)
    exact = trapezoid(L, 2.0, 5.0, 3.0) if sign > 0 else trapezoid(L, 1.0, 3.0, 5.0)
    row, _ = solve_and_judge(pr, solver, "straight", warmup=False, **{"grid": 400, **extra})
    assert row["status"] == "optimal" and row["feasible"], row
    tol = DP_TOL if solver in ("shin", "singh-modified") else 2e-3  # the DPs' speed grid is coarse
    assert exact <= row["cost"] * (1 + 1e-6) and row["cost"] == pytest.approx(exact, rel=tol)
    assert row["max_accel_ratio"] <= 1 + 1e-3 and row["max_velocity_ratio"] <= 1 + 1e-3


@pytest.mark.parametrize("solver, extra", SOLVERS, ids=[s for s, _ in SOLVERS])
def test_asymmetric_torque_limits(solver, extra):
    """tau = M q'' + G in [-4, 10], G = 3: the joint accelerates at (10 - 3) / M = 3.5 and brakes
    at (4 + 3) / M = 3.5 -- and with tau in [-10, 4] at 0.5 and 6.5 (the load helps braking)."""
    robot = Lift()
    for lo, hi in ((-4.0, 10.0), (-10.0, 4.0)):
        pr = Problem.make(robot, straight(1.0), tau_max=hi, tau_min=lo)
        a_up, a_down = (hi - robot.G) / robot.M, (robot.G - lo) / robot.M
        exact = trapezoid(L, 5.0, a_up, a_down)
        row, _ = solve_and_judge(pr, solver, "straight", warmup=False, **{"grid": 400, **extra})
        assert row["status"] == "optimal" and row["feasible"], (lo, hi, row)
        tol = DP_TOL if solver in ("shin", "singh-modified") else 2e-3
        assert row["cost"] == pytest.approx(exact, rel=tol), (lo, hi)
        assert row["max_torque_ratio"] <= 1 + 1e-3


def test_the_referee_measures_each_row_against_its_own_bound():
    """A profile at 1.5 rad/s upward is within v_hi = 2 but 1.5x over the limit when reversed."""
    up = Problem.make(Kinematic(1), straight(1.0), vmax=2.0, vmin=-1.0)
    down = Problem.make(Kinematic(1), straight(-1.0), vmax=2.0, vmin=-1.0)
    s = np.linspace(0, 1, 101)
    sd = 1.5 / L * np.sqrt(np.minimum(1.0, np.minimum(s, 1 - s) * 50))  # ramps, then 1.5 rad/s
    assert judge(up, s, sd).max_velocity_ratio == pytest.approx(0.75, rel=1e-9)
    v = judge(down, s, sd)
    assert v.max_velocity_ratio == pytest.approx(1.5, rel=1e-9) and not v.feasible
    assert v.repair_scale == pytest.approx(1 / 1.5, rel=1e-9)


def test_limit_rows_are_the_kinds_in_order_with_their_centres():
    pr = Problem.make(Lift(), straight(1.0), tau_max=10.0, tau_min=-4.0, amax=5.0, amin=-3.0)
    d = pr.grid_dynamics(10)
    rows = pr.limit_rows(d)
    assert rows.kind == ("torque", "acceleration") and rows.joint == (0, 0)
    assert rows.h.tolist() == [7.0, 4.0]  # (hi - lo) / 2
    np.testing.assert_allclose(rows.c[:, 0], Lift.G - 3.0)  # g - (hi + lo) / 2
    np.testing.assert_allclose(rows.c[:, 1], -1.0)
    np.testing.assert_allclose(rows.a[:, 1], d.dq[:, 0])
    np.testing.assert_allclose(rows.b[:, 1], d.ddq[:, 0])


def test_mixed_cost_without_dynamics_is_unsupported():
    pr = Problem.make(Kinematic(1), straight(1.0), kappa=0.5)
    for solver in ("socp-clarabel", "shin", "copp-socp"):
        row, _ = solve_and_judge(pr, solver, "straight", grid=50, warmup=False,
                                 **({"nv": 20} if solver == "shin" else {}))
        assert row["status"] == "unsupported" and "no dynamics" in row["message"]
    with pytest.raises(ValueError, match="no dynamics"):
        Problem.make(Kinematic(1), straight(1.0), tau_max=1.0)


# --- joint-space paths ---------------------------------------------------------------------------
def test_a_joint_space_csv_reads_as_the_spline_through_its_rows(tmp_path):
    f = tmp_path / "q.csv"
    f.write_text("q1,q2,s\n0,0,0\n0.1,0.3,1\n0.5,0.2,2\n0.7,-0.1,3\n")
    path = read_path_csv(f)
    assert path.space == "joint" and path.points.shape == (4, 2)
    q, dq, ddq = path.evaluate(np.array([0.0, 1 / 3, 1.0]))
    np.testing.assert_allclose(q, [[0, 0], [0.1, 0.3], [0.7, -0.1]], atol=1e-12)
    h = 1e-6  # derivatives against finite differences
    s = np.array([0.4])
    np.testing.assert_allclose(path.evaluate(s)[1], (path(s + h) - path(s - h)) / (2 * h), rtol=1e-6)
    assert np.abs(ddq[[0, -1]]).max() < 1e-9  # natural ends, as for Cartesian paths


@pytest.mark.parametrize("text, needle", [
    ("q1,q3\n0,0\n1,1\n2,2\n3,3\n", "must be q1..q2"),
    ("q1,q1\n0,0\n1,1\n2,2\n3,3\n", "must be q1..q2"),
    ("q1,q2,t\n0,0,0\n1,1,1\n2,2,2\n3,3,3\n", "unexpected or repeated column(s) t"),
    ("q1,q2\n0,0\n1,x\n2,2\n3,3\n", "line 3: column q2 is not a number"),
    ("q1,q2\n0,0\n1,1\n1,1\n3,3\n", "line 4: point repeats the previous row"),
    ("q1,q2\n0,0\n1,1\n2,2000\n3,3\n", "line 4: column q2 = 2000 rad is out of range"),
])
def test_joint_csv_errors_name_the_line(tmp_path, text, needle):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(PathError) as e:
        load_path(csv=str(f))
    assert needle in str(e.value) and str(f) in str(e.value)


def test_a_joint_path_on_a_cartesian_robot_is_refused(tmp_path, capsys):
    f = tmp_path / "q.csv"
    f.write_text("q1,q2,q3\n0,0,0\n0.1,0.1,0\n0.2,0.3,0.1\n0.3,0.3,0.3\n")
    assert main(["solve", "--solver", "copp-ra", "--path-csv", str(f)]) == 2
    assert "a joint-space path, but delta takes cartesian-space paths" in capsys.readouterr().err
    assert main(["solve", "--robot", "kinematic", "--solver", "copp-ra", "--path-csv", str(f),
                 "--vmax", "1,2", "--json"]) == 2
    assert "--vmax: 2 values for 3 joints" in capsys.readouterr().err
    assert main(["solve", "--robot", "kinematic", "--solver", "copp-ra", "--path-csv", str(f),
                 "--vmax", "1,2,3", "--amax", "4", "--json"]) == 0
