"""The DELTA model against REFERENCE.md's sanity values and independent physics checks."""

import numpy as np
import pytest

from robots import Delta, DeltaParams, UnreachableError

SANITY = [
    ((0.0, 0.0, -0.35), (3.5846, 3.5846, 3.5846), (-0.64626, -0.64626, -0.64626)),
    ((0.1, -0.05, -0.30), (-36.149, 15.536, -6.847), (-0.68702, -0.39561, -0.55775)),
    ((-0.12, 0.08, -0.42), (57.726, 12.608, 39.659), (-0.15442, -0.94099, -0.55064)),
]


def test_lumped_parameters(robot):
    P = robot.params
    assert P.I_b == pytest.approx(0.0057546, abs=1e-7)
    assert P.m_nt == pytest.approx(0.470, abs=1e-6)
    assert P.k_G == pytest.approx(0.0416, abs=1e-6)


@pytest.mark.parametrize("p, theta_deg, g_static", SANITY)
def test_sanity_values(robot, p, theta_deg, g_static):
    p = np.array([p])
    q = robot.inverse_kinematics(p)
    np.testing.assert_allclose(np.rad2deg(q[0]), theta_deg, atol=1e-3)
    zero = np.zeros_like(p)
    dyn = robot.path_dynamics(p, zero, zero)
    np.testing.assert_allclose(dyn.g[0], g_static, atol=1e-4)
    # the same static torque from the joint-space inverse dynamics
    np.testing.assert_allclose(robot.inverse_dynamics(q, zero, zero)[0], g_static, atol=1e-4)


def random_points(rng, n=200):
    return np.column_stack([rng.uniform(-0.12, 0.12, n), rng.uniform(-0.12, 0.12, n),
                            rng.uniform(-0.45, -0.30, n)])


def test_ik_fk_round_trip(robot, rng):
    p = random_points(rng)
    np.testing.assert_allclose(robot.forward_kinematics(robot.inverse_kinematics(p)), p,
                               atol=1e-12)


def test_unreachable_point_is_named(robot):
    p = np.array([[0, 0, -0.35], [0.0, 0.0, -0.70]])
    with pytest.raises(UnreachableError) as e:
        robot.inverse_kinematics(p)
    assert e.value.index == 1 and "-0.7000" in str(e.value)


def test_jacobian_matches_finite_differences(robot, rng):
    th = robot.inverse_kinematics(random_points(rng, 20))
    J = robot.jacobian(th)
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        fd = (robot.forward_kinematics(th + e) - robot.forward_kinematics(th - e)) / (2 * h)
        np.testing.assert_allclose(J[:, :, i], fd, atol=1e-7)


def test_power_balance_along_random_motion(robot):
    """tau . theta_dot = d(T + V)/dt: the inverse dynamics is the Lagrangian of the lumped model."""
    t = np.linspace(0, 0.5, 2001)
    q0 = robot.inverse_kinematics(np.array([[0.02, -0.03, -0.37]]))[0]
    w = np.array([7.0, 11.0, 5.0])
    amp = np.array([0.25, 0.2, 0.3])
    th = q0 + amp * np.sin(np.outer(t, w) + [0.0, 1.0, 2.0])
    thd = amp * w * np.cos(np.outer(t, w) + [0.0, 1.0, 2.0])
    thdd = -amp * w**2 * np.sin(np.outer(t, w) + [0.0, 1.0, 2.0])
    tau = robot.inverse_dynamics(th, thd, thdd)
    T, V = robot.energy(th, thd)
    power = (tau * thd).sum(1)
    dE = np.gradient(T + V, t, edge_order=2)
    scale = np.abs(power).max()
    assert scale > 0.1  # a real motion, not a static one
    assert np.abs(power - dE)[5:-5].max() < 1e-4 * scale


def test_path_dynamics_match_joint_space_dynamics(robot, problems, rng):
    """m s'' + c s'^2 + g along a path == tau(theta, theta_dot, theta_ddot) of the same motion."""
    for pr in problems.values():
        s = np.sort(rng.uniform(0.01, 0.99, 50))
        sd, sdd = rng.uniform(0.5, 8, 50), rng.uniform(-40, 40, 50)
        d = pr.dynamics(s)
        tau_path = d.torque(sdd, sd**2)
        th_d = d.dq * sd[:, None]
        th_dd = d.dq * sdd[:, None] + d.ddq * (sd**2)[:, None]
        np.testing.assert_allclose(robot.inverse_dynamics(d.q, th_d, th_dd), tau_path,
                                   atol=1e-9 * np.abs(tau_path).max() + 1e-12)


def test_path_derivatives_match_finite_differences(problems):
    s = np.linspace(0.05, 0.95, 37)
    h = 1e-6
    for pr in problems.values():
        d = pr.dynamics(s)
        qp = (pr.dynamics(s + h).q - pr.dynamics(s - h).q) / (2 * h)
        qpp = (pr.dynamics(s + h).dq - pr.dynamics(s - h).dq) / (2 * h)
        np.testing.assert_array_equal(d.s, s)  # the samples carry their own path parameters
        np.testing.assert_allclose(d.dq, qp, atol=1e-6)
        np.testing.assert_allclose(d.ddq, qpp, atol=1e-4 * max(1, np.abs(d.ddq).max()))


def test_parameters_are_overridable():
    heavy = Delta(DeltaParams(m_n=1.0))
    p = np.array([[0.0, 0.0, -0.35]])
    z = np.zeros_like(p)
    # 0.778 kg more at the plate: about 0.778 g * 0.052 m = 0.40 Nm more holding torque per arm
    extra = Delta().path_dynamics(p, z, z).g[0, 0] - heavy.path_dynamics(p, z, z).g[0, 0]
    assert 0.3 < extra < 0.5


def test_an_unreachable_points_error_carries_the_point(robot):
    p = np.array([[0.0, 0.0, -0.35], [0.01, -0.02, -0.70]])
    with pytest.raises(UnreachableError) as e:
        robot.inverse_kinematics(p)
    # the message names all three coordinates in order; paths/ words its own errors from .point
    assert "(0.0100, -0.0200, -0.7000)" in str(e.value)
    np.testing.assert_array_equal(e.value.point, p[1])


@pytest.mark.parametrize("azimuths", [(0.0, 240.0, 120.0), (90.0, 330.0, 210.0), (30.0, 150.0, 270.0)])
def test_forward_kinematics_takes_the_lower_intersection_whichever_way_the_arms_are_numbered(
        azimuths, rng):
    """The three forearm spheres meet in two points and the plate hangs at the lower one.  Which
    root of the line's quadratic that is depends on the line's direction, the cross product of the
    sphere centres' differences: numbering the arms clockwise flips it, so both roots are used."""
    r = Delta(DeltaParams(azimuths_deg=azimuths))
    p = random_points(rng)
    np.testing.assert_allclose(r.forward_kinematics(r.inverse_kinematics(p)), p, atol=1e-12)


def test_the_singularity_measures_are_dimensionless(rng):
    """|det D| and |det S| are normalised by the link lengths: a DELTA scaled by k in every length,
    at the scaled points, has the same measures (so the floors mean the same on any size)."""
    p = random_points(rng, 50)
    base = Delta()
    P = base.params
    for k in (0.5, 3.0):
        scaled = Delta(DeltaParams(LA=k * P.LA, LB=k * P.LB, RA=k * P.RA, RB=k * P.RB))
        for a, b in zip(base.singularity_measures(p), scaled.singularity_measures(k * p), strict=True):
            np.testing.assert_allclose(b, a, rtol=1e-10)
            assert np.all((a > 0) & (a <= 1 + 1e-12))


def test_path_dynamics_without_path_parameters_mark_them_unknown(robot, rng):
    p = random_points(rng, 5)
    z = np.zeros_like(p)
    d = robot.path_dynamics(p, z, z)
    assert d.s.shape == (5,) and np.isnan(d.s).all()


def test_a_problem_takes_the_models_own_limits_when_it_names_none():
    from paths import get_fixture
    from solvers.problem import Problem

    pr = Problem.make(Delta(DeltaParams(tau_max=12.5, vmax=7.0)), get_fixture("line"))
    np.testing.assert_array_equal(pr.tau_hi, [12.5] * 3)
    np.testing.assert_array_equal(pr.tau_lo, [-12.5] * 3)
    np.testing.assert_array_equal(pr.v_hi, [7.0] * 3)
