"""A second robot through the same interface, no solver touched: a Cartesian gantry.

Three prismatic axes carry one mass M (q = p), so tau = M (p'' + g e_z).  On a horizontal line of
length L with force limit F per axis and a velocity limit that does not bind, the time-optimal
motion is bang-bang on the x axis: s'' = +-F / (M L), T = 2 sqrt(M L / F) -- an analytic fact to
meet.  (vmax = 3 m/s puts the velocity-limit curve at s' = 7.5, above the bang-bang peak
sqrt(F / (M L)) = 6.1: Shin's levels span up to that curve, so a far-off limit would only thin them.)
"""

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from paths import FunctionPath
from robots.base import PathDynamics, Robot
from solvers.problem import Problem

M, F, L, G = 2.0, 30.0, 0.4, 9.81


class Gantry(Robot):
    name = "gantry"
    n_joints = 3
    default_tau_max = F
    default_vmax = 3.0

    def inverse_kinematics(self, p):
        return np.atleast_2d(np.asarray(p, float)).copy()

    def path_dynamics(self, p, dp, ddp, s=None):
        g = np.broadcast_to(M * G * np.array([0.0, 0.0, 1.0]), p.shape).copy()
        return PathDynamics(s=np.asarray(s, float), q=p.copy(), dq=dp.copy(), ddq=ddp.copy(),
                            m=M * dp, c=M * ddp, g=g)


def horizontal_line():
    a, b = np.array([0.0, 0.0, -0.3]), np.array([L, 0.0, -0.3])
    return FunctionPath("hline", lambda s: a + np.outer(s, b - a),
                        lambda s: np.tile(b - a, (len(s), 1)), lambda s: np.zeros((len(s), 3)))


@pytest.mark.parametrize("solver", ["toppra", "socp-clarabel", "socp-cvxpy", "socp-casadi",
                                    "copp-ra"])
def test_gantry_bang_bang_time(solver):
    pr = Problem.make(Gantry(), horizontal_line())
    row, _ = solve_and_judge(pr, solver, "hline", warmup=False, grid=400)
    assert row["status"] == "optimal" and row["feasible"]
    assert row["travel_time"] == pytest.approx(2 * np.sqrt(M * L / F), rel=2e-3)
    assert row["max_torque_ratio"] == pytest.approx(1.0, abs=2e-3)  # bang-bang: the x force saturates


def test_gantry_dp_approaches_bang_bang_as_its_speed_levels_refine():
    """Each step rounds s'^2 down to a level, losing up to 2 s' d(s') of the 2 ds a_max increment."""
    pr = Problem.make(Gantry(), horizontal_line())
    T = 2 * np.sqrt(M * L / F)
    gaps = [solve_and_judge(pr, "shin", "hline", warmup=False, grid=100, nv=nv)[0]["travel_time"] / T - 1
            for nv in (100, 400, 1600)]
    assert gaps[0] > gaps[1] > gaps[2] > 0 and gaps[2] < 0.01, gaps
