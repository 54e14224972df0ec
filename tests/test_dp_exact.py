"""The Bellman sweep's shortcuts (bisection of the level ranges, the top-down scan, the interior rows
as an interval on the end speed) against a plain reference: every transition of every segment
evaluated, with the interior rows checked point by point at all INTERIOR_POINTS, in numpy.  The
compiled sweep must return the same optimum -- the same profile, bit for bit, and the same cost."""

import numpy as np
import pytest

from paths import get_fixture
from paths.random_paths import corpus_path
from robots import Delta, get_robot
from solvers import get_solver
from solvers.dp.core import accel_windows, bellman, u2_coeffs
from solvers.dp.idp import between_nodes, restrict, subgrid
from solvers.dp.interior import interior_rows
from solvers.dp.singh import abs_diff_sums, criterion_pick, singh_inputs
from solvers.problem import Problem


def reference_bellman(problem, dyn, levels, valid, D, alpha, beta, joints, inside):
    """The DP of dp_core.bellman written out: at each segment the (Nv, Nv) matrix of transitions,
    feasible when both ends' acceleration windows hold, the segment time is finite and, at every
    interior point, the squared speed b0 + theta (b1 - b0) and every row a s'' + b s'^2 + c stay
    within their limits; the lowest end level among equal costs wins."""
    levels = np.asarray(levels, float)
    b = levels**2
    rows = problem.limit_rows(dyn)
    sel = np.flatnonzero(np.isin(np.asarray(rows.joint, dtype=int), joints))
    lo, hi = accel_windows(rows, b, sel)
    lo_e, hi_e = (lo, hi) if rows.left is None else accel_windows(rows.end, b, sel)
    kappa = problem.kappa
    if kappa < 1:
        A, B, C = u2_coeffs(dyn, b, 1.0 / problem.tau_max)
        Ae, Be, Ce = (A, B, C) if dyn.left is None else u2_coeffs(dyn.end, b, 1.0 / problem.tau_max)
    theta, Ai, Bi, Ci, h, vb = inside
    N = len(levels) - 1
    V = np.where(valid[N] & (levels[N] == 0), 0.0, np.inf)
    ptr = np.zeros((N, levels.shape[1]), dtype=int)
    for k in range(N - 1, -1, -1):
        inv2ds = 0.5 / (dyn.s[k + 1] - dyn.s[k])
        b0, b1 = b[k][:, None], b[k + 1][None, :]
        a = (b1 - b0) * inv2ds
        ok = valid[k][:, None] & np.isfinite(V)[None, :]
        ok &= (a >= lo[k][:, None]) & (a <= hi[k][:, None])
        ok &= (a >= lo_e[k + 1][None, :]) & (a <= hi_e[k + 1][None, :])
        den = alpha[k] * levels[k][:, None] + beta[k] * levels[k + 1][None, :]
        ok &= den > 0
        for m in range(theta.shape[1]):
            bm = b0 + theta[k, m] * (b1 - b0)
            ok &= ~(bm > vb[k, m])
            for r in range(len(h)):
                val = Ai[k, m, r] * a + Bi[k, m, r] * bm + Ci[k, m, r]
                ok &= ~((val > h[r]) | (val < -h[r]))
        with np.errstate(divide="ignore", invalid="ignore"):
            step = 2.0 * D[k] / den
            if kappa < 1:
                u2 = 0.5 * ((A[k] + Ae[k + 1]) * a * a + 2.0 * (B[k][:, None] + Be[k + 1][None, :]) * a
                            + C[k][:, None] + Ce[k + 1][None, :])
                step = step * (kappa + (1.0 - kappa) * u2)
            tot = np.where(ok, step + V[None, :], np.inf)
        ptr[k] = np.argmin(tot, axis=1)  # the first (lowest) level among equal minima
        V = tot[np.arange(len(tot)), ptr[k]]
    start = np.flatnonzero(valid[0] & (levels[0] == 0))
    if len(start) == 0 or not np.isfinite(V[start[0]]):
        return np.inf, None
    j = [int(start[0])]
    for k in range(N):
        j.append(int(ptr[k, j[-1]]))
    return float(V[start[0]]), levels[np.arange(N + 1), np.array(j)]


def _shin_inputs(pr, dyn, nv):
    vlc = pr.speed_limit(dyn)
    levels = np.broadcast_to(np.linspace(0.0, vlc[np.isfinite(vlc)].max(), nv), (len(dyn.s), nv))
    ones = np.ones(len(dyn.s) - 1)
    return levels, levels <= vlc[:, None] * (1 + 1e-12), np.diff(dyn.s), ones, ones


def _agree(pr, dyn, levels, valid, D, alpha, beta, joints, inside):
    stats = {}
    cost, sd = bellman(pr, dyn, levels=levels, valid=valid, D=D, alpha=alpha, beta=beta,
                       loop_joints=joints, inside=inside, stats=stats)
    ref_cost, ref_sd = reference_bellman(pr, dyn, levels, valid, D, alpha, beta, joints, inside)
    assert np.isfinite(ref_cost), "a test case the reference finds no profile for proves nothing"
    assert cost == pytest.approx(ref_cost, rel=1e-14, abs=0.0)
    assert np.array_equal(sd, ref_sd)
    return stats


def _problems():
    delta = Delta()
    for fx in ("line", "arch", "spring", "adept"):
        for kappa in (1.0, 0.5):
            yield f"{fx}-k{kappa:g}", Problem.make(delta, get_fixture(fx), kappa=kappa)
    for i in range(3):
        yield f"delta-rand-{i}", Problem.make(delta, corpus_path(7, i, delta), kappa=(1.0, 0.3)[i % 2])
    ur5 = get_robot("ur5")
    yield "ur5-rand-0", Problem.make(ur5, corpus_path(7, 0, ur5))


PROBLEMS = dict(_problems())


@pytest.mark.parametrize("name", list(PROBLEMS))
@pytest.mark.parametrize("grid, nv", [(40, 40), (80, 80)])
def test_shin_sweep_gives_the_reference_optimum(name, grid, nv):
    pr = PROBLEMS[name]
    dyn = pr.grid_dynamics(grid)
    joints = np.arange(pr.robot.n_joints)
    inside = interior_rows(pr, dyn.s, joints, True)
    stats = _agree(pr, dyn, *_shin_inputs(pr, dyn, nv), joints, inside)
    assert stats["interior_sure"] > 0


@pytest.mark.parametrize("name", list(PROBLEMS))
@pytest.mark.parametrize("all_joints", [True, False], ids=["modified", "original"])
def test_singh_sweep_gives_the_reference_optimum(name, all_joints):
    """The reference joint's levels (non-uniform in s', eq. 15's segment times); the original
    algorithm checks only the reference joint's rows in the loop."""
    pr = PROBLEMS[name]
    dyn = pr.grid_dynamics(60)
    ref = criterion_pick(abs_diff_sums(dyn.q))
    joints = np.arange(pr.robot.n_joints) if all_joints else np.array([ref])
    levels, valid, D, alpha, beta, _ = singh_inputs(pr, dyn, ref, nv=60, all_joints=all_joints)
    _agree(pr, dyn, levels, valid, D, alpha, beta, joints, interior_rows(pr, dyn.s, joints, True))


@pytest.mark.parametrize("name", ["arch-k1", "spring-k0.5", "delta-rand-1", "ur5-rand-0"])
def test_idp_style_sweep_gives_the_reference_optimum(name, rng):
    """Per-node bands of levels (idp's) and a coarse grid checked at the fine nodes inside each
    segment (theta = 0 where a segment repeats its start node)."""
    pr = PROBLEMS[name]
    fine = pr.grid_dynamics(200)
    joints = np.arange(pr.robot.n_joints)
    idx = subgrid(fine, 45, np.array([], int))
    dyn = restrict(fine, idx)
    inside = between_nodes(pr, fine, idx, joints)
    assert (inside[0] == 0).any()  # some segment repeats its start node
    vlc = pr.speed_limit(dyn)
    top = np.minimum(vlc, np.nanmax(vlc[np.isfinite(vlc)]))
    levels = np.sort(np.column_stack([top[:, None] * rng.random((len(idx), 30)), np.zeros(len(idx))]),
                     axis=1)
    ones = np.ones(len(idx) - 1)
    _agree(pr, dyn, levels, levels <= vlc[:, None] * (1 + 1e-12), np.diff(dyn.s), ones, ones,
           joints, inside)


def test_solvers_report_their_sweep_counts():
    pr = PROBLEMS["arch-k1"]
    for name in ("shin", "singh-modified"):
        sol = get_solver(name).solve(pr, grid=40, nv=40)
        assert sol.status == "optimal"
        assert sol.info["transitions"] > 0 and sol.info["interior_exact"] >= 0
        assert sol.info["interior_sure"] > sol.info["interior_exact"]
