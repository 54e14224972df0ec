"""dp_core's numba kernels against references written independently of them (found missing by
mutating the kernels, tests/mutate_kernels.py: each test here fails on a kernel mutant the other
tests let through, checked by hand; idp's kernels: tests/test_idp_kernels.py).

- The acceleration windows are each row's interval of s'' in closed form, intersected; a row
  without s'' (a = 0) allows every s'' or none, its limit itself included.  The exhaustive sweep
  reference of test_dp_exact.py shares these windows, so it cannot judge them.
- The interior rows' interval keeps its contract with the point-by-point check; the level
  searches are linear scans; the plain scan (search=False), ties and transitions exactly at a
  limit give the exhaustive reference's answer.
"""


import numpy as np
import pytest

from robots import Kinematic
from solvers.dp.core import accel_windows, bellman
from solvers.dp.interior import interior_rows
from solvers.problem import LimitRows, Problem
from tests.test_constraints import straight


def _keywords(args):  # bellman's arguments by name, from the reference DP's positional order
    return dict(zip(("levels", "valid", "D", "alpha", "beta", "loop_joints"), args, strict=True))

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
    return LimitRows(s=np.zeros(K), a=a, b=b_row, c=c, h=h, kind=("torque",) * r, joint=tuple(range(r)))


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
    from solvers.dp.core import _holds_inside, _inside_interval, _segment_lines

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
    from solvers.dp.core import _first_level, _last_level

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
    from solvers.dp.core import bellman, boundary_levels

    pr = problems["arch"]
    dyn = pr.grid_dynamics(30)
    nv = 25
    vlc = pr.speed_limit(dyn)
    levels = np.broadcast_to(np.linspace(0.0, vlc.max(), nv), (len(dyn.s), nv))
    valid = levels <= vlc[:, None] * (1 + 1e-12)
    joints = np.arange(pr.robot.n_joints)
    answers, counts = [], []
    for search in (True, False):
        stats = {}
        answers.append(bellman(pr, dyn, levels=levels, valid=valid, loop_joints=joints,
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
        cost, sd = bellman(pr, dyn, levels=levels, valid=valid, D=D, alpha=alpha, beta=beta,
                           loop_joints=joints, inside=inside)
        ref_cost, ref_sd = reference_bellman(pr, dyn, levels, valid, D, alpha, beta, joints, inside)
        assert cost == ref_cost == 0.0 and np.array_equal(sd, ref_sd)
        assert sd[1:-1].max() > 0  # not rest throughout: some node has no admissible level 0


@pytest.mark.parametrize("grid", [4, 6])
def test_the_plain_scan_keeps_the_start_window_on_a_coarse_grid(problems, grid):
    """On a coarse grid a segment's two ends see different dynamics, so the start's acceleration
    window binds where the end's does not: the plain scan (search=False, node check) must still
    give the exhaustive reference's answer (test_dp_exact's, with no interior points)."""
    from solvers.dp.interior import no_interior
    from tests.test_dp_exact import _shin_inputs, reference_bellman

    for fx in ("arch", "adept"):
        pr = problems[fx]
        dyn = pr.grid_dynamics(grid)
        joints = np.arange(pr.robot.n_joints)
        args = (*_shin_inputs(pr, dyn, 60), joints)
        cost, sd = bellman(pr, dyn, **_keywords(args), check="nodes", search=False)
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
    from solvers.dp.interior import no_interior
    from tests.test_dp_exact import reference_bellman

    pr = Problem.make(Kinematic(1), straight(1.0), vmax=8.0, vmin=-8.0, amax=amax, amin=amin)
    dyn = pr.grid_dynamics(8)
    assert np.array_equal(dyn.s, np.arange(9) / 8)
    levels = np.broadcast_to(np.arange(6) * 0.25, (9, 6))
    valid = np.ones_like(levels, dtype=bool)
    ones = np.ones(8)
    args = (levels, valid, np.diff(dyn.s), ones, ones, np.arange(1))
    cost, sd = bellman(pr, dyn, **_keywords(args), check="nodes", search=search)
    ref_cost, ref_sd = reference_bellman(pr, dyn, *args, no_interior(8))
    assert cost == ref_cost and np.array_equal(sd, ref_sd)
    assert (np.diff(sd**2) * 4.0 == edge).any()  # (b1 - b0) / (2 ds) at the limit exactly


def _plain_dp(pr, levels, valid):
    """bellman on a grid of len(levels) - 1 segments, every joint's rows, unit segment-time weights."""
    from solvers.dp.core import bellman

    dyn = pr.grid_dynamics(len(levels) - 1)
    return bellman(pr, dyn, levels=levels, valid=valid)  # ds, unit weights and every joint by default


def test_levels_that_do_not_ascend_are_refused_before_the_sweep(problems):
    """The sweep's level searches and early exit assume every node's levels ascend: a row that
    falls is refused with that reason, not searched wrongly."""
    levels = np.tile(np.linspace(0.0, 5.0, 6), (11, 1))
    levels[4, [2, 3]] = levels[4, [3, 2]]
    with pytest.raises(ValueError, match="ascend at every node"):
        _plain_dp(problems["arch"], levels, np.ones_like(levels, dtype=bool))


def test_a_level_set_with_no_way_through_gives_no_profile(problems):
    """No valid level at one interior node: no motion passes it, so the DP answers (inf, None) --
    never an infinite cost with a profile beside it."""
    levels = np.tile(np.linspace(0.0, 5.0, 6), (11, 1))
    valid = np.ones_like(levels, dtype=bool)
    valid[5] = False
    cost, sd = _plain_dp(problems["arch"], levels, valid)
    assert cost == np.inf and sd is None
