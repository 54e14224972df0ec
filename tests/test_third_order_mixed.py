"""socp3-clarabel and copp-copp3-socp at kappa < 1 (J with the energy term), and socp3-clarabel's
row screening, against facts that do not come from the solver: the referee's own integration of
the returned profile at four times its points, the kappa = 1 time as kappa -> 1, and the
second-order optimum (jerk limits removed) as a lower bound that a huge jerk limit approaches."""

from dataclasses import replace

import pytest

from bench.judge.referee import judge
from bench.judge.row import solve_and_judge
from bench.sweep.runner import make_problem
from paths import get_fixture
from robots import Delta
from solvers import get_solver
from solvers.problem import Problem

GRID = 40


def arch(kappa, jmax=3000.0):
    return Problem.make(Delta(), get_fixture("arch"), kappa=kappa, jmax=[jmax] * 3)


@pytest.mark.parametrize("kappa", [0.5, 0.0])
def test_claimed_cost_is_the_referees_integral(kappa):
    """The claimed J (our Gauss-Legendre in the representation) against the referee's integral of
    the same profile at 32 points per segment (4x its own): equal to 1e-6 relative (measured
    1e-12); feasible, jerk kept between nodes."""
    pr = arch(kappa)
    sol = get_solver("socp3-clarabel").solve(pr, grid=GRID, warmup=False)
    assert sol.status == "optimal", sol.message
    v = judge(pr, sol.s, sol.sd, points=32, sdd=sol.sdd)
    assert v.feasible and v.repair_scale == 1.0 and v.max_jerk_ratio <= 1 + 1e-3
    assert sol.claimed_cost == pytest.approx(v.verified_cost, rel=1e-6)


@pytest.mark.parametrize("solver", ["socp3-clarabel", "copp-copp3-socp"])
def test_kappa_to_one_is_the_time(solver):
    """At kappa = 1 - 1e-6 the verified J is the kappa = 1 verified time within 1e-5 relative
    (J - T = (1 - kappa)(E - T), |E - T| < T here)."""
    near, _ = solve_and_judge(arch(1 - 1e-6), solver, "arch", warmup=False, grid=GRID)
    at_one, _ = solve_and_judge(arch(1.0), solver, "arch", warmup=False, grid=GRID)
    assert near["feasible"] and at_one["feasible"], (near, at_one)
    assert near["cost"] == pytest.approx(at_one["cost"], rel=1e-5)


def test_third_order_is_above_second_order_and_meets_it_as_the_grid_refines():
    """kappa = 0.5: with jerk limits the verified J is above the second-order optimum of the same
    problem without them (socp-clarabel, same grid); with a huge jerk limit (1e7) the gap is the
    representation's rest segments (s ~ t^3 from rest: 3 ds / s'_1 against 2 ds / s'_1, s'_1 ~
    sqrt(ds)), so it shrinks like sqrt(ds): 4x the grid halves it (measured 6.7 % -> 3.1 %)."""
    costs = {}
    for grid in (GRID, 4 * GRID):
        for jmax in (3000.0, 1e7):
            row, _ = solve_and_judge(arch(0.5, jmax), "socp3-clarabel", "arch", warmup=False,
                                     grid=grid)
            assert row["status"] == "optimal" and row["feasible"], row
            costs[grid, jmax] = row["cost"]
        row, _ = solve_and_judge(replace(arch(0.5), j_lo=None, j_hi=None), "socp-clarabel", "arch",
                                 warmup=False, grid=grid)
        costs[grid, None] = row["cost"]
        assert costs[grid, 3000.0] >= costs[grid, 1e7] >= costs[grid, None]
    gaps = [costs[g, 1e7] / costs[g, None] - 1 for g in (GRID, 4 * GRID)]
    assert 0.35 <= gaps[1] / gaps[0] <= 0.65, gaps


def test_copp3_at_kappa_below_one_agrees_with_ours_once_judged():
    """copp-copp3-socp at kappa = 0.5: the referee's J of its profile agrees with socp3-clarabel's
    to 1e-3 (measured 3e-6), a second method.  Its claimed cost is copp's own objective, a
    surrogate (1.1 % above here, 30 % with jmax 1e7), so it is not compared."""
    ours, _ = solve_and_judge(arch(0.5), "socp3-clarabel", "arch", warmup=False, grid=GRID)
    theirs, _ = solve_and_judge(arch(0.5), "copp-copp3-socp", "arch", warmup=False, grid=GRID)
    assert theirs["status"] == "optimal" and theirs["cost"] is not None, theirs
    assert theirs["cost"] == pytest.approx(ours["cost"], rel=1e-3)


@pytest.mark.parametrize("fixture, kappa, grid", [("arch", 1.0, GRID), ("arch", 0.5, GRID),
                                                   ("copp-spline3:0:0", 1.0, 100)])
def test_row_screening_gives_the_same_answer(fixture, kappa, grid):
    """Screening solves each pass with the rows near binding and adds any row its answer breaks:
    the same cost as every row imposed (1e-6 relative, Clarabel's gap), the same pass count
    within one, and the screened answer is feasible with every row at the referee's points."""
    pr = make_problem(fixture, kappa) if ":" in fixture else arch(kappa)
    solver = get_solver("socp3-clarabel")
    full = solver.solve(pr, grid=grid, warmup=False, screen=False)
    screened = solver.solve(pr, grid=grid, warmup=False, screen=True)
    assert full.status == screened.status == "optimal"
    assert screened.claimed_cost == pytest.approx(full.claimed_cost, rel=1e-6)
    assert abs(screened.info["passes"] - full.info["passes"]) <= 1
    imposed = [st["rows"] for st in screened.info["screening"]]
    assert max(imposed) < full.info["screening"][0]["rows"]  # it did screen
    v = judge(pr, screened.s, screened.sd, sdd=screened.sdd)
    assert v.feasible and v.repair_scale == 1.0 and v.max_jerk_ratio <= 1 + 1e-3


def test_jerk_reference_cross_checks_copp(monkeypatch):
    """The jerk reference on arch (jmax 3000, grid 40): socp3-clarabel's certified cost, not
    flagged, copp-topp3-socp's claim within [-1e-6, AGREEMENT3] of it; a copp claim 5 % lower is
    flagged (the reference is then not used silently)."""
    import bench.judge.optimum as optimum
    from bench.judge.optimum import AGREEMENT3, compute_jerk_reference

    ref = compute_jerk_reference(arch(1.0), "arch", GRID)
    assert not ref["flagged"], ref["flags"]
    assert -1e-6 <= ref["disagreement"] <= AGREEMENT3
    ours, _ = solve_and_judge(arch(1.0), "socp3-clarabel", "arch", warmup=False, grid=GRID)
    assert ref["cost"] == pytest.approx(ours["cost"], rel=1e-12)
    real = optimum.solve_and_judge

    def lower_copp(problem, solver, *a, **k):
        row, sol = real(problem, solver, *a, **k)
        if solver == "copp-topp3-socp":
            sol.claimed_cost *= 0.95
        return row, sol

    monkeypatch.setattr(optimum, "solve_and_judge", lower_copp)
    assert compute_jerk_reference(arch(1.0), "arch", GRID)["flagged"]
