"""socp3-clarabel's banded interior-point method (solvers/third_order/banded_ipm.py): its banded LU
against LAPACK's, and its passes against Clarabel's on the same passes (a second method), at rest,
between moving ends, on the DELTA with torques and on copp's splines; where it does not converge,
Clarabel solves the pass and the answer is Clarabel's."""

import numpy as np
import pytest
from scipy.linalg import solve_banded

from bench.judge.referee import judge
from bench.sweep.robustness import CASES
from bench.sweep.runner import make_problem
from solvers import get_solver
from solvers.third_order import banded_ipm


@pytest.mark.parametrize("seed", range(40))
def test_band_lu_solves_as_lapack_does_with_pivoting(seed):
    """Random matrices of half-bandwidth 4, a quarter of them with zero diagonals (a saddle
    point's lambda block: no factorisation without pivoting), against scipy's solve_banded."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    kl = ku = banded_ipm.KL
    A = np.zeros((n, n))
    for off in range(-kl, ku + 1):
        A += np.diag(rng.normal(size=n - abs(off)), off) if abs(off) < n else 0.0
    if seed % 4 == 0:
        A[np.arange(0, n, 3), np.arange(0, n, 3)] = 0.0
    b = rng.normal(size=n)
    ab = np.zeros((2 * kl + ku + 1, n))
    for i in range(n):
        for j in range(max(0, i - kl), min(n, i + ku + 1)):
            ab[banded_ipm.DIAG + i - j, j] = A[i, j]
    piv = np.zeros(n, np.int64)
    assert np.linalg.cond(A) < 1e8  # the draws are regular (fixed seeds)
    assert banded_ipm._band_lu(ab, piv)
    x = b.copy()
    banded_ipm._band_solve(ab, piv, x)
    lapack = np.zeros((kl + ku + 1, n))
    for i in range(n):
        for j in range(max(0, i - kl), min(n, i + ku + 1)):
            lapack[ku + i - j, j] = A[i, j]
    ref = solve_banded((kl, ku), lapack, b)
    assert np.allclose(x, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())
    assert np.allclose(A @ x, b, atol=1e-8 * max(1.0, np.abs(b).max()))


def _problems():
    return {
        "jerk-bound": (CASES["jerk-bound"].problem(), 100),  # jerk binds throughout
        "jerk-boundary-speeds": (CASES["jerk-boundary-speeds"].problem(), 100),  # moving ends
        "jerk-sparse-20": (CASES["jerk-sparse-20"].problem(), 20),  # the DELTA's torques, 20 segments
        "copp-spline3:0:0": (make_problem("copp-spline3:0:0", 1.0), 300),
    }


@pytest.mark.parametrize("name", list(_problems()))
def test_banded_passes_give_clarabels_answer(name):
    """The same passes solved by both methods: every banded solve converged, the two answers'
    travel times agree to 1e-6 (Clarabel's gap tolerance is 1e-6 relative) and their node speeds
    to 1e-4, both pass the referee unrepaired, and the banded one is not slower."""
    pr, grid = _problems()[name]
    solver = get_solver("socp3-clarabel")
    fast = solver.solve(pr, grid=grid, warmup=False)
    slow = solver.solve(pr, grid=grid, warmup=False, kkt="clarabel")
    assert fast.status == slow.status == "optimal", (fast.message, slow.message)
    methods = [m for st in fast.info["screening"] for m, _ in st["solves"]]
    assert set(methods) == {"banded"}, methods
    assert {m for st in slow.info["screening"] for m, _ in st["solves"]} == {"clarabel"}
    assert fast.claimed_cost == pytest.approx(slow.claimed_cost, rel=1e-6)
    assert fast.claimed_cost <= slow.claimed_cost * (1 + 1e-9)
    assert np.allclose(fast.sd, slow.sd, rtol=1e-4, atol=1e-4 * slow.sd.max())
    for sol in (fast, slow):
        v = judge(pr, sol.s, sol.sd, sdd=sol.sdd)
        assert v.feasible and v.repair_scale == 1.0, v


def test_a_pass_it_does_not_converge_on_goes_to_clarabel(monkeypatch):
    """With the method made to fail, each solve is recorded as not converged, then Clarabel's,
    and the answer is kkt="clarabel"'s."""
    pr, grid = _problems()["jerk-boundary-speeds"]
    solver = get_solver("socp3-clarabel")
    ref = solver.solve(pr, grid=grid, warmup=False, kkt="clarabel")
    real = banded_ipm.solve

    def fails(ch, x0):
        x, ok, it, f = real(ch, x0)
        return x, False, it, f

    monkeypatch.setattr(banded_ipm, "solve", fails)
    sol = solver.solve(pr, grid=grid, warmup=False)
    solves = [m for st in sol.info["screening"] for m, _ in st["solves"]]
    assert solves[0::2] == ["banded, not converged"] * (len(solves) // 2), solves
    assert solves[1::2] == ["clarabel"] * (len(solves) // 2), solves
    assert sol.status == "optimal" and sol.claimed_cost == ref.claimed_cost


def test_energy_terms_stay_with_clarabel():
    """kappa < 1: the banded method has no energy term, so every solve is Clarabel's."""
    pr = CASES["jerk-sparse-20"].problem()
    from dataclasses import replace

    sol = get_solver("socp3-clarabel").solve(replace(pr, kappa=0.5), grid=20, warmup=False)
    assert sol.status == "optimal", sol.message
    assert {m for st in sol.info["screening"] for m, _ in st["solves"]} == {"clarabel"}


def test_kkt_takes_only_its_two_methods():
    with pytest.raises(ValueError, match="kkt"):
        get_solver("socp3-clarabel").check_params({"kkt": "qdldl"})


def test_its_kernels_are_compiled_ahead():
    """After bench.sweep.compiled.compile_all, socp3-clarabel at rest, between moving ends and on
    the DELTA adds no kernel signature (a row would pay numba's compile in its own timing)."""
    from compile_ahead_probe import signatures_after_compile_all

    body = r"""
from bench.sweep.robustness import CASES
from solvers import get_solver
for name, grid in (("jerk-bound", 40), ("jerk-boundary-speeds", 40), ("jerk-sparse-20", 20)):
    sol = get_solver("socp3-clarabel").solve(CASES[name].problem(), grid=grid, warmup=False)
    solved += sol.status == "optimal"
    counts[name] = sorted({m for st in sol.info["screening"] for m, _ in st["solves"]})
"""
    got = signatures_after_compile_all(["solvers.third_order.banded_ipm"], body)
    assert not got["new"], f"signatures compiled after compile_all: {got['new']}"
    assert got["solved"] == 3 and all(v == ["banded"] for v in got["counts"].values()), got
    assert got["entries"] >= 1, got
