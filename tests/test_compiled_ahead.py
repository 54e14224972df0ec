"""The compile-ahead run (bench.sweep.compiled.compile_all, which the forkserver's preload starts)
compiles every kernel signature a row then calls: a row that met a new signature would pay numba's
compile (seconds) inside its own timing and time limit.  numba keeps one machine-code version per
argument-type signature in each kernel's `signatures`; after compile_all, solving the DELTA's
fixtures with every solver built on the DP kernels, both checks, time-optimal and mixed, with a
moving start, must add none.  In a child process: this one has compiled other signatures already.
(compile_all's idp toy solve calls the sweep with the production types too, after dp_core.warm_up:
a warm_up that compiled the wrong types would be covered there, except for the node-only check's
empty interior arrays, which idp never passes.)
"""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import numba
from bench.sweep.compiled import compile_all
from paths import get_fixture
from robots import Delta
from solvers import get_solver
from solvers.dp import core as dp_core
from solvers.dp import idp
from solvers.problem import Problem

kernels = {f"{m.__name__}.{k}": v for m in (dp_core, idp) for k, v in vars(m).items()
           if isinstance(v, numba.core.registry.CPUDispatcher)}
compile_all()
before = {k: set(v.signatures) for k, v in kernels.items()}
# the entry kernels carry signatures; a kernel called only by kernels is linked into its callers
robot, solved = Delta(), 0
for fixture in ("arch", "adept"):
    for kappa, sd_start in ((1.0, 0.0), (0.5, 0.0), (1.0, 0.3)):
        pr = Problem.make(robot, get_fixture(fixture), kappa=kappa, sd_start=sd_start)
        for name, params in (("singh-modified", {"check": "interior"}),
                             ("singh-modified", {"check": "nodes"}),
                             ("shin", {}), ("idp", {"grid": 60})):
            sol = get_solver(name).solve(pr, **{"grid": 30, "nv": 20, **params})
            solved += sol.status == "optimal"
new = {k: sorted(map(str, set(v.signatures) - before[k])) for k, v in kernels.items()}
new = {k: v for k, v in new.items() if v}
assert not new, f"signatures compiled after compile_all: {new}"
print("kernels", len(kernels), "entries", sum(map(bool, before.values())), "optimal", solved)
"""


def test_no_row_compiles_a_kernel_signature_the_compile_ahead_run_left_out():
    run = subprocess.run([sys.executable, "-c", CHILD], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)},
                         timeout=900)  # a hang guard only
    assert run.returncode == 0, run.stderr[-3000:]
    kernels, entries, optimal = map(int, run.stdout.split()[1::2])
    # the DP's windows and sweep, idp's reach: compiled and checked; and the solves ran, not
    # failed early (a solve that fails before its sweep would call no kernel)
    assert kernels == 11 and entries >= 3 and optimal >= 12, run.stdout  # 24 here
