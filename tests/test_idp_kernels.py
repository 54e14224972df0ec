"""idp's numba kernels against references written independently of them (found missing by
mutating the kernels, tests/mutate_kernels.py: each test here fails on a kernel mutant the other
idp tests let through, checked by hand).

- The band top is, at every node, the largest squared speed of any profile with constant s'' per
  segment that keeps the rows at the nodes and at the interior points and the velocity limits: a
  linear programme in the nodes' squared speeds (scipy's HiGHS), one per node; with moving ends,
  the one-joint closed form.
- `_clip` is a row's interval; `_largest` is a dense scan's maximum of `_other_fits`;
  `_other_fits` caps the start at a point at theta = 0.
"""

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

from robots import Kinematic
from solvers.dp.idp import between_nodes, reachable_top, restrict, subgrid
from solvers.dp.interior import interior_rows
from solvers.problem import Problem
from tests.test_constraints import L, straight


def _band_lp(pr, dyn, inside):
    """The largest squared speed at every node over the polytope of node squared speeds x from
    the problem's start speed to its end speed (constant s'' per segment: a = (x1 - x0) / 2 ds)
    keeping every limit idp's band reads: the rows at both nodes (left limits at the end), the
    interior rows and velocities, and the velocity-limit curve at the nodes."""
    rows, e = pr.limit_rows(dyn), pr.limit_rows(dyn).end
    theta, ai, bi, ci, hi, vb = inside
    N = len(dyn.s) - 1
    A, ub = [], []

    for k in range(N):
        inv = 0.5 / (dyn.s[k + 1] - dyn.s[k])
        ra, rb, rc = rows.a[k], rows.b[k], rows.c[k]
        for sign in (1.0, -1.0):  # the start node's rows
            m = np.zeros((len(ra), N + 1))
            m[:, k], m[:, k + 1] = sign * (rb - ra * inv), sign * ra * inv
            A.append(m)
            ub.append(rows.h - sign * rc)
            m = np.zeros((len(ra), N + 1))  # the end node's (its left limits)
            m[:, k], m[:, k + 1] = -sign * e.a[k + 1] * inv, sign * (e.b[k + 1] + e.a[k + 1] * inv)
            A.append(m)
            ub.append(rows.h - sign * e.c[k + 1])
        for j in range(theta.shape[1]):
            th = theta[k, j]
            for sign in (1.0, -1.0):
                m = np.zeros((len(hi), N + 1))
                m[:, k] = sign * (-ai[k, j] * inv + bi[k, j] * (1 - th))
                m[:, k + 1] = sign * (ai[k, j] * inv + bi[k, j] * th)
                A.append(m)
                ub.append(hi - sign * ci[k, j])
            if np.isfinite(vb[k, j]):
                m = np.zeros((1, N + 1))
                m[0, k], m[0, k + 1] = 1 - th, th
                A.append(m)
                ub.append([vb[k, j]])
    A, ub = np.vstack(A), np.concatenate(ub)
    vlc = pr.speed_limit(dyn)
    cap = np.where(np.isfinite(vlc), vlc, 1e3) ** 2
    b0, bN = float(pr.sd_start) ** 2, float(pr.sd_end) ** 2
    bounds = [(b0, b0)] + [(0.0, cap[k]) for k in range(1, N)] + [(bN, bN)]
    best = np.zeros(N + 1)
    for k in range(1, N):
        obj = np.zeros(N + 1)
        obj[k] = -1.0
        res = linprog(obj, A_ub=A, b_ub=ub, bounds=bounds, method="highs")
        assert res.status == 0, res.message
        best[k] = res.x[k]
    best[0], best[N] = b0, bN
    return best


@pytest.mark.parametrize("fixture", ["arch", "spring", "adept"])
@pytest.mark.parametrize("coarse", [False, True], ids=["interior-points", "coarse-grid"])
def test_the_band_top_is_the_linear_programmes_maximum(problems, fixture, coarse):
    """The top equals the LP's maximum (measured within 1.1e-12 of the largest top on line, arch,
    spring and adept, both kinds of grid: HiGHS answers a vertex, idp bisects to 1e-12), on a grid
    checked at the interior points and on a coarse grid checked at the nodes of a finer one
    (uneven: some coarse segments repeat their start node, theta = 0)."""
    pr = problems[fixture]
    joints = np.arange(pr.robot.n_joints)
    if coarse:
        fine = pr.grid_dynamics(47)
        idx = subgrid(fine, 10, np.array([], int))
        dyn, inside = restrict(fine, idx), between_nodes(pr, fine, idx, joints)
        assert (inside[0] == 0).any()
    else:
        dyn = pr.grid_dynamics(14)
        inside = interior_rows(pr, dyn.s, joints, True)
    top = reachable_top(pr, dyn, inside)
    best = _band_lp(pr, dyn, inside)
    np.testing.assert_allclose(top**2, best, rtol=1e-9, atol=1e-10 * best.max())


def test_clip_is_the_rows_interval_within_the_bounds():
    """`_clip`: [lo, hi] intersected with {x : |coef x + const| <= h}, the limit itself included;
    an empty answer is any lo > hi."""
    from solvers.dp.idp import _clip

    rng = np.random.default_rng(11)
    cases = [(c, k, 1.5, lo, lo + w) for c, k, lo, w in zip(rng.normal(size=40), rng.normal(size=40),
                                                            rng.normal(size=40), rng.random(40) * 3,
                                                            strict=True)]
    cases += [(0.0, 1.5, 1.5, -1.0, 1.0), (0.0, -1.5, 1.5, -1.0, 1.0), (0.0, 1.5 + 1e-12, 1.5, -1, 1),
              (0.0, 0.2, 1.5, -1.0, 1.0), (2.0, 0.0, 1.0, -5.0, 5.0), (-2.0, 0.0, 1.0, -5.0, 5.0)]
    for coef, const, h, lo, hi in cases:
        got = _clip(coef, const, h, lo, hi)
        if coef == 0.0:
            want = (lo, hi) if abs(const) <= h else None
        else:
            e = sorted([(-h - const) / coef, (h - const) / coef])
            want = (max(lo, e[0]), min(hi, e[1]))
            want = want if want[0] <= want[1] else None
        if want is None:
            assert got[0] > got[1], (coef, const, h, lo, hi, got)
        else:
            assert got == pytest.approx(want, rel=1e-15, abs=1e-15), (coef, const, h, lo, hi)


@pytest.mark.parametrize("forward", [False, True])
def test_the_largest_fitting_speed_is_a_dense_scans_maximum(problems, forward):
    """`_largest`: the largest t in [0, cap] for which `_other_fits` holds, -1 when none; checked
    against a dense scan of `_other_fits` itself and its answer's neighbour 1e-9 cap above.  With
    the other end forced fast, rest does not fit and the scan from the top is what finds t."""
    from solvers.dp.idp import _largest, _other_fits

    pr = problems["arch"]
    dyn = pr.grid_dynamics(300)  # short segments: a speed window far from rest shuts rest out
    rows, e = pr.limit_rows(dyn), pr.limit_rows(dyn).end
    rows = tuple(np.ascontiguousarray(x, dtype=float) for x in (rows.a, rows.b, rows.c, e.a, e.b,
                                                                 e.c, rows.h))
    inside = tuple(interior_rows(pr, dyn.s, np.arange(pr.robot.n_joints), True))
    rest_fails = below_cap = 0
    for k, (lo_f, hi_f) in itertools.product((40, 150), ((0.0, 1.0), (0.3, 0.4), (0.6, 1.0),
                                                          (2.0, 3.0))):
        ds = float(dyn.s[k + 1] - dyn.s[k])
        cap = float(pr.speed_limit(dyn)[k:k + 2].min() ** 2)
        lo, hi = lo_f * cap, hi_f * cap
        t = _largest(k, cap, forward, rows, inside, ds, lo, hi)
        scan = [x for x in np.linspace(0.0, cap, 2001)
                if _other_fits(k, x, forward, rows, inside, ds, lo, hi)]
        rest_fails += not _other_fits(k, 0.0, forward, rows, inside, ds, lo, hi) and bool(scan)
        if not scan:
            assert t == -1.0
            continue
        assert _other_fits(k, t, forward, rows, inside, ds, lo, hi)
        assert t >= max(scan)
        if t < cap:
            below_cap += 1
            assert not _other_fits(k, min(cap, t + 1e-9 * cap), forward, rows, inside, ds, lo, hi)
    assert rest_fails >= 2 and below_cap >= 2


@pytest.mark.parametrize("sd_start, sd_end, vmax", [(0.3, 0.0, 2.0), (0.0, 0.4, 2.0), (0.45, 0.2, 2.0),
                                                   (0.999 * np.sqrt(6.0 / L), 0.0, 10.0)])
def test_the_band_top_with_boundary_speeds_is_the_closed_form_reach(sd_start, sd_end, vmax):
    """q = L s, v in [-1, vmax], a in [-3, 5], moving ends: with constant s'' per segment the
    discrete reach is the continuous one, q'^2 <= min(L^2 s'_0^2 + 2 a_up L s,
    L^2 s'_N^2 + 2 a_dn L (1 - s), vmax^2) (test_idp's rest-to-rest case, with the boundary speeds'
    terms).  The last case starts just inside the braking limit (L^2 s'_0^2 <= 2 a_dn L): faster
    than the bound at the next node, so only the start node's own bound admits it."""
    pr = Problem.make(Kinematic(1), straight(1.0), vmax=vmax, vmin=-1.0, amax=5.0, amin=-3.0,
                      sd_start=sd_start, sd_end=sd_end)
    dyn = pr.grid_dynamics(200)
    top = reachable_top(pr, dyn, interior_rows(pr, dyn.s, np.arange(1), True))
    s = dyn.s
    exact = np.sqrt(np.minimum.reduce([(L * sd_start) ** 2 + 2 * 5.0 * s * L,
                                       (L * sd_end) ** 2 + 2 * 3.0 * (1 - s) * L,
                                       np.full_like(s, vmax**2)])) / L
    np.testing.assert_allclose(top, exact, rtol=1e-9, atol=1e-12)


def test_other_fits_caps_the_start_speed_at_a_point_at_theta_zero():
    """`_other_fits` backward (t: the start's squared speed): an interior point at theta = 0 is
    the start, so its velocity bound vb caps t itself, whatever the other end -- above vb nothing
    fits, below it the segment's other limits decide (loose here).  idp's callers never ask it
    (their cap is the node's own bound, below vb), so only a direct call shows it."""
    from solvers.dp.idp import _other_fits

    pr = Problem.make(Kinematic(1), straight(1.0), vmax=2.0, vmin=-1.0, amax=5.0, amin=-3.0)
    dyn = pr.grid_dynamics(4)
    rows, e = pr.limit_rows(dyn), pr.limit_rows(dyn).end
    rows = tuple(np.ascontiguousarray(x, dtype=float) for x in (rows.a, rows.b, rows.c, e.a, e.b,
                                                                 e.c, rows.h))
    theta, ai, bi, ci, hi, vb = interior_rows(pr, dyn.s, np.arange(1), True)
    theta[1, 0], vb[1, 0] = 0.0, 0.1
    inside = (theta, ai, bi, ci, hi, vb)
    ds = float(dyn.s[2] - dyn.s[1])
    assert _other_fits(1, 0.09, False, rows, inside, ds, 0.0, 0.25)
    assert not _other_fits(1, 0.11, False, rows, inside, ds, 0.0, 0.25)


@pytest.mark.parametrize("fixture", ["spring", "adept"])
@pytest.mark.parametrize("end, fraction", [(-1, 0.3), (-1, 0.9), (0, 0.3), (0, 0.5)],
                         ids=["end-0.3", "end-0.9", "start-0.3", "start-0.5"])
def test_the_band_top_with_a_moving_end_is_the_linear_programmes_maximum(problems, fixture, end,
                                                                        fraction):
    """From rest to a fraction of the end's velocity limit, or from a fraction of the start's to
    rest.  The band's passes take the other node anywhere in [0, its bound] (a superset of the
    speeds that still reach the end), so the top is a safe bound, at least the LP's maximum; on
    these fixtures it is also no more (measured: equal within 1.5e-12 of the largest top at 0.3,
    0.5 and 0.9 of either end's limit on line, arch, spring and adept, wherever a profile exists;
    from 0.9 of the start's none does on spring and adept)."""
    pr = problems[fixture]
    dyn = pr.grid_dynamics(14)
    speed = {("sd_end" if end else "sd_start"): fraction * float(pr.speed_limit(dyn)[end])}
    pr = Problem.make(pr.robot, pr.path, **speed)
    inside = interior_rows(pr, dyn.s, np.arange(pr.robot.n_joints), True)
    top, best = reachable_top(pr, dyn, inside), _band_lp(pr, dyn, inside)
    np.testing.assert_allclose(top**2, best, rtol=1e-9, atol=1e-10 * best.max())
