"""ra-certified's kernels are compiled ahead (bench.sweep.compiled.compile_all): after it, solving
the DELTA's fixtures (with and without the interior rows, a moving start, a sharp peak that
refines) and a kinematic line adds no kernel signature, so no row pays numba's compile.  In a
child process (tests/compile_ahead_probe.py)."""

from compile_ahead_probe import signatures_after_compile_all

BODY = r"""
from bench.sweep.robustness import CASES
from paths import get_fixture
from robots import Delta
from solvers import get_solver
from solvers.problem import Problem

problems = [Problem.make(Delta(), get_fixture(f), sd_start=s) for f in ("arch", "adept")
            for s in (0.0, 0.3)] + [CASES["delta-turning-point"].problem(), CASES["cusp"].problem()]
for pr in problems:
    for params in ({}, {"interior": 0}, {"certify": False}):
        solved += get_solver("ra-certified").solve(pr, grid=60, warmup=False, **params).status == "optimal"
"""


def test_ra_certified_compiles_nothing_after_the_compile_ahead_run():
    got = signatures_after_compile_all(["solvers.phase_plane.lp2d", "solvers.phase_plane.reach"],
                                       BODY)
    assert not got["new"], f"signatures compiled after compile_all: {got['new']}"
    assert got["entries"] >= 2 and got["solved"] == 18, got  # controllable and forward, every solve
