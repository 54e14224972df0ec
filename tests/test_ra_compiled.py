"""ra-certified's kernels are compiled ahead (bench.sweep.compiled.compile_all): after it, solving
the DELTA's fixtures (with and without the interior rows, a moving start, a sharp peak that
refines, the exact step where the greedy pass is not exact) and a kinematic line adds no kernel
signature, so no row pays numba's compile.  In a
child process, as tests/test_compiled_ahead.py does it."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import numba
from bench.sweep.compiled import compile_all
from bench.sweep.robustness import CASES
from paths import get_fixture
from robots import Delta
from solvers import get_solver
from solvers.phase_plane import chain_ipm, lp2d, reach

kernels = {f"{m.__name__}.{k}": v for m in (lp2d, reach, chain_ipm) for k, v in vars(m).items()
           if isinstance(v, numba.core.registry.CPUDispatcher)}
compile_all()
before = {k: set(v.signatures) for k, v in kernels.items()}
from solvers.problem import Problem
problems = [Problem.make(Delta(), get_fixture(f), sd_start=s) for f in ("arch", "adept")
            for s in (0.0, 0.3)] + [CASES["delta-turning-point"].problem(), CASES["cusp"].problem()]
solved = exact = 0
for pr in problems:
    for params in ({}, {"interior": 0}, {"certify": False}):
        sol = get_solver("ra-certified").solve(pr, grid=60, warmup=False, **params)
        solved += sol.status == "optimal"
        exact += sol.info.get("exact_iterations", 0) > 0
new = {k: sorted(map(str, set(v.signatures) - before[k])) for k, v in kernels.items()}
new = {k: v for k, v in new.items() if v}
assert not new, f"signatures compiled after compile_all: {new}"
print("entries", sum(map(bool, before.values())), "optimal", solved, "exact", exact)
"""


def test_ra_certified_compiles_nothing_after_the_compile_ahead_run():
    run = subprocess.run([sys.executable, "-c", CHILD], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    entries, optimal, exact = map(int, run.stdout.split()[1::2])
    # controllable, forward and the exact step's method, every solve, and the exact step ran
    assert entries >= 3 and optimal == 18 and exact > 0, run.stdout
