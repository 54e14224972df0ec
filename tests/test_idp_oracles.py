"""idp against facts from outside itself: on seeded random DELTA paths with very few speed levels
(nv = 3, 5, where a pass that lost its previous optimum would show), the cost never rises from
one pass to the next on the same grid; and the band's top, its one bound on every profile, lies at
or above the node speeds that copp-ra and the SOCP (solvers of another family) find on the same
grid."""

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from paths.random_paths import random_path
from solvers import get_solver
from solvers.dp.idp import reachable_top
from solvers.dp.interior import no_interior
from solvers.problem import Problem

SEED, PATHS = 11, 8
# a pass on the grid of the pass before keeps that pass's optimum among its levels, so its cost
# can only fall; 1e-12 is the sum's rounding, far below the 1e-4..1e-1 rises of a lost optimum
RISE = 1e-12


@pytest.fixture(scope="module")
def random_problems(robot):
    return [Problem.make(robot, random_path(SEED, i, robot)) for i in range(PATHS)]


def rises(history: list[dict]) -> list[tuple]:
    out = []
    for a, b in zip(history, history[1:], strict=False):
        if a["grid"] == b["grid"] and np.isfinite(a["cost"]) and b["cost"] > a["cost"] * (1 + RISE):
            out.append((a["grid"], a["cost"], b["cost"]))
    return out


@pytest.mark.parametrize("nv", [3, 5])
@pytest.mark.parametrize("kappa", [1.0, 0.5])
def test_cost_never_rises_within_a_grid(random_problems, nv, kappa):
    same_grid = 0
    for pr in random_problems:
        pr = Problem.make(pr.robot, pr.path, kappa=kappa)
        sol = get_solver("idp").solve(pr, grid=200, nv=nv, tol=0.0, warmup=False)
        assert sol.status == "optimal", (pr.name, sol.message)
        h = sol.info["history"]
        same_grid += sum(a["grid"] == b["grid"] for a, b in zip(h, h[1:], strict=False))
        assert rises(h) == [], (pr.name, rises(h))
    assert same_grid >= 10 * len(random_problems)  # the check ran on many same-grid passes


@pytest.mark.parametrize("i", range(PATHS))
def test_the_band_top_bounds_copp_ra_and_the_socp_on_the_same_grid(random_problems, i):
    """Node-only limits (what copp-ra and the SOCP enforce), constant s'' per segment: no rest-to-
    rest profile is faster at any node than the top.  copp-ra's greedy forward pass is that reach,
    bounded from above, so its answer lies close under the top (measured within 0.35 % at every
    node on these paths); the SOCP solves to ~1e-8, hence the 1e-6."""
    pr = random_problems[i]
    N = 100
    dyn = pr.grid_dynamics(N)
    top = reachable_top(pr, dyn, no_interior(N))
    for name, kappa in (("copp-ra", 1.0), ("socp-clarabel", 1.0), ("socp-clarabel", 0.5)):
        p = Problem.make(pr.robot, pr.path, kappa=kappa)
        row, sol = solve_and_judge(p, name, pr.name, grid=N, warmup=False)
        assert sol.status == "optimal", (name, sol.message)
        np.testing.assert_array_equal(sol.s, dyn.s)
        assert np.all(sol.sd <= top * (1 + 1e-6) + 1e-9), (name, kappa, np.max(sol.sd / top))
        if kappa == 1.0:  # not loose: the time optimum rides close under the top everywhere
            assert np.max(np.abs(sol.sd - top) / np.maximum(top, 1e-9)) < 1e-2, name


@pytest.mark.parametrize("refine", [0, 4], ids=["final-grid", "refined"])
@pytest.mark.parametrize("kappa, tol", [(1.0, 1e-9), (0.5, 2e-2)])
def test_idp_claims_what_the_referee_measures(random_problems, kappa, tol, refine):
    """The cost idp claims is the referee's on its profile: to rounding at kappa = 1 (both use
    dt = 2 ds / (s'_k + s'_k+1)), to the energy's quadrature otherwise (the DP averages u^2 at the
    two ends, the referee integrates it at 8 Gauss points); with and without the refinement (each
    returns its answer by its own path)."""
    pr = random_problems[0]
    pr = Problem(**{**vars(pr), "kappa": kappa})
    row, sol = solve_and_judge(pr, "idp", "random", grid=40, nv=12, refine=refine, warmup=False)
    assert sol.solver == "idp" and row["status"] == "optimal" and row["feasible"], row["message"]
    assert row["claimed_cost"] == pytest.approx(row["cost"], rel=tol)


def test_the_work_estimate_takes_the_default_levels():
    idp = type(get_solver("idp"))
    assert idp.work_estimate(200) == idp.work_estimate(200, idp.params["nv"]) > 0


def test_a_band_is_nv_levels_around_the_guide_plus_the_guide_and_the_top():
    """band_levels' contract: nv levels spread evenly over [g - w, g + w] within [0, top] at each
    node, plus the guide g itself and the top; pass 0 (no guide) nv levels over [0, top].  g and
    w come from the previous grid by interpolation (g in s'^2), w capped at half the top."""
    from solvers.dp.idp import band_levels

    rng = np.random.default_rng(5)
    s, s_prev = np.linspace(0.0, 1.0, 11), np.linspace(0.0, 1.0, 6)
    top = rng.uniform(2.0, 5.0, len(s))
    guide = rng.uniform(0.0, 3.0, len(s_prev))
    guide[2] = 0.1  # a slow node: its band reaches down to 0
    width = rng.uniform(0.2, 2.0, len(s_prev))
    nv = 5
    levels, lo, hi, w = band_levels(top, s, guide, s_prev, width, nv)
    g = np.minimum(np.sqrt(np.interp(s, s_prev, guide**2)), top)
    np.testing.assert_allclose(w, np.minimum(np.interp(s, s_prev, width), 0.5 * top))
    np.testing.assert_allclose(lo, np.maximum(g - w, 0.0))
    np.testing.assert_allclose(hi, np.minimum(g + w, top))
    assert levels.shape == (len(s), nv + 2) and np.any(lo == 0.0)
    for k in range(len(s)):
        want = np.sort(np.r_[np.linspace(lo[k], hi[k], nv), g[k], top[k]])
        np.testing.assert_allclose(levels[k], want, rtol=1e-12, atol=1e-12)
    first, lo0, hi0, w0 = band_levels(top, s, None, None, None, nv)
    assert w0 is None and np.all(lo0 == 0) and np.array_equal(hi0, top)
    np.testing.assert_allclose(first, top[:, None] * np.linspace(0.0, 1.0, nv)[None, :])
