"""Imported once by the runner's forkserver: everything a row would otherwise load inside its own
timing -- the solver modules and their backends, and the DP's and idp's compiled kernels (numba's
cache) -- and the request to die with the runner (bench.sweep.lifeline)."""

import os
import subprocess
import sys

from bench.sweep.lifeline import die_with_parent

die_with_parent()
# the kernels compile (seconds, when numba's cache is empty) on the other core while this process
# imports the backends; failing there, they compile here below
_ahead = subprocess.Popen([sys.executable, "-m", "bench.sweep.compiled", str(os.getpid())],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

import bench.judge.row  # noqa: E402, F401 -- the import is the point
from bench.sweep.compiled import compile_all  # noqa: E402
from solvers import REGISTRY  # noqa: E402

for _cls in REGISTRY.values():
    _cls.unavailable()  # imports the backends that import; a missing one stays the row's answer
_ahead.wait()
try:
    compile_all()  # from numba's cache now
except Exception:  # noqa: BLE001 -- never the whole sweep: the rows compile on first use, and a
    pass  # kernel that cannot is its own solver's `failed` rows, with their message
