"""drake-toppra: Drake's Toppra as Drake's users call it, checked against closed forms, a direct call
of Drake on the same problem, the s(t) Drake returns, and Pinocchio's dynamics of the same URDF."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from backends import MISSING

from paths import fixture_robot, load_path
from paths.base import GeometricPath
from robots import get_robot
from solvers import REGISTRY, get_solver
from solvers.phase_plane.drake_toppra import DRAKE_FAILURES, failure_status
from solvers.problem import Problem

ROOT = Path(__file__).resolve().parent.parent
needs_drake = pytest.mark.skipif(REGISTRY["drake-toppra"].unavailable() is not None,
                                 reason="pydrake (the drake extra) is not installed")


class JointLine(GeometricPath):
    """q(s) = q0 + s (q1 - q0): q' constant, q'' = 0."""

    space = "joint"

    def __init__(self, q0, q1):
        self.name, self.q0, self.dq = "jline", np.asarray(q0, float), np.subtract(q1, q0)

    def evaluate(self, s):
        s = np.asarray(s, float)[:, None]
        return self.q0 + s * self.dq, np.ones_like(s) * self.dq, np.zeros_like(s) * self.dq


def _one_joint(L, **limits):
    return Problem.make(get_robot("kinematic", n_joints=1), JointLine([0.0], [L]), **limits)


def trapezoid(L, v, a_up, a_down):
    """Rest-to-rest time over |L| with speed limit v, accelerating at a_up and braking at a_down."""
    d = v * v / 2 * (1 / a_up + 1 / a_down)  # distance spent speeding up and braking at full v
    if d <= L:
        return L / v + v / (2 * a_up) + v / (2 * a_down)
    peak = np.sqrt(2 * L / (1 / a_up + 1 / a_down))
    return peak / a_up + peak / a_down


@needs_drake
@pytest.mark.parametrize("discretization", ["interpolation", "collocation"])
@pytest.mark.parametrize("L,limits,v,up,down", [
    (1.3, {"vmax": 0.9, "amax": 2.3}, 0.9, 2.3, 2.3),  # reaches vmax: L/v + v/a
    (0.2, {"vmax": 0.9, "amax": 2.3}, 0.9, 2.3, 2.3),  # does not: 2 sqrt(L/a)
    (1.3, {"vmax": 0.9, "amax": 2.3, "amin": -1.1}, 0.9, 2.3, 1.1),  # asymmetric braking
    (-1.3, {"vmax": 2.0, "vmin": -0.7, "amax": 1.1, "amin": -2.3}, 0.7, 2.3, 1.1),  # moving down
])
def test_trapezoid_closed_form(discretization, L, limits, v, up, down):
    sol = get_solver("drake-toppra").solve(_one_joint(L, **limits), grid=1000,
                                           discretization=discretization)
    assert sol.status == "optimal", sol.message
    T = trapezoid(abs(L), v, up, down)
    # the grid's error: measured 7.2e-7 (first row), 4e-7 (the asymmetric ones), 2e-15 (no cruise)
    assert sol.claimed_cost == pytest.approx(T, rel=1e-5)
    assert sol.sd[0] == 0.0 and sol.sd[-1] == 0.0


def _segment_law(s, sd):
    return float(np.sum(2 * np.diff(s) / (sd[:-1] + sd[1:])))


@needs_drake
def test_equals_a_direct_call_of_drake_on_the_same_problem():
    """The UR5 on a straight joint-space line, with its torque and velocity limits: Drake called
    directly on Drake's own objects (an exact first-order-hold path, a plant parsed here from the
    URDF) gives the adapter's claimed cost to 1e-9, and its node speeds."""
    from pydrake.multibody.optimization import Toppra, ToppraDiscretization
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.trajectories import PiecewisePolynomial

    from robots.serial import ARMS, urdf_root

    robot = get_robot("ur5")
    q0 = np.array([0.1, -1.2, 1.0, -0.8, 0.5, 0.3])
    q1 = np.array([1.4, -0.4, 2.0, -1.9, 1.2, -0.6])
    problem = Problem.make(robot, JointLine(q0, q1))
    sol = get_solver("drake-toppra").solve(problem, grid=300)
    assert sol.status == "optimal", sol.message
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(urdf_root() / ARMS["ur5"][0]))  # the UR5 URDF has a world link
    plant.Finalize()
    path = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.stack([q0, q1], axis=1))
    tp = Toppra(path, plant, problem.grid(300))
    tp.AddJointVelocityLimit(-robot.default_vmax, robot.default_vmax)
    tp.AddJointTorqueLimit(-robot.default_tau_max, robot.default_tau_max,
                           ToppraDiscretization.kInterpolation)
    direct = tp.SolvePathParameterization()
    assert direct.end_time() == pytest.approx(sol.claimed_cost, rel=1e-9)
    speeds = [direct.EvalDerivative(direct.start_time(k), 1)[0, 0] for k in range(300)]
    assert np.allclose(speeds, sol.sd[:-1], rtol=1e-9, atol=1e-12)


def _our_s_of_t(s, sd, t):
    """s(t) of our segment law from the node speeds alone: constant s'' on each segment."""
    ds = np.diff(s)
    dt = 2 * ds / (sd[:-1] + sd[1:])
    tk = np.concatenate([[0.0], np.cumsum(dt)])
    k = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(ds) - 1)
    tau, sdd = t - tk[k], (sd[1:] ** 2 - sd[:-1] ** 2) / (2 * ds)
    return s[k] + sd[k] * tau + 0.5 * sdd[k] * tau**2, sd[k] + sdd[k] * tau


@needs_drake
@pytest.mark.parametrize("discretization", ["interpolation", "collocation"])
def test_drakes_s_of_t_is_our_profile(discretization):
    """What Drake's users run: PathParameterizedTrajectory(path, s(t)).  Sampled at 4000 times, its
    s(t), s'(t) and q'(t) are those of our profile built from the adapter's node speeds alone, and
    its end time is the segment law's sum (the curved Panda fixture, torque limits through the
    plant)."""
    from pydrake.multibody.optimization import Toppra, ToppraDiscretization
    from pydrake.trajectories import PathParameterizedTrajectory

    from solvers.phase_plane.drake_model import exact_path_class, plant_for

    robot = get_robot(fixture_robot("panda-reach"))
    problem = Problem.make(robot, load_path(fixture="panda-reach", robot=robot))
    sol = get_solver("drake-toppra").solve(problem, grid=200, discretization=discretization)
    assert sol.status == "optimal", sol.message
    assert sol.claimed_cost == pytest.approx(_segment_law(sol.s, sol.sd), rel=1e-12)
    plant, perm = plant_for(problem)
    dyn = problem.node_dynamics(sol.s)
    path = exact_path_class()(problem, dyn, perm)
    kind = getattr(ToppraDiscretization, "kInterpolation" if discretization == "interpolation"
                   else "kCollocation")
    tp = Toppra(path, plant, sol.s)
    tp.AddJointVelocityLimit(problem.v_lo[perm], problem.v_hi[perm])
    tp.AddJointTorqueLimit(problem.tau_lo[perm], problem.tau_hi[perm], kind)
    s_of_t = tp.SolvePathParameterization()
    moved = PathParameterizedTrajectory(path, s_of_t)
    t = np.random.default_rng(1).uniform(0, s_of_t.end_time(), 4000)
    ours, ours_sd = _our_s_of_t(sol.s, sol.sd, t)
    theirs = np.array([s_of_t.value(x)[0, 0] for x in t])
    theirs_sd = np.array([s_of_t.EvalDerivative(x, 1)[0, 0] for x in t])
    assert np.max(np.abs(theirs - ours)) < 1e-9 and np.max(np.abs(theirs_sd - ours_sd)) < 1e-8
    qd = np.array([moved.EvalDerivative(x, 1)[:, 0] for x in t])
    ours_qd = problem.dynamics(np.clip(ours, 0, 1)).dq * ours_sd[:, None]
    assert np.max(np.abs(qd - ours_qd)) < 1e-7


@needs_drake
def test_the_path_drake_sees_is_ours():
    """Its q' and q'' are the derivatives of its q (central differences) and the problem's own."""
    from solvers.phase_plane.drake_model import exact_path_class

    robot = get_robot("panda")
    problem = Problem.make(robot, load_path(fixture="panda-reach", robot=robot))
    path = exact_path_class()(problem, None, np.arange(7))
    h = 1e-5
    for s in (0.13, 0.5, 0.87):
        q = [path.value(s + d)[:, 0] for d in (-h, 0.0, h)]
        assert np.allclose(path.EvalDerivative(s, 1)[:, 0], (q[2] - q[0]) / (2 * h), atol=1e-6)
        assert np.allclose(path.EvalDerivative(s, 2)[:, 0], (q[2] - 2 * q[1] + q[0]) / h**2,
                           atol=1e-3)
        assert np.array_equal(path.EvalDerivative(s, 2)[:, 0], problem.dynamics(np.array([s])).ddq[0])
    assert (path.start_time(), path.end_time(), path.rows(), path.cols()) == (0.0, 1.0, 7, 1)


@needs_drake
@pytest.mark.parametrize("arm", ["ur5", "panda"])
def test_drakes_plant_has_pinocchios_dynamics(arm):
    """The plant Drake's torque limits read is the robot the referee judges: Drake's inverse
    dynamics (with gravity) equals Pinocchio's RNEA at random states."""
    from pydrake.multibody.tree import MultibodyForces

    from solvers.phase_plane.drake_model import arm_plant

    robot = get_robot(arm)
    plant, perm = arm_plant(arm, tuple(robot.joint_names))
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(robot.q_lo, robot.q_hi)
        v, a = rng.normal(size=robot.n_joints), rng.normal(size=robot.n_joints)
        plant.SetPositions(ctx, q[perm])
        plant.SetVelocities(ctx, v[perm])
        tau = plant.CalcInverseDynamics(ctx, a[perm], MultibodyForces(plant)) \
            - plant.CalcGravityGeneralizedForces(ctx)
        assert np.allclose(tau[np.argsort(perm)], robot.rnea(q, v, a), rtol=1e-9, atol=1e-9)


@needs_drake
def test_drakes_grid_rule_is_calc_grid_points():
    """grid_rule=drake: Drake's CalcGridPoints with its defaults.  On a line (q'' = 0) only its
    max_seg_length 0.05 and min_points 100 act: halving from 2 points to 33, then to 65 and 129."""
    sol = get_solver("drake-toppra").solve(_one_joint(1.3, vmax=0.9, amax=2.3), grid_rule="drake")
    assert sol.status == "optimal", sol.message
    assert np.allclose(sol.s, np.linspace(0, 1, 129), rtol=0, atol=1e-15)
    assert sol.claimed_cost == pytest.approx(trapezoid(1.3, 0.9, 2.3, 2.3), rel=1e-3)


@needs_drake
def test_a_failure_of_drake_is_a_row_with_its_message():
    """A start speed that cannot brake to rest within the path: Drake's backward pass says the
    initial velocity is not controllable and returns None -- an `infeasible` row with its words."""
    problem = _one_joint(0.05, vmax=0.9, amax=2.3, sd_start=17.0)  # stopping needs 3.1 > 1 of s
    sol = get_solver("drake-toppra").solve(problem, grid=200)
    assert sol.status == "infeasible"
    assert "Initial velocity not controllable" in sol.message and not sol.info.get("precheck")


def test_every_drake_failure_message_has_its_status():
    """Drake 1.51.1's failure messages (toppra.cc), each to the status the table gives; an unknown
    one is `failed`, never `optimal`."""
    said = {"Toppra failed to find lower bound of controllable set at knot 3/10.": "infeasible",
            "Toppra: Initial velocity not controllable. 25 not in (0, 0.4).": "infeasible",
            "Toppra failed to find the maximum path acceleration at knot 3186/4999.": "failed",
            "Toppra hit numerical issues. Found NaN sdot.": "failed",
            "something new": "failed"}
    assert {m: failure_status([m]) for m in said} == said
    assert {k for _, k in DRAKE_FAILURES} <= {"infeasible", "failed"}


@needs_drake
def test_the_delta_has_no_plant_so_its_torque_problems_are_unsupported():
    robot = get_robot("delta")
    sol = get_solver("drake-toppra").solve(Problem.make(robot, load_path(fixture="arch",
                                                                         robot=robot)), grid=50)
    assert sol.status == "unsupported" and "MultibodyPlant" in sol.message


HIDE = """
import sys
sys.modules["pydrake"] = None  # an import of it now fails, as on a machine without the extra
from bench.cli import main
sys.exit(main({argv!r}))
"""


def test_without_pydrake_only_drake_toppra_is_unavailable():
    def run(argv):
        return subprocess.run([sys.executable, "-c", HIDE.format(argv=argv)], cwd=ROOT,
                              capture_output=True, text=True, timeout=300)

    listing = run(["list"])
    assert listing.returncode == 0, listing.stderr
    lacked = set(MISSING) - {"drake-toppra"}  # what this machine lacks anyway
    flagged = [line for line in listing.stdout.splitlines()
               if "UNAVAILABLE" in line and line.split("UNAVAILABLE: ")[1].split()[0] not in lacked]
    assert len(flagged) == 1 and "drake-toppra" in flagged[0] and "pydrake" in flagged[0]
    res = run(["solve", "--fixture", "ur5-reach", "--solver", "drake-toppra", "--grid", "40",
               "--json"])
    row = json.loads(res.stdout)
    assert res.returncode == 0 and row["status"] == "unsupported" and "pydrake" in row["message"]
