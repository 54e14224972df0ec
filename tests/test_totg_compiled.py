"""totg's kernels are compiled ahead (bench.sweep.compiled.compile_all): after it, totg solving a
copp-spline instance (a quintic spline at rest at both ends: the switching-point scan on the
path's pieces, the loop, the sampling), a kinematic line, the robustness suite's line where
only velocity binds and a path without polynomial pieces (the scan on the path's own
evaluation, the loop in Python calling the compiled helpers) adds no kernel signature, so no
row pays numba's compile.  In a child process (tests/compile_ahead_probe.py)."""

from compile_ahead_probe import signatures_after_compile_all

BODY = r"""
import numpy as np
from bench.sweep.robustness import CASES
from paths import GeometricPath
from paths.copp_spline import instance
from paths.stress import straight
from robots import Kinematic
from solvers import get_solver
from solvers.problem import Problem


class Bent(GeometricPath):  # a joint-space path with no pieces
    space = "joint"

    def evaluate(self, s):
        s = np.asarray(s, float)
        return (np.stack([s, np.sin(s)], 1), np.stack([1 + 0 * s, np.cos(s)], 1),
                np.stack([0 * s, -np.sin(s)], 1))


path, lim = instance(0, 0)
bent = Bent()
problems = [Problem.make(Kinematic(7), path, **lim),
            Problem.make(Kinematic(3), straight("line", [0.8, -0.5, 0.3]), vmax=1.0, amax=2.0),
            CASES["velocity-only"].problem(),
            Problem.make(Kinematic(2), bent, vmax=1.0, amax=2.0)]
counts["compiled"] = 0
for pr in problems:
    sol = get_solver("totg").solve(pr, grid=200, warmup=False)
    solved += sol.status == "optimal"
    counts["compiled"] += bool(sol.info.get("compiled"))
"""


def test_totg_compiles_nothing_after_the_compile_ahead_run():
    got = signatures_after_compile_all(["solvers.phase_plane." + m for m in (
        "totg_kernels", "totg_rows", "totg_scan", "totg_sampling")], BODY)
    assert not got["new"], f"signatures compiled after compile_all: {got['new']}"
    # the loop, the scan's two kernels and the sampling were compiled ahead; every solve
    # answered, three of them on the path's pieces and one (the bent path) without
    assert got["entries"] >= 4 and got["solved"] == 4 and got["counts"]["compiled"] == 3, got
