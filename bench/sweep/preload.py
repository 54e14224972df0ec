"""Imported once by the runner's forkserver: everything a row would otherwise load inside its own
timing -- the solver modules and their backends, and the DP's compiled sweep (numba's cache) --
and the request to die with the runner (bench.sweep.lifeline)."""

import bench.judge.row  # noqa: F401 -- the import is the point
from bench.sweep.lifeline import die_with_parent
from solvers import REGISTRY, dp_core

die_with_parent()
for _cls in REGISTRY.values():
    _cls.unavailable()  # imports the backends that import; a missing one stays the row's answer
dp_core.warm_up()
