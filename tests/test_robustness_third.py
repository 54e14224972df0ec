"""The robustness suite's third-order cases: who runs them, what they expect, and the fast ones
solved (the rest run in `trajbench run --suite robustness`)."""

import numpy as np
import pytest

from bench.judge.outcome import outcome
from bench.judge.row import solve_and_judge
from bench.sweep import robustness as rb
from paths import get_fixture
from robots import get_robot
from solvers import REGISTRY
from solvers.problem import Problem

THIRD = [c.name for c in rb.THIRD_CASES]


def test_only_the_jerk_limited_solvers_run_the_jerk_cases_and_only_those():
    jerk = {n for n, cls in REGISTRY.items() if cls.supports.jerk_limits}
    assert {"socp3-clarabel", "copp-topp3-socp", "copp-topp3-lp", "copp-copp3-socp",
            "ruckig"} <= jerk
    for name, case in rb.CASES.items():
        runs = {n for n in REGISTRY if n not in case.skip}
        assert (runs <= jerk) == (name in THIRD), name
        if name in THIRD:
            assert runs == jerk and case.problem().j_hi is not None
        else:
            assert not runs & jerk


def test_a_path_that_is_not_c3_is_refused_in_one_line():
    with pytest.raises(ValueError) as e:
        Problem.make(get_robot("delta"), get_fixture("adept"), jmax=2000.0)
    assert "C3 path" in str(e.value) and "\n" not in str(e.value)


def test_the_jerk_bound_case_is_jerk_bound_throughout():
    """Four jerk pulses of T / 4: the peak acceleration j T / 4 and the peak speed j (T / 4)^2
    stay below their limits, so only the jerk binds."""
    pr, case = rb.CASES["jerk-bound"].problem(), rb.CASES["jerk-bound"]
    j, a, v = float(pr.j_hi[0]), float(pr.a_hi[0]), float(pr.v_hi[0])
    tau = case.time / 4
    assert j * tau < a and j * tau**2 < v
    assert 2 * j * tau**3 == pytest.approx(1.0, rel=1e-12)  # the distance the pulses cover


@pytest.mark.parametrize("solver, name", [("ruckig", "jerk-tiny-path"), ("ruckig", "jerk-bound"),
                                          ("ruckig", "jerk-boundary-speeds"),
                                          ("socp3-clarabel", "jerk-boundary-speeds"),
                                          ("socp3-clarabel", "jerk-bound")])
def test_the_line_cases_are_solved_correctly(solver, name):
    case = rb.CASES[name]
    grid = case.grid or (2000 if solver == "ruckig" else 100)
    row, _ = solve_and_judge(case.problem(), solver, rb.PREFIX + name, grid=grid, warmup=False)
    mark, ok = outcome(row, case.expect, case.time, case.tol)
    assert ok, (mark, row["status"], row["cost"], case.time, row.get("message"))


def test_ruckig_has_no_answer_off_a_line():
    for name in ("jerk-cusp", "jerk-sparse-20"):
        row, _ = solve_and_judge(rb.CASES[name].problem(), "ruckig", rb.PREFIX + name, warmup=False)
        assert row["status"] == "unsupported", row
    assert np.isfinite(rb.CASES["jerk-boundary-speeds"].time)
