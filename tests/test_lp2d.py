"""The compiled two-variable LP (solvers/phase_plane/lp2d.py) against scipy's HiGHS.

10 000 random LPs are stacked into one block-diagonal LP for linprog (one call: its optimum is
every block's optimum), then each is solved by lp2d; the degenerate set is solved one by one."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

from solvers.phase_plane.lp2d import INFEASIBLE, OPTIMAL, lp2d

HIGHS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
BOX = np.array([-10.0, 10.0, -10.0, 10.0])


def _random_lps(rng, count):
    """Feasible LPs: 3-30 rows through random directions around a random interior point z0."""
    out = []
    for _ in range(count):
        m = int(rng.integers(3, 31))
        ang = rng.uniform(0, 2 * np.pi, m)
        A = np.stack([np.cos(ang), np.sin(ang)], axis=1) * rng.uniform(0.1, 10.0, (m, 1))
        z0 = rng.uniform(-5, 5, 2)
        b = A @ z0 + rng.uniform(0.01, 5.0, m) * np.linalg.norm(A, axis=1)
        out.append((rng.normal(size=2), A, b))
    return out


def test_ten_thousand_random_lps_agree_with_linprog():
    lps = _random_lps(np.random.default_rng(7), 10_000)
    c = np.concatenate([x[0] for x in lps])
    A = sp.block_diag([x[1] for x in lps], format="csr")
    b = np.concatenate([x[2] for x in lps])
    bounds = [(BOX[0], BOX[1]), (BOX[2], BOX[3])] * len(lps)
    ref = linprog(c, A_ub=A, b_ub=b, bounds=bounds, method="highs", options=HIGHS)
    assert ref.status == 0, ref.message
    zs = ref.x.reshape(-1, 2)
    for k, (ck, Ak, bk) in enumerate(lps):
        status, z, value, _ = lp2d(ck, Ak, bk, BOX)
        assert status == OPTIMAL
        want = float(ck @ zs[k])
        scale = 1.0 + abs(want)
        assert abs(value - want) <= 1e-9 * scale, (k, value, want)
        assert np.all(Ak @ z - bk <= 1e-9 * (1 + np.abs(bk)))  # its vertex is feasible


def _one(c, A, b, box=BOX):
    bounds = [(box[0], box[1]), (box[2], box[3])]
    ref = linprog(c, A_ub=A, b_ub=b, bounds=bounds, method="highs", options=HIGHS)
    return ref, lp2d(np.asarray(c, float), np.asarray(A, float), np.asarray(b, float), box)


@pytest.mark.parametrize("A, b", [
    ([[1.0, 0.0], [1.0, 0.0], [-1.0, 0.0]], [1.0, 0.5, 0.5]),  # parallel rows, one redundant
    ([[1.0, 1.0], [-1.0, -1.0]], [1.0, -1.0]),  # the set is a segment: x + u = 1
    ([[1.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0]], [1.0, -1.0, 0.0, 0.0]),  # a point
    ([[0.0, 1.0], [0.0, 1.0], [0.0, 2.0]], [2.0, 2.0, 4.0]),  # the same row thrice
])
@pytest.mark.parametrize("c", [[1.0, 0.0], [-1.0, 0.0], [0.3, -1.0], [-1.0, -1.0]])
def test_degenerate_sets_agree_with_linprog(A, b, c):
    ref, (status, z, value, _) = _one(c, A, b)
    assert ref.status == 0 and status == OPTIMAL
    assert value == pytest.approx(ref.fun, abs=1e-9)


@pytest.mark.parametrize("A, b", [
    ([[1.0, 0.0], [-1.0, 0.0]], [1.0, -1.5]),  # parallel rows facing apart: x <= 1, x >= 1.5
    ([[1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]], [-1.0, 0.0, 0.0]),  # x + u <= -1 with x, u >= 0
    ([[1.0, 0.0]], [-20.0]),  # every point of the box is cut off
])
def test_empty_sets_are_infeasible_for_both(A, b):
    ref, (status, z, value, _) = _one([1.0, 1.0], A, b)
    assert ref.status == 2 and status == INFEASIBLE
    assert np.isnan(value)


def test_an_unbounded_direction_is_held_by_the_box_and_said_so():
    A, b, c = [[1.0, -1.0], [-1.0, -1.0]], [0.0, 0.0], [0.0, -1.0]  # a cone opening upwards
    free = linprog(c, A_ub=A, b_ub=b, bounds=[(None, None)] * 2, method="highs")
    assert free.status == 3  # unbounded without the box
    ref, (status, z, value, on_box) = _one(c, A, b)
    assert ref.status == 0 and status == OPTIMAL and on_box
    assert value == pytest.approx(ref.fun, abs=1e-9) and z[1] == pytest.approx(10.0)
    _, (_, _, _, inside) = _one([0.0, 1.0], A, b)  # the cone's tip: no box row binds
    assert not inside
