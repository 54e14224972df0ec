"""The numba kernels (solvers/dp/core.py, solvers/dp/idp.py) never index past an array's end.

Production runs the kernels without bounds checks, as numba compiles them by default: an index one
past the end reads or writes whatever lies there, and a run usually goes on with the right answer
by luck.  Two such bugs (an array one entry short whose last entry is written and read back, a
node's level read one past the grid's end) survived every test that compares answers, so the
kernels' own tests run once more here in a child process with NUMBA_BOUNDSCHECK=1 and a cache of
its own (a kernel compiled without the checks must not be loaded from the shared cache): an
out-of-bounds index is then an IndexError that fails the run.
"""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# the kernels' direct tests, the exhaustive DP sweeps and the short idp runs: every kernel, the
# grids' ends included (the last node, the end's braking window, moving ends)
TESTS = ["tests/test_kernel_mutants.py", "tests/test_idp_kernels.py", "tests/test_dp_exact.py",
         "tests/test_dp_check.py", "tests/test_idp.py", "-k",
         "not fine_grid_optimum and not refinement_brings"]


def test_the_kernels_tests_pass_with_numbas_bounds_checks_on(tmp_path):
    env = {**os.environ, "NUMBA_BOUNDSCHECK": "1", "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                          *TESTS], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=1800)  # a hang guard only: the run takes about a minute
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert " passed" in run.stdout and "error" not in run.stdout.splitlines()[-1]
