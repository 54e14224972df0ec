"""ra-certified's kernels are compiled ahead (bench.sweep.compiled.compile_all): after it, solving
the DELTA's fixtures (with and without the interior rows, a moving start, a sharp peak that
refines, the exact step where the greedy pass is not exact) and a kinematic line adds no kernel
signature, so no row pays numba's compile.  In a child process (tests/compile_ahead_probe.py)."""

from compile_ahead_probe import signatures_after_compile_all

BODY = r"""
from bench.sweep.robustness import CASES
from paths import get_fixture
from robots import Delta
from solvers import get_solver
from solvers.problem import Problem

problems = [Problem.make(Delta(), get_fixture(f), sd_start=s) for f in ("arch", "adept")
            for s in (0.0, 0.3)] + [CASES["delta-turning-point"].problem(), CASES["cusp"].problem()]
counts["exact"] = 0
for pr in problems:
    for params in ({}, {"interior": 0}, {"certify": False}):
        sol = get_solver("ra-certified").solve(pr, grid=60, warmup=False, **params)
        solved += sol.status == "optimal"
        counts["exact"] += sol.info.get("exact_iterations", 0) > 0
"""


def test_ra_certified_compiles_nothing_after_the_compile_ahead_run():
    modules = ["solvers.phase_plane." + m for m in ("lp2d", "reach", "chain_ipm", "ra_rows")]
    got = signatures_after_compile_all(modules + ["solvers.chord_bound"], BODY)
    assert not got["new"], f"signatures compiled after compile_all: {got['new']}"
    # controllable, forward, the exact step's method and its check, the rows' pack and assembly,
    # the chord margins, every solve, and the exact step ran
    assert got["entries"] >= 7 and got["solved"] == 18 and got["counts"]["exact"] > 0, got
