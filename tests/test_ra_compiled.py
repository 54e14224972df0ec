"""ra-certified's kernels are compiled ahead (bench.sweep.compiled.compile_all): after it, solving
the DELTA's fixtures (with and without the interior rows, a moving start, a sharp peak that
refines) and a kinematic line adds no kernel signature, so no row pays numba's compile.  In a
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
from solvers.phase_plane import lp2d, reach

kernels = {f"{m.__name__}.{k}": v for m in (lp2d, reach) for k, v in vars(m).items()
           if isinstance(v, numba.core.registry.CPUDispatcher)}
compile_all()
before = {k: set(v.signatures) for k, v in kernels.items()}
from solvers.problem import Problem
problems = [Problem.make(Delta(), get_fixture(f), sd_start=s) for f in ("arch", "adept")
            for s in (0.0, 0.3)] + [CASES["delta-turning-point"].problem(), CASES["cusp"].problem()]
solved = 0
for pr in problems:
    for params in ({}, {"interior": 0}, {"certify": False}):
        solved += get_solver("ra-certified").solve(pr, grid=60, warmup=False, **params).status == "optimal"
new = {k: sorted(map(str, set(v.signatures) - before[k])) for k, v in kernels.items()}
new = {k: v for k, v in new.items() if v}
assert not new, f"signatures compiled after compile_all: {new}"
print("entries", sum(map(bool, before.values())), "optimal", solved)
"""


def test_ra_certified_compiles_nothing_after_the_compile_ahead_run():
    run = subprocess.run([sys.executable, "-c", CHILD], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    entries, optimal = map(int, run.stdout.split()[1::2])
    assert entries >= 2 and optimal == 18, run.stdout  # controllable and forward, every solve
