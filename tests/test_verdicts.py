"""The referee's verdict, field by field, on profiles whose every number is known by hand: one joint
moving L rad along a straight joint-space path (q = L s), so q' = L, the joint speed is L s' and a
cruise at s' = v takes 1 / v.  Each case is a branch of `judge`: a profile stopping inside the
path, malformed arrays, the end-speed tolerance, a missed deadline, a fixed boundary speed beyond
a limit (not repaired), a mixed cost (affine in kappa) and a robot without dynamics."""

import math

import numpy as np
import pytest

from bench.judge.referee import END_RTOL, TOL, judge
from paths.csv_path import SplinePath
from robots import Kinematic
from solvers.problem import Problem

L = 4.0
INF = float("inf")


def straight() -> SplinePath:
    return SplinePath("straight", np.linspace(0, L, 5)[:, None], space="joint")


def problem(vmax=2.0, v0=0.0, v1=0.0, **kw) -> Problem:
    return Problem.make(Kinematic(1), straight(), vmax=vmax, sd_start=v0, sd_end=v1, **kw)


def cruise(v: float, n: int = 41, rest: bool = True):
    s = np.linspace(0, 1, n)
    sd = np.full(n, v)
    if rest:
        sd[0] = sd[-1] = 0.0
    return s, sd


def test_a_profile_that_stops_inside_the_path_is_unusable_in_every_field():
    s, sd = cruise(0.2)
    sd[10] = sd[11] = 0.0  # a segment with zero speed at both ends: it never ends
    v = judge(problem(), s, sd)
    assert (v.travel_time, v.cost, v.repaired_cost, v.repaired_time) == (INF, INF, INF, INF)
    assert math.isnan(v.max_torque_ratio) and math.isnan(v.max_velocity_ratio)
    assert v.feasible is False and v.repair_scale == 0.0 and v.verified_cost == INF
    assert v.rest_to_rest is True and v.ends_match is True
    assert v.message == "profile stops inside the path (a segment with zero speed at both ends)"
    # the same with ends the problem does not fix: still judged, and the ends are named
    w = judge(problem(v0=0.5, v1=0.5), s, sd)
    assert w.ends_match is False and w.rest_to_rest is True and w.travel_time == INF


def test_two_nodes_are_a_profile_and_malformed_arrays_are_refused_one_by_one():
    assert judge(problem(), np.array([0.0, 1.0]), np.zeros(2)).travel_time == INF  # judged, no raise
    shaped = "a profile needs matching 1-D arrays s and sd with at least 2 nodes"
    for s, sd in ((np.zeros((2, 3)), np.zeros((2, 3))),  # 2-D, same shape
                  (np.linspace(0, 1, 3), np.zeros(4)),  # 1-D, lengths differ
                  (np.zeros(1), np.zeros(1))):  # one node
        with pytest.raises(ValueError) as e:
            judge(problem(), s, sd)
        assert str(e.value) == shaped
    nodes = "profile nodes must increase strictly from s = 0 to s = 1"
    for s in ([0.0, 0.5, 0.5, 1.0], [0.01, 0.5, 0.7, 1.0], [0.0, 0.5, 0.7, 0.99]):
        with pytest.raises(ValueError) as e:
            judge(problem(), np.array(s), np.zeros(4))
        assert str(e.value) == nodes
    with pytest.raises(ValueError) as e:
        judge(problem(), np.linspace(0, 1, 4), np.array([0.0, 0.1, np.nan, 0.0]))
    assert str(e.value) == "path speeds must be finite and non-negative"


def test_the_end_speed_tolerance_scales_with_the_top_speed():
    """An end speed within END_RTOL of the profile's top speed (or of the fixed boundary speed)
    matches; twice that does not."""
    top = 0.4
    for off, match in ((0.5, True), (2.0, False)):
        s, sd = cruise(top)
        sd[0] = sd[-1] = off * END_RTOL * top  # a rest end, left a little above zero
        v = judge(problem(), s, sd)
        assert v.ends_match is match and v.rest_to_rest is match, off
        v0 = 0.45  # a fixed (moving) boundary speed, the profile's top
        s, sd = cruise(v0, rest=False)
        sd[0] = v0 * (1 + off * END_RTOL)
        v = judge(problem(v0=v0, v1=v0), s, sd)
        assert v.ends_match is match and v.rest_to_rest is False, off


def test_a_wrong_start_and_end_are_both_named():
    s, sd = cruise(0.3)
    v = judge(problem(v0=0.25, v1=0.125), s, sd)
    assert v.message.split("; ") == [
        "profile starts at s' = 0, the problem fixes sd_start = 0.25",
        "profile ends at s' = 0, the problem fixes sd_end = 0.125"]
    assert v.feasible is False and v.repair_scale == 0.0 and v.verified_cost == INF
    assert (v.repaired_cost, v.repaired_time) == (INF, INF)


def test_a_deadline_counts_within_the_tolerance_and_is_named_when_missed():
    v = 0.4  # cruise at the boundary speed: T = 1 / v exactly
    s, sd = cruise(v, rest=False)
    T = 1 / v
    ok = judge(problem(v0=v, v1=v, tf=T / (1 + TOL / 2)), s, sd)  # over tf, within the tolerance
    assert ok.feasible is True and ok.message == ""
    late = judge(problem(v0=v, v1=v, tf=T / (1 + 2 * TOL)), s, sd)
    assert late.feasible is False and late.ends_match is True
    assert late.message.startswith(f"misses the deadline: T = {T:.6g} s > tf = ")
    # a wrong start and the deadline: both, in that order
    bad = judge(problem(v0=2 * v, v1=v, tf=T / (1 + 2 * TOL)), s, sd)
    parts = bad.message.split("; ")
    assert len(parts) == 2 and parts[0].startswith("profile starts") and parts[1].startswith("misses")
    assert bad.feasible is False and bad.ends_match is False


def test_beyond_a_limit_at_a_fixed_boundary_speed_every_field_and_the_worst_ratio():
    """A cruise at s' = v with the problem's end speeds v: T = 1 / v, joint speed L v, 10 % over
    the velocity limit -- reported, not repaired (a scale would change the boundary speeds)."""
    vmax = 2.0
    v = 1.1 * vmax / L
    s, sd = cruise(v, rest=False)
    r = judge(problem(vmax=vmax, v0=v, v1=v), s, sd)
    assert r.travel_time == pytest.approx(1 / v, rel=1e-12) and r.cost == r.travel_time
    assert r.max_velocity_ratio == pytest.approx(1.1, rel=1e-12) and math.isnan(r.max_torque_ratio)
    assert r.feasible is False and r.repair_scale == 0.0
    assert (r.repaired_cost, r.repaired_time) == (INF, INF)
    assert r.rest_to_rest is False and r.ends_match is True
    assert math.isnan(r.max_accel_ratio) and math.isnan(r.max_jerk_ratio)
    assert r.message.startswith("beyond a limit (worst ratio 1.1); not repaired")
    assert "sd_start = 0.55, sd_end = 0.55" in r.message
    # the worst ratio is an acceleration row's when that is the largest: a ramp from v to 2 v over
    # the middle segment, s'' = ((2v)^2 - v^2) / (2 ds), against amax / L
    s = np.linspace(0, 1, 41)
    sd = np.where(s < 0.5 - 1e-9, 0.2, 0.4)
    acc = L * (0.4**2 - 0.2**2) / (2 * (s[1] - s[0]))
    r = judge(problem(vmax=10.0, v0=0.2, v1=0.4, amax=acc / 3), s, sd)
    assert r.max_accel_ratio == pytest.approx(3.0, rel=1e-9)
    assert r.message.startswith("beyond a limit (worst ratio 3); not repaired")
    assert r.max_velocity_ratio == pytest.approx(0.16, rel=1e-12)


def test_within_limits_a_fixed_boundary_speed_is_feasible_as_given():
    v = 0.4
    s, sd = cruise(v, rest=False)
    r = judge(problem(v0=v, v1=v), s, sd)
    assert r.feasible is True and r.repair_scale == 1.0 and r.message == ""
    assert r.repaired_cost == r.cost == r.travel_time == pytest.approx(1 / v, rel=1e-12)
    assert r.repaired_time == r.travel_time and r.rest_to_rest is False


def test_without_dynamics_time_is_the_cost_and_an_energy_term_is_nan():
    s, sd = cruise(0.3)
    r = judge(problem(kappa=1.0), s, sd)
    assert r.cost == r.travel_time and math.isfinite(r.cost)
    assert math.isnan(judge(problem(kappa=0.5), s, sd).cost)


def test_the_mixed_cost_is_affine_in_kappa(robot):
    """J(kappa) = kappa T + (1 - kappa) E: J(1) is the travel time, J(1/2) the mean of J(0) and
    J(1), J(1/4) three quarters of J(0) plus a quarter of J(1)."""
    from paths import get_fixture

    s = np.linspace(0, 1, 81)
    sd = 2.0 * np.sin(np.pi * s) ** 0.5
    J = {k: judge(Problem.make(robot, get_fixture("arch"), kappa=k), s, sd) for k in (0, .25, .5, 1)}
    assert J[1].cost == J[1].travel_time
    assert J[0].cost > 0 and J[0].cost != pytest.approx(J[1].cost, rel=0.05)
    assert J[0.5].cost == pytest.approx((J[0].cost + J[1].cost) / 2, rel=1e-12)
    assert J[0.25].cost == pytest.approx(0.75 * J[0].cost + 0.25 * J[1].cost, rel=1e-12)


def _segment_profile(s):
    return 3.0 * np.sin(np.pi * s) ** 0.7  # rest to rest, far from any limit's shape


def test_the_samples_torques_rows_and_path_accelerations_from_the_dynamics_alone(robot):
    """At every sample: s'' is the segment's constant (s'_k+1^2 - s'_k^2) / (2 ds); the torque is
    PathDynamics.torque at the sample's own s; the torque ratio is |tau - centre| / half-width."""
    from bench.judge.referee import reconstruct
    from paths import get_fixture

    pr = Problem.make(robot, get_fixture("arch"), tau_max=[30, 35, 40], tau_min=[-20, -35, -50])
    s = np.linspace(0, 1, 31)
    sd = _segment_profile(s)
    smp = reconstruct(pr, s, sd)
    seg = np.repeat(np.diff(sd**2) / (2 * np.diff(s)), len(smp.s) // (len(s) - 1))
    np.testing.assert_allclose(smp.sdd, seg, rtol=1e-12)
    tau = pr.dynamics(smp.s).torque(seg, smp.sd**2)
    np.testing.assert_allclose(smp.tau, tau, rtol=1e-9, atol=1e-9)
    centre, half = (pr.tau_hi + pr.tau_lo) / 2, (pr.tau_hi - pr.tau_lo) / 2
    v = judge(pr, s, sd)
    assert v.max_torque_ratio == pytest.approx(np.max(np.abs(tau - centre) / half), rel=1e-9)
    # sample by sample, not only the worst one (near rest, where gravity alone decides it)
    assert smp.kind == ("torque",) * 3
    np.testing.assert_allclose(np.abs(smp.x + smp.c) / smp.h, np.abs(tau - centre) / half,
                               rtol=1e-9, atol=1e-12)


def test_at_a_breakpoint_each_segment_sees_its_own_side(robot):
    """adept's curvature jumps at its breakpoints: the segment that ends there is evaluated from
    the left, the one that starts there from the right (the dynamics a hair either side)."""
    from bench.judge.referee import reconstruct
    from paths import get_fixture

    path = get_fixture("adept")
    pr = Problem.make(robot, path)
    s = np.unique(np.r_[np.linspace(0, 1, 41), path.breakpoints])
    sd = _segment_profile(s)
    smp = reconstruct(pr, s, sd)
    P = len(smp.s) // (len(s) - 1)
    for b in path.breakpoints:
        k = int(np.flatnonzero(np.isclose(s, b, rtol=0, atol=1e-15))[0])
        for i, side in ((k * P - 1, -1), (k * P, 1)):  # the end of segment k-1, the start of k
            near = pr.dynamics(np.array([b + side * 1e-8])).torque(smp.sdd[i:i + 1], smp.sd[i:i + 1]**2)
            far = pr.dynamics(np.array([b - side * 1e-8])).torque(smp.sdd[i:i + 1], smp.sd[i:i + 1]**2)
            assert np.max(np.abs(far - near)) > 1e-3 * np.max(np.abs(near))  # the jump is real
            np.testing.assert_allclose(smp.tau[i], near[0], rtol=1e-5, atol=1e-6)


def test_a_repaired_verdict_keeps_the_profile_as_given(robot):
    """A rest-to-rest cruise 10 % over the velocity limit: time and cost are the profile's own (by
    hand), the repair scales it by 1 / 1.1 and its time by 1.1; at kappa = 1/2 the repaired cost is
    the cost of the scaled profile judged afresh."""
    from paths import get_fixture

    vmax, N = 2.0, 40
    v = 1.1 * vmax / L
    s, sd = cruise(v, n=N + 1)
    T = (N - 2) / N / v + 2 * (2 / N / v)  # the two end segments ramp at constant s''
    r = judge(problem(vmax=vmax), s, sd)
    assert r.travel_time == pytest.approx(T, rel=1e-12) and r.cost == r.travel_time
    assert r.rest_to_rest is True and r.feasible is False
    assert r.repair_scale == pytest.approx(1 / 1.1, rel=1e-12)
    assert r.repaired_time == pytest.approx(1.1 * T, rel=1e-12) and r.repaired_cost == r.repaired_time
    pr = Problem.make(robot, get_fixture("arch"), kappa=0.5)
    s = np.linspace(0, 1, 81)
    sd = 40 * np.sin(np.pi * s)  # far beyond the limits
    r = judge(pr, s, sd)
    assert 0 < r.repair_scale < 1
    again = judge(pr, s, r.repair_scale * sd)
    assert r.repaired_cost == pytest.approx(again.cost, rel=1e-12)
    assert r.repaired_time == pytest.approx(again.travel_time, rel=1e-12)


def test_one_fixed_boundary_speed_is_enough_to_forbid_the_repair():
    v = 1.1 * 2.0 / L
    s, sd = cruise(v, rest=False)
    sd[-1] = 0.0  # starts at the fixed speed v, ends at rest
    r = judge(problem(vmax=2.0, v0=v, v1=0.0), s, sd)
    assert r.ends_match is True and r.rest_to_rest is False
    assert r.repair_scale == 0.0 and r.message.startswith("beyond a limit")
    # and a missed deadline comes first in the message
    r = judge(problem(vmax=2.0, v0=v, v1=0.0, tf=0.5 / v), s, sd)
    parts = r.message.split("; ")
    assert parts[0].startswith("misses the deadline") and parts[1].startswith("beyond a limit")


def test_why_no_scale_repairs_it_is_said(robot):
    from paths import get_fixture

    pr = Problem.make(robot, get_fixture("line"), tau_max=0.3)  # below gravity's holding torque
    s = np.linspace(0, 1, 41)
    r = judge(pr, s, 0.5 * np.sin(np.pi * s))
    assert r.repair_scale == 0.0 and (r.repaired_cost, r.repaired_time) == (INF, INF)
    assert r.message == "gravity alone exceeds a torque limit: no speed scale repairs it"
    assert r.rest_to_rest is True and r.travel_time < INF


def test_jerk_limits_judge_a_third_order_profile_and_refuse_a_second_order_one():
    from test_third_order import _profile, _quintic_problem

    from bench.judge.referee import dense_profile

    s, sd, sdd = _profile(60)
    free = judge(_quintic_problem(vmax=10.0, amax=100.0, jmax=1e4), s, sd, sdd=sdd)
    j_peak = free.max_jerk_ratio * 1e4
    pr = _quintic_problem(vmax=10.0, amax=100.0, jmax=j_peak / 1.5)  # 50 % over: not within
    r = judge(pr, s, sd, sdd=sdd)
    assert r.feasible is False and r.max_jerk_ratio == pytest.approx(1.5, rel=1e-9)
    second = judge(pr, s, sd)  # no s'': s'' jumps at the nodes, no scale bounds the jerk
    assert second.max_jerk_ratio == INF and second.repair_scale == 0.0
    assert second.message == "a second-order profile under jerk limits: s'' jumps at the nodes"
    smp = dense_profile(pr, s, sd, sdd=sdd)  # the plots see the third-order reading
    assert smp.jerk is not None
    # 8 Gauss points and both ends a segment by default, as many as asked for otherwise
    assert len(dense_profile(pr, s, sd, points=3, sdd=sdd).t) * 10 == len(smp.t) * 5
