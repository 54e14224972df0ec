"""The compile-ahead run (bench.sweep.compiled.compile_all, which the forkserver's preload starts)
compiles every kernel signature a row then calls: a row that met a new signature would pay numba's
compile (seconds) inside its own timing and time limit.  numba keeps one machine-code version per
argument-type signature in each kernel's `signatures`; after compile_all, solving the DELTA's
fixtures with every solver built on the DP kernels, both checks, time-optimal and mixed, with a
moving start, must add none.  In a child process (tests/compile_ahead_probe.py).
(compile_all's idp toy solve calls the sweep with the production types too, after dp_core.warm_up:
a warm_up that compiled the wrong types would be covered there, except for the node-only check's
empty interior arrays, which idp never passes.)
"""

from compile_ahead_probe import signatures_after_compile_all

BODY = r"""
from paths import get_fixture
from robots import Delta
from solvers import get_solver
from solvers.problem import Problem

robot = Delta()
for fixture in ("arch", "adept"):
    for kappa, sd_start in ((1.0, 0.0), (0.5, 0.0), (1.0, 0.3)):
        pr = Problem.make(robot, get_fixture(fixture), kappa=kappa, sd_start=sd_start)
        for name, params in (("singh-modified", {"check": "interior"}),
                             ("singh-modified", {"check": "nodes"}),
                             ("shin", {}), ("idp", {"grid": 60})):
            sol = get_solver(name).solve(pr, **{"grid": 30, "nv": 20, **params})
            solved += sol.status == "optimal"
"""


def test_no_row_compiles_a_kernel_signature_the_compile_ahead_run_left_out():
    got = signatures_after_compile_all(["solvers.dp.core", "solvers.dp.idp"], BODY)
    assert not got["new"], f"signatures compiled after compile_all: {got['new']}"
    # the DP's windows and sweep, idp's reach: compiled and checked; and the solves ran, not
    # failed early (a solve that fails before its sweep would call no kernel)
    assert got["kernels"] == 11 and got["entries"] >= 3 and got["solved"] >= 12, got  # 24 here
