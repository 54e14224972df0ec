"""The jerk fixtures: ur5-reach-quintic (the quintic through ur5-reach's waypoints) and the DELTA's C3
fixtures with a [limits] jmax (bench/configs/third_order.toml)."""

import subprocess
import sys

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from bench.sweep.config import load_config
from bench.sweep.runner import ROOT, make_problem
from paths import fixture_robot, get_fixture
from paths.arm_fixtures import WAYPOINTS
from solvers.problem import Problem


def test_ur5_reach_quintic_is_the_same_reach_at_rest_and_c3():
    """Through ur5-reach's waypoints at uniform s, q' = q'' = 0 at both ends, and its q''' the
    central difference of its q'' (1e-5 relative): a jerk limit is accepted on it, refused on the
    cubic ur5-reach."""
    path = get_fixture("ur5-reach-quintic")
    assert fixture_robot("ur5-reach-quintic") == fixture_robot("ur5-reach") == "ur5"
    pts = np.array(WAYPOINTS["ur5-reach"][1])
    q, dq, ddq = path.evaluate(np.linspace(0, 1, len(pts)))
    np.testing.assert_allclose(q, pts, atol=1e-12)
    np.testing.assert_allclose(dq[[0, -1]], 0, atol=1e-12)
    np.testing.assert_allclose(ddq[[0, -1]], 0, atol=1e-10)
    s, h = np.linspace(0.05, 0.95, 37), 1e-5
    fd = (path.evaluate(s + h)[2] - path.evaluate(s - h)[2]) / (2 * h)
    np.testing.assert_allclose(path.third(s), fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())
    robot = make_problem("ur5-reach", 1.0).robot
    Problem.make(robot, path, jmax=5000.0)
    with pytest.raises(ValueError):
        Problem.make(robot, get_fixture("ur5-reach"), jmax=5000.0)


def test_the_jerk_config_binds_on_both_robots():
    """bench/configs/third_order.toml's jmax (5000 rad/s^3) binds on the DELTA's arch and on the
    UR5: socp3-clarabel's answer at grid 40 reaches the limit (ratio >= 0.999) and keeps it
    between nodes (<= 1 + 1e-3), certified without repair."""
    cfg = load_config(ROOT / "bench" / "configs" / "third_order.toml")
    for fixture in ("arch", "ur5-reach-quintic"):
        assert fixture in cfg.fixtures
        row, _ = solve_and_judge(make_problem(fixture, 1.0, cfg.limits), "socp3-clarabel",
                                 fixture, warmup=False, grid=40)
        assert row["status"] == "optimal" and row["feasible"] and row["repair_scale"] == 1.0, row
        assert 0.999 <= row["max_jerk_ratio"] <= 1 + 1e-3, (fixture, row["max_jerk_ratio"])


def test_the_old_jerk_name_is_refused_naming_the_new_one():
    """`ur5-reach-jerk` carried no jerk limit; the fixture is `ur5-reach-quintic` now, and the old
    name says so in one line (exit 2) instead of being an unknown fixture."""
    p = subprocess.run([sys.executable, "-m", "bench", "solve", "--fixture", "ur5-reach-jerk",
                        "--solver", "toppra"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2 and p.stderr.count("\n") == 1
    assert "'ur5-reach-quintic'" in p.stderr and "--jmax" in p.stderr
