"""The DP's rows against the problem's own limits, evaluated here by the plain formulas: the
mixed cost's coefficients against the torques of PathDynamics.torque, and the rows a transition
must hold inside its segment (dp_core.interior_rows) against Problem.limit_rows and the joint
velocities at the interior points themselves.  The exhaustive reference of test_dp_exact.py shares
both with the DP, so only these tests can tell when they are wrong."""

import numpy as np
import pytest
from test_boundary_speeds import kinematic  # one joint, q = 4 s, given end speeds

from bench.sweep.runner import make_problem
from paths import get_fixture
from robots import Delta
from solvers.dp.core import boundary_levels, u2_coeffs
from solvers.dp.interior import interior_rows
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


@pytest.mark.parametrize("seed", range(6))
def test_the_boundary_levels_put_the_exact_speed_in_place_of_the_nearest_level(seed):
    """At node 0 (node N) the one valid level is sd_start (sd_end) exactly, written over the level
    nearest to it, so the row still ascends (the level searches need that); every other level and
    node is as given; the copies are float and C-contiguous whatever came in."""
    rng = np.random.default_rng(seed)
    N, nv = 6, 9
    v0, v1 = rng.uniform(0.0, 2.0, 2)
    pr = kinematic(2.0, v0, v1)  # q = 4 s: s' = v / 4, capped at 0.5
    dyn = pr.grid_dynamics(N)
    levels = np.asfortranarray(np.sort(rng.uniform(0.0, 0.55, (N + 1, nv)), axis=1))
    valid = rng.integers(0, 2, (N + 1, nv))  # ints, not bools
    out, ok = boundary_levels(pr, dyn, levels, valid)
    assert out.flags.c_contiguous and out.dtype == float and ok.dtype == bool
    for node, v in ((0, v0 / 4), (N, v1 / 4)):
        row, old = out[node], levels[node]
        changed = np.flatnonzero(row != old)
        assert len(changed) <= 1 and v in row
        j = int(np.flatnonzero(row == v)[0]) if not len(changed) else changed[0]
        assert abs(old[j] - v) == np.abs(old - v).min()  # the nearest level
        assert np.all(np.diff(row) >= 0)
        assert ok[node].sum() == 1 and ok[node, j]  # within the cap (2 rad/s is s' = 0.5)
    np.testing.assert_array_equal(out[1:-1], levels[1:-1])
    np.testing.assert_array_equal(ok[1:-1], valid[1:-1].astype(bool))


@pytest.mark.parametrize(("factor", "valid"), [(1 + 1e-10, True), (1 + 1e-7, False), (1.5, False)])
def test_a_boundary_speed_over_the_cap_leaves_no_valid_level_there(factor, valid):
    """The end speeds at the velocity cap times `factor`: within BOUNDARY_SLACK (1e-9) the level is
    valid, beyond it the node has none (and the DP finds no motion)."""
    pr = kinematic(2.0, 2.0 * factor, 0.0)
    dyn = pr.grid_dynamics(4)
    levels = np.tile(np.linspace(0.0, 0.6, 7), (5, 1))
    out, ok = boundary_levels(pr, dyn, levels, np.ones_like(levels, dtype=bool))
    assert ok[0].sum() == int(valid) and ok[-1].sum() == 1


@pytest.mark.parametrize("where", [-0.5, 0.1, 0.4, 0.6, 0.9, 7.2, 7.7, 8.5])
def test_the_boundary_speed_takes_the_nearest_levels_place_wherever_it_falls(where):
    """The start speed `where` level steps above level 0 of an evenly spaced row (below the
    first, just above the first or second, near the last, above the last): the level it replaces is
    the nearest one, whichever side of it the speed lies."""
    row = np.linspace(0.05, 0.45, 9)
    v = 0.05 + where * 0.05
    pr = kinematic(2.0, 4 * v, 0.0)
    levels = np.tile(row, (5, 1))
    out, _ = boundary_levels(pr, pr.grid_dynamics(4), levels, np.ones_like(levels, dtype=bool))
    j = int(np.clip(np.rint(where), 0, 8))
    np.testing.assert_array_equal(out[0], np.r_[row[:j], v, row[j + 1:]])
