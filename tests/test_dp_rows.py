"""The DP's rows against the problem's own limits, evaluated here by the plain formulas: the
mixed cost's coefficients against the torques of PathDynamics.torque, and the rows a transition
must hold inside its segment (dp_core.interior_rows) against Problem.limit_rows and the joint
velocities at the interior points themselves.  The exhaustive reference of test_dp_exact.py shares
both with the DP, so only these tests can tell when they are wrong."""

import numpy as np
import pytest

from bench.sweep.runner import make_problem
from paths import get_fixture
from robots import Delta
from solvers.dp_core import interior_rows, u2_coeffs
from solvers.problem import Problem


@pytest.mark.parametrize("fixture", ["arch", "adept"])
def test_the_mixed_costs_coefficients_are_the_squared_scaled_torques(fixture, rng):
    pr = make_problem(fixture, 0.5)
    dyn = pr.grid_dynamics(30)
    N1, nv = len(dyn.s), 7
    b = rng.uniform(0.0, 50.0, (N1, nv))
    inv_tau = 1.0 / pr.tau_max
    A, B, C = u2_coeffs(dyn, b, inv_tau)
    for j in range(nv):
        a = rng.uniform(-40.0, 40.0, N1)
        u = dyn.torque(a, b[:, j]) * inv_tau
        np.testing.assert_allclose(A * a**2 + 2 * B[:, j] * a + C[:, j], (u**2).sum(1),
                                   rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize(("fixture", "joints"), [("adept", [1]), ("arch", [0, 2]),
                                                 ("spring", [0, 1, 2])])
@pytest.mark.parametrize("velocity", [True, False])
def test_the_interior_rows_are_the_loop_joints_limits_inside_each_segment(fixture, joints, velocity,
                                                                          rng):
    """At each returned point (strictly inside its segment) the rows are Problem.limit_rows' rows of
    the loop joints there, and the speed bound is the loop joints' velocity limit squared (1e-12
    slack): for a random transition b0 -> b1 with its constant s'' the row values agree.  There are
    as many points as asked for, one more where a row peaks between them."""
    pr = Problem.make(Delta(), get_fixture(fixture), amax=30.0)  # torque and acceleration rows
    s = pr.grid_dynamics(24).s
    joints = np.asarray(joints)
    theta, a, b, c, h, vb = interior_rows(pr, s, joints, velocity, points=4)
    N, M = theta.shape
    assert N == len(s) - 1 and M in (4, 5) and np.all((theta > 0) & (theta < 1))
    si = s[:-1, None] + theta * np.diff(s)[:, None]
    d = pr.dynamics(si.ravel())
    rows = pr.limit_rows(d)
    sel = np.flatnonzero(np.isin(rows.joint, joints))
    assert len(sel) == 2 * len(joints)  # a torque and an acceleration row per loop joint
    np.testing.assert_array_equal(h, rows.h[sel])
    b0, b1 = rng.uniform(0, 20, N), rng.uniform(0, 20, N)
    acc = (b1 - b0) / (2 * np.diff(s))
    bm = b0[:, None] + theta * (b1 - b0)[:, None]
    got = a * acc[:, None, None] + b * bm[..., None] + c
    want = (rows.a[:, sel] * np.repeat(acc, M)[:, None] + rows.b[:, sel] * bm.ravel()[:, None]
            + rows.c[:, sel]).reshape(N, M, -1)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)
    if velocity:
        dq = d.dq[:, joints]
        with np.errstate(divide="ignore"):
            cap = np.where(dq > 0, pr.v_hi[joints] / dq, pr.v_lo[joints] / dq)
        cap2 = np.where(dq == 0, np.inf, cap**2).min(axis=1).reshape(N, M)
        np.testing.assert_allclose(vb, cap2, rtol=1e-11)
    else:
        assert np.all(vb == np.inf)
