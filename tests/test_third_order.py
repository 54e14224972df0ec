"""Third order: q''' along paths, the referee's jerk, the jerk-limited solvers (docs/third_order.md).

Independent facts only: finite differences of q'' for q''', a time-domain differentiation of the
referee's own profile for its jerk, and the double-S closed form (Biagiotti & Melchiorri, 2008,
section 3.4) for the minimum time of a rest-to-rest move under v, a, j limits.
"""

from __future__ import annotations

import numpy as np
import pytest

from paths.base import FunctionPath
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
