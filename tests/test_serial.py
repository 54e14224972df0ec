"""Serial arms from URDF through Pinocchio (issue 11): the path dynamics against RNEA, a power
balance, toppra's own JointTorqueConstraint fed with pin.rnea, a fine-grid reference, every solver
on both arms, joint position limits, and the command line."""

import json

import numpy as np
import pinocchio as pin
import pytest

from bench.cli import main
from bench.judge.optimum import get_reference
from bench.judge.row import solve_and_judge
from bench.sweep.config import ConfigError, load_config
from paths import PathError, check_reachable, get_fixture, load_path
from paths.base import GeometricPath
from paths.random_paths import random_joint_path
from robots import get_robot
from solvers.problem import Problem

ARMS = [("ur5", "ur5-reach", 6), ("panda", "panda-reach", 7)]


@pytest.fixture(scope="module", params=ARMS, ids=[a for a, _, _ in ARMS])
def arm(request):
    name, fixture, joints = request.param
    robot = get_robot(name)
    assert robot.n_joints == joints
    return robot, Problem.make(robot, load_path(fixture=fixture, robot=robot)), fixture


def test_limits_are_the_urdfs(arm):
    robot, pr, _ = arm
    np.testing.assert_array_equal(pr.tau_hi, robot.model.effortLimit)
    np.testing.assert_array_equal(pr.v_hi, robot.model.velocityLimit)
    assert np.all(pr.tau_lo == -pr.tau_hi) and pr.a_hi is None  # the URDFs state no acceleration


def test_path_dynamics_reproduce_rnea_at_random_speeds(arm, rng):
    """tau = m s'' + c s'^2 + g against RNEA at q_dot = q' s', q_ddot = q' s'' + q'' s'^2."""
    robot, pr, _ = arm
    s = rng.uniform(0, 1, 40)
    d = pr.dynamics(s)
    sd, sdd = rng.uniform(0, 3, 40), rng.uniform(-20, 20, 40)
    mine = d.m * sdd[:, None] + d.c * (sd**2)[:, None] + d.g
    for k in range(40):
        qd, qdd = d.dq[k] * sd[k], d.dq[k] * sdd[k] + d.ddq[k] * sd[k] ** 2
        ref = pin.rnea(robot.model, robot.data, d.q[k], qd, qdd)
        np.testing.assert_allclose(mine[k], ref, rtol=0, atol=1e-9 * max(1.0, np.abs(ref).max()))


def test_power_balance_along_a_solved_trajectory(arm):
    """d/dt (kinetic + potential energy) = tau . q_dot along copp-ra's profile, with both energies
    from Pinocchio (computeKineticEnergy / computePotentialEnergy) and tau from the path dynamics."""
    robot, pr, fixture = arm
    row, sol = solve_and_judge(pr, "copp-ra", fixture, grid=200, warmup=False)
    assert row["status"] == "optimal" and row["feasible"]
    s, sd = sol.s, sol.sd
    a = np.diff(sd**2) / (2 * np.diff(s))  # constant s'' per segment
    dt = 2 * np.diff(s) / (sd[:-1] + sd[1:])
    h = 1e-6
    checked = 0
    for k in range(5, len(s) - 6, 17):  # interior segments, mid-segment in time
        t = np.array([0.5 * dt[k] - h, 0.5 * dt[k], 0.5 * dt[k] + h])
        sk = s[k] + sd[k] * t + 0.5 * a[k] * t**2
        sdk = sd[k] + a[k] * t
        d = pr.dynamics(sk)
        v = d.dq * sdk[:, None]
        ke, pe = robot.energies(d.q, v)
        dE = (ke[2] + pe[2] - ke[0] - pe[0]) / (2 * h)
        tau = d.m[1] * a[k] + d.c[1] * sdk[1] ** 2 + d.g[1]
        power = float(tau @ v[1])
        assert dE == pytest.approx(power, rel=1e-5, abs=1e-6 * np.abs(tau).max())
        checked += 1
    assert checked >= 5


def test_toppras_own_torque_constraint_with_pin_rnea_agrees(arm):
    """toppra's JointTorqueConstraint builds its rows from pin.rnea itself, on toppra's own spline
    of the same waypoints: its time optimum is trajbench's (copp-ra and toppra adapters)."""
    import toppra
    import toppra.algorithm as ta
    import toppra.constraint as tc

    robot, pr, fixture = arm
    path = pr.path
    tpath = toppra.SplineInterpolator(path.knots, path.points, bc_type="natural")

    def inv_dyn(q, v, a):
        return pin.rnea(robot.model, robot.data, q, v, a).copy()

    tau = np.stack([-robot.default_tau_max, robot.default_tau_max], 1)
    vel = np.stack([-robot.default_vmax, robot.default_vmax], 1)
    kind = tc.DiscretizationType.Interpolation
    cons = [tc.JointVelocityConstraint(vel), tc.JointTorqueConstraint(inv_dyn, tau,
                                                                       np.zeros(robot.n_joints), kind)]
    cons[0].set_discretization_type(kind)
    grid = np.linspace(0, 1, 401)
    algo = ta.TOPPRA(cons, tpath, gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = algo.compute_parameterization(0.0, 0.0)
    sd = np.maximum(sd, 0)
    T = float(np.sum(2 * np.diff(grid) / (sd[:-1] + sd[1:])))
    for solver in ("copp-ra", "toppra"):
        row, _ = solve_and_judge(pr, solver, fixture, grid=400, warmup=False)
        assert row["claimed_cost"] == pytest.approx(T, rel=1e-4), solver


def test_verified_costs_at_400_agree_with_a_fine_grid_reference(arm, tmp_path):
    robot, pr, fixture = arm
    for kappa, solvers in ((1.0, ("toppra", "socp-clarabel", "copp-ra")), (0.5, ("socp-clarabel",))):
        p = Problem.make(robot, pr.path, kappa=kappa)
        ref = get_reference(p, fixture, 1600, 3200, cache_dir=tmp_path)
        assert not ref["flagged"], ref["flags"]
        for solver in solvers:
            row, _ = solve_and_judge(p, solver, fixture, grid=400, warmup=False)
            assert row["feasible"] and abs(row["cost"] - ref["cost"]) / ref["cost"] < 5e-3, solver


@pytest.mark.parametrize("solver, params", [
    ("toppra", {}), ("copp-ra", {}), ("copp-socp", {}), ("socp-clarabel", {}), ("socp-cvxpy", {}),
    ("socp-casadi", {}), ("shin", {"grid": 80, "nv": 80}), ("singh-modified", {"grid": 80, "nv": 80}),
    ("singh-all", {"grid": 80, "nv": 80})])
def test_every_solver_solves_both_arms(arm, solver, params):
    robot, pr, fixture = arm
    row, _ = solve_and_judge(pr, solver, fixture, warmup=False, **{"grid": 400, **params})
    assert row["status"] == "optimal" and row["feasible"], row["message"]
    if solver.startswith("singh"):
        assert len(row["abs_diff_sums_deg"]) == robot.n_joints  # 6 or 7 candidate joints


class _Bulge(GeometricPath):
    """q3 rises to 3.3 rad mid-path: beyond the UR5 elbow's +-pi, between its ends."""

    space = "joint"
    name = "bulge"

    def evaluate(self, s):
        s = np.asarray(s, float)
        q = np.zeros((len(s), 6))
        q[:, 2] = 4 * 3.3 * s * (1 - s)
        dq, ddq = np.zeros_like(q), np.zeros_like(q)
        dq[:, 2], ddq[:, 2] = 4 * 3.3 * (1 - 2 * s), -8 * 3.3
        return q, dq, ddq


def test_a_path_leaving_the_joint_limits_is_refused_naming_s_and_the_joint(tmp_path):
    robot = get_robot("ur5")
    with pytest.raises(PathError, match=r"s = 0\.3\d+.*joint 3 \(elbow_joint\) = 3\.14\d+ rad leaves"):
        check_reachable(_Bulge(), robot)
    f = tmp_path / "out.csv"
    f.write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n0.1,0,1,0,0,0\n0.2,0,3.5,0,0,0\n0.3,0,1,0,0,0\n")
    with pytest.raises(PathError, match=r"line 4: .*joint 3 \(elbow_joint\) = 3\.5000 rad leaves"):
        load_path(csv=str(f), robot=robot)


def test_the_joint_space_corpus_stays_inside_the_limits():
    robot = get_robot("panda")
    for i in range(5):
        p = random_joint_path(2, i, robot)
        q = p(np.linspace(0, 1, 1001))
        assert np.all(q >= robot.q_lo) and np.all(q <= robot.q_hi)
        assert np.array_equal(p.points, random_joint_path(2, i, robot).points)


def test_the_command_line_on_an_arm(tmp_path, capsys):
    f = tmp_path / "ur5.csv"
    f.write_text("q1,q2,q3,q4,q5,q6\n0,-1.2,1,-1.4,-1.57,0\n0.6,-1,0.8,-1.2,-1.3,0.4\n"
                 "1.2,-0.8,0.4,-1,-1,0.8\n1.6,-1.1,0.9,-1.3,-1.5,1.2\n")
    for solver in ("toppra", "copp-ra", "socp-clarabel"):
        capsys.readouterr()
        assert main(["solve", "--robot", "ur5", "--path-csv", str(f), "--solver", solver,
                     "--json"]) == 0
        row = json.loads(capsys.readouterr().out)
        assert row["status"] == "optimal" and row["feasible"]
    # a list of limits, one per joint: halving the wrists' torque can only slow the motion
    assert main(["solve", "--robot", "ur5", "--path-csv", str(f), "--solver", "copp-ra", "--json",
                 "--tau-max", "150,150,150,14,14,14"]) == 0
    assert json.loads(capsys.readouterr().out)["cost"] >= row["cost"] * (1 - 1e-6)
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "ur5: 6 joints" in out and "panda: 7 joints" in out and "[150, 150, 150, 28, 28, 28]" in out
    # the fixture names its robot
    assert main(["solve", "--fixture", "panda-reach", "--solver", "copp-ra", "--json"]) == 0


def test_a_config_names_the_robot(tmp_path):
    f = tmp_path / "arm.toml"
    f.write_text('robot = "panda"\n[solvers.copp-ra]\ngrids = [100]\n')
    assert load_config(f).fixtures == ["panda-reach"]
    f.write_text('robot = "panda"\nfixtures = ["ur5-reach"]\n[solvers.copp-ra]\ngrids = [100]\n')
    with pytest.raises(ConfigError, match="fixture 'ur5-reach' is for ur5"):
        load_config(f)
    f.write_text('robot = "kuka"\n[solvers.copp-ra]\ngrids = [100]\n')
    with pytest.raises(ConfigError, match="robot: 'kuka' has no fixtures"):
        load_config(f)


def test_fixtures_are_inside_their_arms_limits():
    for name, fixture, _ in ARMS:
        check_reachable(get_fixture(fixture), get_robot(name))
