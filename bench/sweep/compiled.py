"""The sweep's machine code: numba compiles the DP's, idp's, ra-certified's, bobrow's, totg's and
socp3-clarabel's kernels on first use and keeps them in its on-disk cache.  `compile_all` makes every
kernel a row calls ready, on toy problems with the argument types of the real calls; run as a
script it is the forkserver's compile-ahead process.

On a fresh clone numba's cache is empty and compiling takes 15-20 s of one core; the forkserver
starts this as a process of its own on the other core while it imports the backends, then loads
the kernels from the cache (bench.sweep.preload).  With the cache warm this is a cache load.
"""

from __future__ import annotations

import sys


def compile_all() -> None:
    # lazily: run as a script this module is the compile-ahead child, which must tie its life to
    # its parent (die_with_parent) before it spends seconds importing the solvers
    from paths.stress import ProfilePath, straight
    from robots.kinematic import Kinematic
    from solvers import get_solver
    from solvers.dp import core as dp_core
    from solvers.phase_plane import bobrow_kernels, chain_ipm
    from solvers.problem import Problem
    from solvers.third_order import banded_ipm

    dp_core.warm_up()
    bobrow_kernels.warm_up()  # bobrow's curve and step
    # idp's own kernels (its reach and band) on a two-joint line with speed and acceleration rows
    toy = Problem.make(Kinematic(2), straight("compile", [1.0, 0.5]), vmax=1.0, amax=1.0)
    sol = get_solver("idp").solve(toy, grid=8, nv=3, warmup=False)
    if sol.status != "optimal":  # the kernels ran; a changed toy would show here, not in a row
        raise RuntimeError(f"idp's compile run ended {sol.status}: {sol.message}")
    # ra-certified's polygon LP and passes (their argument types do not depend on the problem)
    sol = get_solver("ra-certified").solve(toy, grid=8, warmup=False)
    if sol.status != "optimal":
        raise RuntimeError(f"ra-certified's compile run ended {sol.status}: {sol.message}")
    chain_ipm.warm_up()  # its exact optimum's kernels, which the toy's greedy answer does not need
    banded_ipm.warm_up()  # socp3-clarabel's time-optimal passes
    # totg's loop and scan on a path's pieces and its sampling (argument types fixed for every
    # path: totg hands the kernels writable copies)
    # and on a path without pieces: the loop runs in Python, calling its compiled helpers, and
    # the switching-point scan takes the path's own evaluation
    class Unpieced(ProfilePath):
        def pieces(self):
            return None

    line = Unpieced("compile", [0.0, 0.0], [([1.0, 0.5], [1.0, 0.0])])
    for pr in (toy, Problem.make(Kinematic(2), line, vmax=0.3, amax=3.0)):  # VLC followed
        sol = get_solver("totg").solve(pr, grid=8, warmup=False)
        if sol.status != "optimal":
            raise RuntimeError(f"totg's compile run ended {sol.status}: {sol.message}")


if __name__ == "__main__":  # the forkserver's compile-ahead child: `compiled.py <its pid>`
    import os

    from bench.sweep.lifeline import die_with_parent  # lazily: the script's own entry, see above

    # the pid given is the check: a parent that died before the request took effect leaves this
    # process adopted, with a parent id die_with_parent cannot tell from the first one
    if not die_with_parent() or os.getppid() != int(sys.argv[1]):
        sys.exit(1)
    compile_all()
    sys.exit(0)
