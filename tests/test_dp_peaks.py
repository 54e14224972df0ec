"""Sharp turning points and cusps: the paths (paths/robust_paths.py), the peak search
(solvers/interior_peaks.py), and the DPs' interior check that holds them with no repair.

Facts used: the paths are designed in joint space, so the DELTA's own inverse kinematics must give
the design back and finite differences of p must match p' and p''; the reversal is at S0 by
construction; and the referee (bench.judge.referee) is the judge of every answer.
"""

import numpy as np
import pytest

from bench.judge.referee import judge
from paths.robust_paths import EPS, S0, cusp_path, turning_point_path
from robots import get_robot
from solvers import get_solver, interior_peaks
from solvers.dp.interior import interior_rows
from solvers.problem import Problem


@pytest.fixture(scope="module")
def delta():
    return get_robot("delta")


@pytest.mark.parametrize("build", [turning_point_path, cusp_path])
def test_the_plate_path_is_the_joint_design(delta, build):
    path = build()
    s = np.linspace(0, 1, 1001)
    p, dp, ddp = path.evaluate(s)
    q, dq, ddq = path.joints(s)
    np.testing.assert_allclose(delta.inverse_kinematics(p), q, atol=1e-12)
    h = 1e-6  # central differences, away from the peak where p''' is O(1)
    x = np.array([0.1, 0.3, 0.8])
    pm, pp = path.evaluate(x - h), path.evaluate(x + h)
    px = path.evaluate(x)
    np.testing.assert_allclose((pp[0] - pm[0]) / (2 * h), px[1], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose((pp[1] - pm[1]) / (2 * h), px[2], rtol=1e-6, atol=1e-8)
    # the robot's path dynamics read the design's q' and q'' back from p' and p''
    dyn = delta.path_dynamics(p, dp, ddp)
    np.testing.assert_allclose(dyn.dq, dq, atol=1e-9)
    np.testing.assert_allclose(dyn.ddq, ddq, rtol=1e-6, atol=1e-6)


def test_which_joints_reverse_where():
    before, after = S0 - 5 * EPS, S0 + 5 * EPS
    tp = turning_point_path().joints(np.array([before, after]))[1]
    assert tp[0, 0] < 0 < tp[1, 0]  # joint 1 reverses ...
    assert np.all(np.sign(tp[0, 1:]) == np.sign(tp[1, 1:])) and np.all(tp[:, 1:] != 0)  # 2, 3 move
    cu = cusp_path().joints(np.array([before, S0, after]))[1]
    assert np.all(np.sign(cu[0]) == -np.sign(cu[2]))  # every joint reverses ...
    assert np.abs(cu[1]).max() < 1e-12  # ... at once, at S0


def test_bumps_are_told_from_smooth_samples():
    x = np.linspace(0.05, 0.95, 8)
    smooth = np.vstack([1 + 0.3 * x**2, np.cos(x), 2 + x])
    sharp = np.vstack([1 + 1 / (1 + ((x - 0.43) / 0.01) ** 2)])
    assert not interior_peaks.bumpy(smooth).any()
    assert interior_peaks.bumpy(sharp).all()


@pytest.mark.parametrize("build", [turning_point_path, cusp_path])
def test_the_peak_point_is_found_at_the_reversal(delta, build):
    """The segment holding S0 gets one more point, within EPS / 10 of S0; no other segment does."""
    pr = Problem.make(delta, build())
    for n in (80, 400):
        s = pr.grid(n)
        theta = interior_rows(pr, s, np.arange(3), True)[0]
        assert theta.shape[1] == 9
        k = int(np.searchsorted(s, S0) - 1)
        extra = theta[:, 8] != theta[:, 0]
        assert np.flatnonzero(extra).tolist() == [k]
        assert abs(s[k] + theta[k, 8] * (s[k + 1] - s[k]) - S0) < EPS / 10


@pytest.mark.parametrize("fixture", ["line", "arch", "spring", "adept", "ur5-reach",
                                     "panda-reach"])
def test_smooth_fixtures_get_no_peak_point(fixture):
    """No extra column on the default fixtures: the DPs' interior work there is what it was."""
    from bench.sweep.runner import make_problem

    pr = make_problem(fixture, 1.0)
    for n in (80, 400):
        assert interior_rows(pr, pr.grid(n), np.arange(pr.robot.n_joints), True)[0].shape[1] == 8


@pytest.mark.parametrize("name", ["idp", "shin", "singh-modified"])
@pytest.mark.parametrize("build", [turning_point_path, cusp_path])
def test_dps_need_no_repair_at_sharp_peaks_and_did_without_the_peak_point(delta, monkeypatch,
                                                                         name, build):
    pr = Problem.make(delta, build())
    sol = get_solver(name).solve(pr, warmup=False)
    assert sol.status == "optimal", sol.message
    v = judge(pr, sol.s, sol.sd)
    assert v.feasible and v.repair_scale == 1.0, v.message
    monkeypatch.setattr(interior_peaks, "BUMP", np.inf)  # the fixed points alone, as before
    old = get_solver(name).solve(pr, warmup=False)
    assert old.status == "optimal", old.message
    vo = judge(pr, old.s, old.sd)
    assert vo.max_torque_ratio > 1.05 and vo.repair_scale < 0.97, (vo.max_torque_ratio, name)
