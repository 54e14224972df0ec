"""The numba kernels of dp_core and idp against references written independently of them (found
missing by mutating the kernels, tests/mutate_kernels.py: each test here fails on kernel mutants
the other tests let through, checked by hand).

- dp_core's acceleration windows are each row's interval of s'' in closed form, intersected; a row
  without s'' (a = 0) allows every s'' or none, its limit itself included.  The exhaustive sweep
  reference of test_dp_exact.py shares these windows, so it cannot judge them.
- idp's band top is, at every node, the largest squared speed of any profile with constant s'' per
  segment, rest to rest, that keeps the rows at the nodes and at the interior points and the
  velocity limits: a linear programme in the nodes' squared speeds (scipy's HiGHS), one per node.
"""

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

from robots import Kinematic
from solvers.dp_core import accel_windows, bellman, interior_rows
from solvers.idp import between_nodes, reachable_top, restrict, subgrid
from solvers.problem import LimitRows, Problem
from tests.test_constraints import L, straight


def windows_reference(a, b_row, c, h, b):
    """Per node k and level j, [lo, hi] of s'' with |a s'' + b_row b + c| <= h for every row."""
    rest = b_row[:, None, :] * b[:, :, None] + c[:, None, :]  # (K, nv, r)
    A = np.broadcast_to(a[:, None, :], rest.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        e1, e2 = (-h - rest) / A, (h - rest) / A
    lo = np.where(A > 0, e1, np.where(A < 0, e2, -np.inf)).max(axis=2)
    hi = np.where(A > 0, e2, np.where(A < 0, e1, np.inf)).min(axis=2)
    broken = ((A == 0) & (np.abs(rest) > h)).any(axis=2)  # no s'' helps a row without s''
    return lo, np.where(broken, -np.inf, hi)


def _rows(a, b_row, c, h):
    K, r = a.shape
    return LimitRows(np.zeros(K), a, b_row, c, h, ("torque",) * r, tuple(range(r)))


def test_the_windows_are_each_rows_interval_intersected():
    """Random rows (more nodes than rows, some without s'') on a random subset of them."""
    rng = np.random.default_rng(5)
    K, r, nv = 7, 4, 5
    a = rng.normal(size=(K, r)) * (rng.random((K, r)) > 0.3)
    b_row, c = rng.normal(size=(K, r)), rng.normal(size=(K, r)) * 0.5
    h = 1.0 + rng.random(r)
    b = np.sort(rng.random((K, nv)) * 2.0, axis=1)
    assert (a == 0).any() and (a > 0).any() and (a < 0).any()
    for sel in (np.arange(r), np.array([0, 2]), np.array([3])):
        lo, hi = accel_windows(_rows(a, b_row, c, h), b, sel)
        ref_lo, ref_hi = windows_reference(a[:, sel], b_row[:, sel], c[:, sel], h[sel], b)
        np.testing.assert_allclose(lo, ref_lo, rtol=1e-14, atol=0)
        np.testing.assert_allclose(hi, ref_hi, rtol=1e-14, atol=0)
        assert np.isneginf(hi).any() and np.isfinite(hi).any()  # both kinds of node in the case


def test_a_row_without_acceleration_allows_its_limit_itself():
    """a = 0: |b_row s'^2 + c| <= h holds or not whatever s'' is; at |.| = h exactly it holds (the
    referee's `<=`), just beyond it nothing does.  One row each with c = h, c = -h, c beyond."""
    h = np.array([2.0, 2.0, 2.0, 2.0])
    c = np.array([[2.0, -2.0, 0.0, 0.0], [0.0, 0.0, 2.0 + 1e-9, 0.0], [0.0, 0.0, 0.0, -2.0 - 1e-9]])
    a = np.zeros((3, 4))
    lo, hi = accel_windows(_rows(a, np.zeros_like(c), c, h), np.zeros((3, 2)), np.arange(4))
    assert np.all(lo[0] == -np.inf) and np.all(hi[0] == np.inf)
    assert np.all(hi[1:] == -np.inf)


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


def _segment(rng, M=6, r=4):
    """One segment's interior rows and velocity bounds (k = 1 of 3), with the special cases the
    interval handles apart: a point at theta = 0, a point without a velocity bound, rows without
    b1 (ca = 0: a = 0 and b = 0, constant c, at |c| below, at and just above h)."""
    theta = np.sort(rng.random((3, M)), axis=1)
    theta[1, 0] = 0.0
    Ai, Bi = rng.normal(size=(3, M, r)), rng.normal(size=(3, M, r)) * 0.3
    Ci = rng.normal(size=(3, M, r)) * 0.2
    h = 1.0 + rng.random(r)
    Ai[1, 2, :3] = Bi[1, 2, :3] = 0.0
    Ci[1, 2, :3] = h[:3] * np.array([0.5, 1.0, 1.0 + 1e-12])
    vb = 2.0 + rng.random((3, M))
    vb[1, 3] = np.inf
    return theta, Ai, Bi, Ci, h, vb


@pytest.mark.parametrize("seed", range(8))
def test_the_interior_interval_keeps_its_contract_with_the_point_check(seed):
    """`_inside_interval` on `_segment_lines`' lines: every b1 in the sure interval passes
    `_holds_inside` (the point-by-point check the exhaustive reference repeats) and every b1
    outside the possible one fails it.  The b1 probed: a grid over the levels' range and each end of
    both intervals with its floating-point neighbours, where a margin of the wrong size shows."""
    from solvers.dp_core import _holds_inside, _inside_interval, _segment_lines

    rng = np.random.default_rng(seed)
    theta, Ai, Bi, Ci, h, vb = _segment(rng)
    if seed % 2:  # without the constant rows: the intervals are then non-empty for most bx
        Ci[1, 2, :3] = 0.0
    elif seed % 4 == 2:  # a constant row beyond its limit by more than the margin: no b1 holds
        Ci[1, 2, 2] = 1.01 * h[2]
    if seed >= 4:  # rows that never bind: the velocities decide, at theta = 0 the start's alone
        h *= 1e3
    S = 1e6 if seed >= 6 else 1.0  # squared speeds up to VLC_CAP^2, the largest a grid carries
    vb, Ai, Bi = vb * S, Ai / S, Bi / S
    M, r = Ai.shape[1:]
    # NaN first: `_segment_lines` must write every entry `_inside_interval` reads
    rl, vl = np.full((M * r, 7), np.nan), np.full((M, 5), np.nan)
    k, inv2ds, bscale = 1, 0.5 / 0.05, 3.0 * S
    _segment_lines(k, inv2ds, bscale, theta, Ai, Bi, Ci, h, vb, rl, vl)
    decided = 0
    for bx in np.linspace(0.0, bscale, 41):
        slo, shi, plo, phi = _inside_interval(bx, rl, vl, vb[k])
        probes = [np.linspace(0.0, bscale, 61), [0.0, 1.0]]  # 0 and 1 exactly: rest, and s' = 1
        for e in (slo, shi, plo, phi):
            if np.isfinite(e):
                probes.append(np.nextafter(e, [-np.inf, np.inf]))
                probes.append([e, e * (1 + 1e-10), e * (1 - 1e-10)])
        for b1 in np.concatenate(probes):
            ok = _holds_inside(k, (b1 - bx) * inv2ds, bx, b1, theta, Ai, Bi, Ci, h, vb)
            if slo <= b1 <= shi:
                assert ok, (bx, b1, slo, shi)
                decided += 1
            if not plo <= b1 <= phi:
                assert not ok, (bx, b1, plo, phi)
                decided += 1
    assert decided > 500  # both kinds of verdict were reached


def test_the_level_searches_are_the_sweeps_own_tests():
    """`_first_level`: the first j with (bn[j] - bx) * inv2ds >= lo; `_last_level`: the last j in
    [j0, j1) with (bn[j] - bx) * inv2ds <= hi, j0 - 1 when none -- a linear scan's answers, for
    bounds below, inside, on and above the levels."""
    from solvers.dp_core import _first_level, _last_level

    rng = np.random.default_rng(3)
    bn = np.sort(rng.random(17))
    bn[5] = bn[6]  # a repeated level
    bx, inv2ds = 0.4, 2.5
    acc = (bn - bx) * inv2ds
    for bound in [*acc, *(acc + 1e-9), *(acc - 1e-9), -10.0, 10.0]:
        first = next((j for j in range(len(bn)) if acc[j] >= bound), len(bn))
        assert _first_level(bn, bx, inv2ds, bound) == first
        for j0, j1 in ((0, len(bn)), (first, len(bn)), (3, 9)):
            last = max((j for j in range(j0, j1) if acc[j] <= bound), default=j0 - 1)
            assert _last_level(bn, bx, inv2ds, bound, j0, j1) == last


@pytest.mark.parametrize("check", ["nodes", "interior"])
def test_the_plain_scan_gives_the_searchs_answer_and_counts_every_transition(problems, check):
    """bellman's `search=False` scans every end level of every valid start (the docstring: "the
    answer is the same"), so it visits nv transitions per valid (node, level) before the last node;
    with the node-only check no interior check is counted at all."""
    from solvers.dp_core import bellman, boundary_levels

    pr = problems["arch"]
    dyn = pr.grid_dynamics(30)
    nv = 25
    vlc = pr.speed_limit(dyn)
    levels = np.broadcast_to(np.linspace(0.0, vlc.max(), nv), (len(dyn.s), nv))
    valid = levels <= vlc[:, None] * (1 + 1e-12)
    ones = np.ones(len(dyn.s) - 1)
    joints = np.arange(pr.robot.n_joints)
    answers, counts = [], []
    for search in (True, False):
        stats = {}
        answers.append(bellman(pr, dyn, levels, valid, np.diff(dyn.s), ones, ones, joints,
                               check=check, search=search, stats=stats))
        counts.append(stats)
    (c1, sd1), (c2, sd2) = answers
    assert np.isfinite(c1) and c1 == c2 and np.array_equal(sd1, sd2)
    _, valid_b = boundary_levels(pr, dyn, levels, valid)
    assert counts[1]["transitions"] == nv * int(valid_b[:-1].sum())
    assert counts[0]["transitions"] < counts[1]["transitions"]
    if check == "nodes":
        assert counts[0]["interior_exact"] == counts[0]["interior_sure"] == 0
        assert counts[1]["interior_exact"] == counts[1]["interior_sure"] == 0


def test_clip_is_the_rows_interval_within_the_bounds():
    """`_clip`: [lo, hi] intersected with {x : |coef x + const| <= h}, the limit itself included;
    an empty answer is any lo > hi."""
    from solvers.idp import _clip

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
    from solvers.idp import _largest, _other_fits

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
    from solvers.idp import _other_fits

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


def test_equal_costs_go_to_the_lowest_end_level():
    """The sweep's tie rule (its docstring: the lowest level among equal costs, as the reference's
    argmin): with D = 0 every transition costs nothing, so every admissible end level ties and the
    profile is the lowest admissible level at every node -- the exhaustive reference's answer."""
    from tests.test_dp_exact import PROBLEMS, _shin_inputs, reference_bellman

    for name in ("arch-k1", "spring-k0.5"):
        pr = PROBLEMS[name]
        dyn = pr.grid_dynamics(20)
        joints = np.arange(pr.robot.n_joints)
        inside = interior_rows(pr, dyn.s, joints, True)
        levels, valid, D, alpha, beta = _shin_inputs(pr, dyn, 15)
        D = np.zeros_like(D)
        cost, sd = bellman(pr, dyn, levels, valid, D, alpha, beta, joints, inside=inside)
        ref_cost, ref_sd = reference_bellman(pr, dyn, levels, valid, D, alpha, beta, joints, inside)
        assert cost == ref_cost == 0.0 and np.array_equal(sd, ref_sd)
        assert sd[1:-1].max() > 0  # not rest throughout: some node has no admissible level 0


@pytest.mark.parametrize("grid", [4, 6])
def test_the_plain_scan_keeps_the_start_window_on_a_coarse_grid(problems, grid):
    """On a coarse grid a segment's two ends see different dynamics, so the start's acceleration
    window binds where the end's does not: the plain scan (search=False, node check) must still
    give the exhaustive reference's answer (test_dp_exact's, with no interior points)."""
    from solvers.dp_core import no_interior
    from tests.test_dp_exact import _shin_inputs, reference_bellman

    for fx in ("arch", "adept"):
        pr = problems[fx]
        dyn = pr.grid_dynamics(grid)
        joints = np.arange(pr.robot.n_joints)
        args = (*_shin_inputs(pr, dyn, 60), joints)
        cost, sd = bellman(pr, dyn, *args, check="nodes", search=False)
        ref_cost, ref_sd = reference_bellman(pr, dyn, *args, no_interior(grid))
        assert np.isfinite(ref_cost)
        assert cost == pytest.approx(ref_cost, rel=1e-14, abs=0.0) and np.array_equal(sd, ref_sd)


@pytest.mark.parametrize("search", [True, False])
@pytest.mark.parametrize("amax, amin, edge", [(5.0, -3.0, -0.75), (3.0, -5.0, 0.75)],
                         ids=["braking", "accelerating"])
def test_a_transition_exactly_at_an_acceleration_limit_is_admissible(search, amax, amin, edge):
    """A limit is kept when |row| = h (the referee's `<=`).  q = L s, 8 segments, speed levels 0,
    0.25, ..., 1.25: every squared level, every difference and the windows amin / L, amax / L
    are exact in binary.  With a in [-3, 5] the optimum brakes at exactly -3 / L (0.5 -> 0.25),
    with a in [-5, 3] it accelerates at exactly 3 / L (0.25 -> 0.5), and it is the exhaustive
    reference's answer (test_dp_exact's)."""
    from solvers.dp_core import no_interior
    from tests.test_dp_exact import reference_bellman

    pr = Problem.make(Kinematic(1), straight(1.0), vmax=8.0, vmin=-8.0, amax=amax, amin=amin)
    dyn = pr.grid_dynamics(8)
    assert np.array_equal(dyn.s, np.arange(9) / 8)
    levels = np.broadcast_to(np.arange(6) * 0.25, (9, 6))
    valid = np.ones_like(levels, dtype=bool)
    ones = np.ones(8)
    args = (levels, valid, np.diff(dyn.s), ones, ones, np.arange(1))
    cost, sd = bellman(pr, dyn, *args, check="nodes", search=search)
    ref_cost, ref_sd = reference_bellman(pr, dyn, *args, no_interior(8))
    assert cost == ref_cost and np.array_equal(sd, ref_sd)
    assert (np.diff(sd**2) * 4.0 == edge).any()  # (b1 - b0) / (2 ds) at the limit exactly
