"""socp3-clarabel's row screening across passes (solvers/third_order/socp3_clarabel.py): a pass
starts from the rows the previous pass ended with, and the answer is still the one with every row
imposed (tests/test_third_order_mixed.py compares the costs; here the referee certifies it)."""

import numpy as np

from bench.judge.referee import judge
from bench.sweep.runner import make_problem
from solvers import get_solver


def test_the_rows_a_pass_ends_with_are_carried_and_the_answer_is_certified():
    """copp-spline3 instance 0 at 400 segments, whose first pass breaks rows: every later pass
    imposes at least the rows the previous one ended with (the carry that spares it a second
    solve), so the imposed counts never decrease and each later pass solves once; the answer
    keeps every row at the referee's points."""
    pr = make_problem("copp-spline3:0:0", 1.0)
    sol = get_solver("socp3-clarabel").solve(pr, grid=400, warmup=False)
    assert sol.status == "optimal", sol.message
    rows = [st["rows"] for st in sol.info["screening"]]
    rounds = [st["rounds"] for st in sol.info["screening"]]
    assert rounds[0] >= 2, rounds  # the case this test is about: the first pass broke rows
    assert np.all(np.diff(rows) >= 0), rows
    assert all(r == 1 for r in rounds[1:]), rounds
    v = judge(pr, sol.s, sol.sd, sdd=sol.sdd)
    assert v.feasible and v.repair_scale == 1.0 and v.max_jerk_ratio <= 1 + 1e-3
