"""The referee against hand-computed cases, flagging and repairing."""

import numpy as np
import pytest

from bench.judge.referee import judge, reconstruct
from paths import get_fixture
from solvers.problem import Problem


def test_constant_speed_profile_by_hand(robot):
    """Cruise at s' = v between ramps on the first and last segment: time and torques by hand."""
    pr = Problem.make(robot, get_fixture("line"), kappa=1.0)
    N, v = 100, 1.5
    s = np.linspace(0, 1, N + 1)
    sd = np.full(N + 1, v)
    sd[0] = sd[-1] = 0.0
    verdict = judge(pr, s, sd)
    ds = 1.0 / N
    # each end segment: from 0 to v with constant acceleration, dt = 2 ds / v; cruise (N - 2) ds / v
    assert verdict.travel_time == pytest.approx((N - 2) * ds / v + 2 * (2 * ds / v), rel=1e-12)
    assert verdict.feasible and verdict.repair_scale == 1.0
    # in the cruise the line has p'' = 0: tau = c s'^2 + g exactly, a closed form to compare with
    smp = reconstruct(pr, s, sd)
    cruise = (smp.s > 0.02) & (smp.s < 0.98)
    d = pr.dynamics(smp.s[cruise])
    np.testing.assert_allclose(smp.tau[cruise], d.c * v**2 + d.g, rtol=1e-12, atol=1e-12)


def test_energy_cost_of_slow_motion_is_gravity_work(robot):
    """kappa = 0 at very low speed: J ~ integral (g / tau_max)^2 dt, dominated by holding torque."""
    pr = Problem.make(robot, get_fixture("line"), kappa=0.0)
    s = np.linspace(0, 1, 201)
    v = 0.05
    sd = np.full_like(s, v)
    sd[0] = sd[-1] = 0
    verdict = judge(pr, s, sd)
    mid = np.linspace(0, 1, 20001)
    g = pr.dynamics(mid).g / pr.tau_max
    expected = np.trapezoid((g**2).sum(1), mid) / v
    assert verdict.cost == pytest.approx(expected, rel=2e-2)


def test_too_fast_profile_is_flagged_and_repaired(robot):
    pr = Problem.make(robot, get_fixture("arch"))
    s = np.linspace(0, 1, 81)
    sd = 40 * np.sin(np.pi * s)  # far beyond the limits
    v = judge(pr, s, sd)
    assert not v.feasible
    assert v.max_torque_ratio > 1.5 or v.max_velocity_ratio > 1.5
    lam = v.repair_scale
    assert 0 < lam < 1
    fixed = judge(pr, s, lam * sd)
    assert fixed.feasible
    assert max(fixed.max_torque_ratio, fixed.max_velocity_ratio) == pytest.approx(1.0, abs=1e-9)
    assert v.repaired_cost == pytest.approx(fixed.cost, rel=1e-12)
    # and no larger scale is feasible: the repair is the largest one
    worse = judge(pr, s, lam * 1.002 * sd)
    assert max(worse.max_torque_ratio, worse.max_velocity_ratio) > 1.0 + 1e-4


def test_limit_broken_between_nodes_is_seen(robot):
    """A profile legal at its nodes but not inside a segment is not feasible."""
    pr = Problem.make(robot, get_fixture("arch"), vmax=20.0)
    s = np.linspace(0, 1, 3)  # coarse: nodes at 0, 0.5, 1
    d = pr.dynamics(s)
    sd = np.array([0.0, 0.999 * float(pr.speed_limit(d)[1]), 0.0])
    node_ratio = np.abs(d.dq[1] * sd[1]) / pr.vmax
    assert node_ratio.max() < 1
    v = judge(pr, s, sd)
    assert v.max_velocity_ratio > 1.0 + 1e-3 and not v.feasible


def test_gravity_beyond_limits_cannot_be_repaired(robot):
    pr = Problem.make(robot, get_fixture("line"), tau_max=0.3)
    s = np.linspace(0, 1, 51)
    sd = np.sin(np.pi * s)
    v = judge(pr, s, sd)
    assert not v.feasible and v.repair_scale == 0.0 and v.verified_cost == float("inf")


def test_not_at_rest_is_not_feasible(robot):
    pr = Problem.make(robot, get_fixture("line"))
    s = np.linspace(0, 1, 11)
    v = judge(pr, s, np.full(11, 0.5))
    assert not v.rest_to_rest and not v.feasible


def test_bad_profiles_raise(robot):
    pr = Problem.make(robot, get_fixture("line"))
    with pytest.raises(ValueError):
        judge(pr, np.array([0, 0.6, 0.5, 1.0]), np.zeros(4))
    with pytest.raises(ValueError):
        judge(pr, np.linspace(0, 1, 4), np.array([0, -1, 1, 0.0]))


@pytest.mark.parametrize("kw", [dict(kappa=1.5), dict(kappa=-0.1), dict(tau_max=0),
                                dict(vmax=-2), dict(tf=0)])
def test_bad_problem_values(robot, kw):
    with pytest.raises(ValueError):
        Problem.make(robot, get_fixture("line"), **kw)
