"""The referee's audit (bench/judge/audit.py) finds what the referee's eight points miss."""

import json
import subprocess
import sys

import numpy as np
import pytest

from bench.judge.audit import POINTS, audit
from bench.judge.referee import TOL, judge, reconstruct
from bench.sweep.robustness import CASES
from solvers import get_solver


def _row_at(problem, s, sd, at):
    """Every limit ratio at one path parameter `at`, straight from the path dynamics: s'^2 is
    linear in s on the segment holding it, s'' its slope / 2."""
    k = int(np.searchsorted(s, at) - 1)
    b = sd**2
    u = (b[k + 1] - b[k]) / (2 * (s[k + 1] - s[k]))
    y = b[k] + (at - s[k]) / (s[k + 1] - s[k]) * (b[k + 1] - b[k])
    rows = problem.limit_rows(problem.dynamics(np.array([at])))
    torque = np.abs(rows.a[0] * u + rows.b[0] * y + rows.c[0]) / rows.h
    return max(float(torque.max()), float(problem.velocity_ratio(
        problem.dynamics(np.array([at])).dq * np.sqrt(y)).max()))


@pytest.fixture(scope="module")
def between():
    """A profile within every limit at the referee's points and not between them: node-only
    reachability on the DELTA turning point (joint 1's q'' peaks over 1e-4 of s, inside one
    segment), slowed by the referee's own repair scale until its samples are all within."""
    case = CASES["delta-turning-point"]
    problem = case.problem()
    sol = get_solver("ra-certified").solve(problem, warmup=False, grid=case.grid, interior=0)
    assert sol.status == "optimal"
    lam = judge(problem, sol.s, sol.sd).repair_scale
    assert 0 < lam < 1
    return problem, sol.s, sol.sd * lam * (1 - 1e-9)


def test_the_referee_passes_it(between):
    problem, s, sd = between
    v = judge(problem, s, sd)
    assert v.feasible and v.repair_scale == 1.0


def test_the_audit_flags_it_where_the_row_really_breaks(between):
    problem, s, sd = between
    a = audit(problem, s, sd)
    assert not a.within and a.worst > 1 + TOL
    # a second method: the ratio at the point the audit names, from the path dynamics directly
    assert _row_at(problem, s, sd, a.s) == pytest.approx(a.worst, rel=1e-6)
    # and the referee's own points in that segment, read the same way, are all within
    k = int(np.searchsorted(s, a.s) - 1)
    smp = reconstruct(problem, s, sd)
    inside = smp.s[(smp.s > s[k]) & (smp.s < s[k + 1])]
    assert len(inside) == 8 and max(_row_at(problem, s, sd, x) for x in inside) <= 1 + TOL


def test_the_local_maxima_find_more_than_the_samples(between):
    """64 samples in s are 1 / 64 of a segment apart, 40 times the feature's width: the refined
    local maximum is above the best sample."""
    problem, s, sd = between
    a = audit(problem, s, sd)
    assert a.peaks > 0
    k = int(np.searchsorted(s, a.s) - 1)
    sig = np.linspace(0.0, 1.0, POINTS + 2)[1:-1]
    samples = [_row_at(problem, s, sd, s[k] + f * (s[k + 1] - s[k])) for f in sig]
    assert a.worst >= max(samples)


def test_solve_takes_the_audit_flag():
    out = subprocess.run([sys.executable, "-m", "bench", "solve", "--fixture", "arch", "--solver",
                          "ra-certified", "--grid", "20", "--audit", "--json"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    row = json.loads(out.stdout)
    assert row["audit_within"] is True and row["referee_within"] is True
    assert row["audit_ratio"] <= 1 + TOL
