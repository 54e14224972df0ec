"""bobrow where numerical integration is hard: a joint's turning point (a dynamic singularity of
its acceleration row, q' = 0) with a closed form, the copp-spline instances whose switching
points an earlier version missed against a second method, and the compiled step against the
rows' own u interval (`integration.u_bounds`), and the compile-ahead run against bobrow's calls."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from paths import copp_spline
from paths.base import GeometricPath
from robots import Kinematic
from solvers import get_solver
from solvers.phase_plane import bobrow_kernels
from solvers.phase_plane.integration import u_bounds
from solvers.problem import Problem

ROOT = Path(__file__).resolve().parent.parent


class _Turn(GeometricPath):
    """One joint, q(s) = L (s - 1/2)^2: it moves down to 0 and back up, reversing at s = 1/2
    (q' = 0 there, so its acceleration row |q' s'' + q'' s'^2| <= A has no s'' and pins
    s'^2 <= A / (2 L): the MVC pinches).  The joint itself does a rest-to-rest move of L / 4
    down and another up, bang-bang at A (below the speed limit), and at the reversal its
    q'' = 2 L s'^2 = A: T = 2 * 2 sqrt(L / (4 A)) = 2 sqrt(L / A), through the pinch exactly."""

    space = "joint"
    name = "turn"
    L = 1.2

    def evaluate(self, s):
        s = np.asarray(s, float)
        d = s - 0.5
        return (self.L * d**2)[:, None], (2 * self.L * d)[:, None], np.full((len(s), 1), 2 * self.L)


@pytest.mark.parametrize("grid", [400, 1001])  # 1001: s = 1/2 between two nodes
def test_a_joints_turning_point_takes_the_closed_form_time(grid):
    path, A = _Turn(), 2.0
    pr = Problem.make(Kinematic(1), path, vmax=10.0, amax=A)
    sol = get_solver("bobrow").solve(pr, grid=grid, warmup=False)
    assert sol.status == "optimal", sol.message
    T = 2 * np.sqrt(path.L / A)
    # the grid's own error (the reversal sits inside a segment, rows bind at nodes) is O(ds)
    assert sol.claimed_cost == pytest.approx(T, rel=1.0 / grid)
    assert sol.claimed_cost > T * (1 - 1e-9)  # never faster than the closed form
    # a second method on the same grid: toppra's reachability sets, to 1e-5
    other = get_solver("toppra").solve(pr, grid=grid, warmup=False)
    assert sol.claimed_cost == pytest.approx(other.claimed_cost, rel=1e-5)
    # the profile passes the reversal at the pinch: s'^2 = A / (2 L) there, within a step's change
    assert np.interp(0.5, sol.s, sol.sd**2) == pytest.approx(A / (2 * path.L), rel=2e-2)


@pytest.mark.parametrize("index", [1, 2])
def test_copp_spline_instances_agree_with_toppra_after_the_referee(index):
    """Instance 1 has a kink of the MVC where its binding pair of rows changes between two nodes
    (s = 0.104), instance 2 a joint's turning point (s = 0.2045); both failed before.  Judged by
    the referee, bobrow's verified time lies within 0.01 % of toppra's (a second method, the
    same grid)."""
    path, limits = copp_spline.instance(0, index)
    pr = Problem.make(Kinematic(7), path, **limits)
    rows = {n: solve_and_judge(pr, n, path.name, grid=1000, warmup=False)[0] for n in ("bobrow", "toppra")}
    assert rows["bobrow"]["status"] == "optimal", rows["bobrow"]["message"]
    assert rows["bobrow"]["cost"] == pytest.approx(rows["toppra"]["cost"], rel=1e-4)


def test_the_compiled_step_is_the_rows_own_interval():
    """`bobrow_kernels.step` against `integration.u_bounds` on random rows: the departure rows'
    interval, cut by the arrival rows and the arrival node's velocity limit, forward and back."""
    rng = np.random.default_rng(7)
    r, n = 5, 3
    a, b, c = rng.normal(size=(n, r)), rng.normal(size=(n, r)), 0.1 * rng.normal(size=(n, r))
    a[1, 2] = 0.0  # a row without s'' (a dynamic singularity) at a node
    h = rng.uniform(1.0, 2.0, r)
    xv = rng.uniform(0.5, 2.0, n)
    ds = np.array([0.01, 0.02])
    fwd_a = a[1:] + 2 * ds[:, None] * b[1:]
    bwd_a = a[:-1] - 2 * ds[:, None] * b[:-1]
    for k in range(2):
        two = 2 * ds[k]
        for x in (0.0, 0.1, 0.4):
            lo, hi, free, _, _ = bobrow_kernels.step(k, x, True, a, b, c, a, b, c, h, xv, xv, two,
                                                     fwd_a, bwd_a)
            l1, h1 = u_bounds(a[k], b[k], c[k], h, [x])
            l2, h2 = u_bounds(fwd_a[k], b[k + 1], c[k + 1], h, [x])
            assert free == pytest.approx(h1[0], abs=1e-12)
            assert lo == pytest.approx(max(l1[0], l2[0], -x / two), abs=1e-12)
            assert hi == pytest.approx(min(h1[0], h2[0], (xv[k + 1] - x) / two), abs=1e-12)
            lo, hi, free, _, _ = bobrow_kernels.step(k, x, False, a, b, c, a, b, c, h, xv, xv, two,
                                                     fwd_a, bwd_a)
            l1, h1 = u_bounds(a[k + 1], b[k + 1], c[k + 1], h, [x])
            l2, h2 = u_bounds(bwd_a[k], b[k], c[k], h, [x])
            assert free == pytest.approx(l1[0], abs=1e-12)
            assert lo == pytest.approx(max(l1[0], l2[0], (x - xv[k]) / two), abs=1e-12)
            assert hi == pytest.approx(min(h1[0], h2[0], x / two), abs=1e-12)


CHILD = r"""
from paths import copp_spline, get_fixture
from robots import Delta, Kinematic
from solvers import get_solver
from solvers.phase_plane import bobrow_kernels
from solvers.problem import Problem

bobrow_kernels.warm_up()  # what the compile-ahead run (bench.sweep.compiled) calls for bobrow
before = set(bobrow_kernels.curve.signatures)
path, limits = copp_spline.instance(0, 1)
problems = [Problem.make(Kinematic(7), path, **limits), Problem.make(Delta(), get_fixture("spring"))]
status = [get_solver("bobrow").solve(pr, grid=200, warmup=False).status for pr in problems]
new = sorted(map(str, set(bobrow_kernels.curve.signatures) - before))
print(" ".join(status), len(before), len(new), *new)
"""


def test_the_compile_ahead_run_covers_bobrows_calls_with_bounds_checked(tmp_path):
    """After bobrow_kernels.warm_up (the forkserver's compile-ahead runs it), bobrow's solves on
    a kinematic and a DELTA problem compile no new kernel signature (a row would pay numba's
    compile in its own timing); run with numba's bounds checks on, in a cache of its own, so an index past an
    array's end raises here."""
    run = subprocess.run([sys.executable, "-c", CHILD], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_BOUNDSCHECK": "1",
                              "NUMBA_CACHE_DIR": str(tmp_path)}, timeout=900)  # a hang guard only
    assert run.returncode == 0, run.stderr[-3000:]
    out = run.stdout.split()
    assert out[:2] == ["optimal", "optimal"], run.stdout
    assert int(out[2]) >= 1 and int(out[3]) == 0, run.stdout


class _Valley(GeometricPath):
    """Two joints: q1 = s, and q2' = w(s) = 1 + BETA (1/2 - |s - 1/2|), a kink at s = 1/2 (a path
    breakpoint: q2'' jumps from +BETA to -BETA).  With |q2'| <= 1 the velocity-limit curve is
    x = 1 / w^2, a V with its non-differentiable bottom x_v = 1 / w(1/2)^2 at s = 1/2; with
    |q1''| = |s''| <= A and 1 / w(1/2)^2 < A < BETA / w(1/2)^3 the V is steeper there than 2 A, so
    the optimal profile brakes into its bottom and accelerates out of it at A, touching the MVC
    only there: x = min(2 A s, x_v + 2 A |s - 1/2|, 2 A (1 - s)), which the V (convex on each
    side) stays above.  The start line meets the braking one at x_1 = (A + x_v) / 2, and each
    line of slope 2 A takes |sqrt(x') - sqrt(x)| / A: T = 2 (2 sqrt(x_1) - sqrt(x_v)) / A."""

    space = "joint"
    name = "valley"
    BETA = 6.0
    breakpoints = (0.5,)

    def evaluate(self, s):
        s = np.asarray(s, float)
        d = 0.5 - np.abs(s - 0.5)
        w = 1 + self.BETA * d
        q2 = np.where(s <= 0.5, s + 0.5 * self.BETA * s**2,
                      0.5 + 0.125 * self.BETA + (s - 0.5) * (1 + 0.5 * self.BETA)
                      - 0.5 * self.BETA * (s - 0.5) ** 2)
        dd = np.where(s < 0.5, self.BETA, -self.BETA)
        return (np.stack([s, q2], 1), np.stack([np.ones_like(s), w], 1),
                np.stack([np.zeros_like(s), dd], 1))


def test_a_non_differentiable_switching_point_where_the_closed_form_puts_it():
    path, A = _Valley(), 0.08
    pr = Problem.make(Kinematic(2), path, vmax=[1e3, 1.0], amax=[A, 1e3])
    sol = get_solver("bobrow").solve(pr, grid=97, warmup=False)  # 0.5 is moved onto a node
    assert sol.status == "optimal", sol.message
    x_v = 1 / (1 + 0.5 * path.BETA) ** 2
    x_1 = 0.5 * (A + x_v)
    assert sol.claimed_cost == pytest.approx(2 * (2 * np.sqrt(x_1) - np.sqrt(x_v)) / A, rel=1e-6)
    assert any(abs(s - 0.5) < 1e-12 for _, s in sol.info["switching_points"]), sol.info
    exact = np.minimum.reduce([2 * A * sol.s, x_v + 2 * A * np.abs(sol.s - 0.5), 2 * A * (1 - sol.s)])
    assert np.allclose(sol.sd**2, exact, rtol=1e-6, atol=1e-12)
