"""socp3-clarabel's speed rules for row screening (solvers/third_order/socp3_clarabel.py), checked
against the referee: a first pass whose screened answer breaks rows is only a point to linearise
at, never an answer or a pass cost; the rows a pass ends with are carried into the next; and the
answer is the one with every row imposed (the referee certifies it, its cost is the full
problem's)."""

import numpy as np
import pytest

from bench.judge.referee import judge
from bench.sweep.runner import make_problem
from paths import get_fixture
from robots import Delta
from solvers import get_solver
from solvers.problem import Problem


@pytest.fixture(scope="module")
def spline():
    """copp-spline3 instance 0 at 100 segments: its first screened pass breaks rows (measured)."""
    pr = make_problem("copp-spline3:0:0", 1.0)
    return pr, get_solver("socp3-clarabel").solve(pr, grid=100, warmup=False)


def test_a_relaxed_first_pass_is_no_answer_and_no_pass_cost(spline):
    """The relaxed first pass counts as a linearisation (`passes`) but not in `pass_costs`; the
    answer is the last full pass's, certified by the referee at its own points, and its claimed
    cost is that pass's recomputed time.  Returning the relaxed answer would break rows."""
    pr, sol = spline
    first = sol.info["screening"][0]
    assert sol.status == "optimal" and first.get("relaxed")
    assert len(sol.info["pass_costs"]) == sol.info["passes"] - 1
    assert sol.claimed_cost == sol.info["pass_costs"][-1]
    v = judge(pr, sol.s, sol.sd, sdd=sol.sdd)
    assert v.feasible and v.repair_scale == 1.0 and v.max_jerk_ratio <= 1 + 1e-3
    assert v.verified_cost == pytest.approx(sol.claimed_cost, rel=1e-9)


def test_the_rows_a_pass_ends_with_are_carried(spline):
    """Every pass imposes at least the rows the previous pass ended with (the carry that spares
    the second pass a second solve): the imposed counts never decrease."""
    rows = [st["rows"] for st in spline[1].info["screening"]]
    assert np.all(np.diff(rows) >= 0), rows


def test_without_jerk_limits_one_pass_is_the_answer():
    """Without jerk limits there is one pass and nothing to linearise: it is never treated as a
    relaxed first pass, so the answer is there, optimal and certified."""
    pr = Problem.make(Delta(), get_fixture("arch"))
    sol = get_solver("socp3-clarabel").solve(pr, grid=40, warmup=False)
    assert sol.status == "optimal" and sol.info["passes"] == 1, sol.message
    assert not sol.info["screening"][0].get("relaxed")
    v = judge(pr, sol.s, sol.sd, sdd=sol.sdd)
    assert v.feasible and v.repair_scale == 1.0
