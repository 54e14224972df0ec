"""Imported once by the runner's forkserver: everything a row would otherwise load inside its own
timing -- the solver modules and peers, and the DP's compiled sweep (numba's cache)."""

import bench.evaluate  # noqa: F401 -- the import is the point
from solvers import dp_core

dp_core.warm_up()
