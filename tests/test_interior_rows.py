"""`interior=k` of the SOCPs: every limit row imposed inside the segments, so the referee finds
nothing to repair.

The rows are checked against an independent evaluation (the problem's own limit rows at the
interior s, with s'' and s'^2 of the constant-acceleration segment), and the answers against the
referee, where interior=0 (the nodes only) is shown to need repair on the same problems.
"""

import numpy as np
import pytest

from bench.judge.referee import judge
from bench.sweep.runner import make_problem
from paths.random_paths import random_path
from paths.robust_paths import cusp_path, turning_point_path
from solvers import get_solver
from solvers.problem import JUDGE_POINTS, Problem, gauss_fractions
from solvers.socp import interior as socp_interior
from solvers.socp.conic import _frame, b_upper, speed_guess
from solvers.socp.interior import INTERIOR_DEFAULT, interior_excess, interior_points, interior_rows
from tests.cli_check import refused


def test_the_default_is_the_referees_points():
    assert INTERIOR_DEFAULT == JUDGE_POINTS
    x, w = gauss_fractions(JUDGE_POINTS)
    # the referee's quadrature integrates a degree-15 polynomial exactly on [0, 1]
    assert np.all((0 < x) & (x < 1)) and abs(w @ x**15 - 1 / 16) < 1e-14


@pytest.mark.parametrize("fixture", ["adept", "ur5-reach"])
def test_interior_rows_are_the_limit_rows_at_the_interior_points(fixture):
    """W x + w0 of the conic = (a s'' + b s'^2 + c) / h from Problem.limit_rows at the interior s,
    for an arbitrary squared-speed profile; the velocity rows likewise."""
    pr = make_problem(fixture, 1.0)
    dyn = pr.grid_dynamics(40)
    it = interior_points(pr, dyn, 3)
    fr = _frame(pr, dyn, speed_guess(pr, dyn, b_upper(pr, dyn)), timed=False)
    rng = np.random.default_rng(0)
    b = np.r_[0.0, rng.uniform(0.5, 2.0, len(dyn.s) - 2), 0.0] * fr.B  # rest to rest
    x = np.zeros(fr.nx)
    x[: fr.ni] = b[1:-1] / fr.B
    W, w0, V, v = interior_rows(fr, it)
    s, ds = dyn.s, np.diff(dyn.s)
    acc = np.diff(b) / (2 * ds)
    phi, use = it.phi, it.use  # the Gauss-Legendre fractions, and any peak point added
    assert np.allclose(phi[:, :3], gauss_fractions(3)[0])
    si = (s[:-1, None] + phi * ds[:, None])[use]
    d = pr.dynamics(si)
    rows = pr.limit_rows(d)
    sd2 = ((1 - phi) * b[:-1, None] + phi * b[1:, None])[use]
    a_pt = np.broadcast_to(acc[:, None], phi.shape)[use]
    want = (rows.a * a_pt[:, None] + rows.b * sd2[:, None] + rows.c) / rows.h
    np.testing.assert_allclose(W @ x + w0, want.ravel(), rtol=1e-9, atol=1e-9)
    vlc2 = pr.speed_limit(d) ** 2
    fin = np.isfinite(vlc2)
    # V x <= v  <=>  s'^2 <= vlc^2 at the point: the same slack, in units of B
    np.testing.assert_allclose((v - V @ x) * fr.B, (vlc2 - sd2)[fin], rtol=1e-9,
                               atol=1e-9 * vlc2[fin].max())
    # the lazy loop's check reads the same rows off b alone: its excess is the independent one
    exc = np.full(phi.shape, -np.inf)
    with np.errstate(divide="ignore"):
        vel = np.where(fin, sd2 / vlc2 - 1, -np.inf)
    exc[use] = np.maximum(np.abs(want).max(axis=1) - 1, vel)
    np.testing.assert_allclose(interior_excess(it, s, b), exc, rtol=1e-9, atol=1e-9)


def _solve(name, pr, k):
    sol = get_solver(name).solve(pr, warmup=False, interior=k)
    assert sol.status == "optimal", sol.message
    return judge(pr, sol.s, sol.sd)


@pytest.mark.parametrize("name", ["socp-clarabel", "socp-cvxpy"])
@pytest.mark.parametrize("kappa", [1.0, 0.5])
def test_fixture_answers_need_no_repair(name, kappa):
    for fx in ("line", "arch", "spring", "adept", "ur5-reach", "panda-reach"):
        v = _solve(name, make_problem(fx, kappa), INTERIOR_DEFAULT)
        assert v.feasible and v.repair_scale == 1.0, (fx, v.message)
        # every row within Clarabel's feasibility tolerance where the referee looks, not only 1e-3
        assert max(v.max_torque_ratio, v.max_velocity_ratio) < 1 + 1e-5, fx


def test_random_and_held_out_paths_need_no_repair_where_the_nodes_alone_do():
    """Corpus path 0 (seed 0) breaks a torque limit between nodes by 0.2 % when only the nodes
    are imposed; seeds 0 and 11 (held out: no solver was tuned on them) need no repair with the
    interior rows."""
    from robots import get_robot

    delta = get_robot("delta")
    v0 = _solve("socp-clarabel", Problem.make(delta, random_path(0, 0, delta)), 0)
    assert not v0.feasible and v0.repair_scale < 1
    for seed, idx in ((0, 0), (0, 1), (0, 4), (11, 0), (11, 1), (11, 2)):
        for kappa in (1.0, 0.5):
            pr = Problem.make(delta, random_path(seed, idx, delta), kappa=kappa)
            v = _solve("socp-clarabel", pr, INTERIOR_DEFAULT)
            assert v.feasible and v.repair_scale == 1.0, (seed, idx, kappa, v.message)


@pytest.mark.parametrize("build", [turning_point_path, cusp_path])
def test_sharp_paths_need_no_repair_with_the_peak_rows(build):
    """At a turning point or cusp the nodes see nothing of the peak (the profile breaks the torque
    limit by orders of magnitude); the interior rows with their peak point hold it."""
    from robots import get_robot

    pr = Problem.make(get_robot("delta"), build())
    assert _solve("socp-clarabel", pr, 0).max_torque_ratio > 10
    for name in ("socp-clarabel", "socp-casadi"):
        v = _solve(name, pr, INTERIOR_DEFAULT)
        assert v.feasible and v.repair_scale == 1.0, (name, v.message)


@pytest.mark.parametrize("value, why", [("-1", "a whole number >= 0"), ("2.5", "a whole number"),
                                        ("many", "a whole number")])
def test_a_bad_interior_value_exits_2_with_one_line(capsys, value, why):
    refused(capsys, ["solve", "--solver", "socp-clarabel", "--fixture", "line", "--param",
                     f"interior={value}"], "interior must be", why)


def test_interior_zero_is_the_node_only_problem():
    pr = make_problem("arch", 1.0)
    assert interior_points(pr, pr.grid_dynamics(20), 0) is None


@pytest.mark.parametrize("fixture", ["arch", "adept"])
def test_more_rows_never_lower_the_cost(fixture):
    """The interior rows only add constraints to the node-only problem: its optimum is a lower
    bound (to the solver's gap, 1e-6), and the rows inside a segment do bind somewhere."""
    pr = make_problem(fixture, 1.0)
    j0 = get_solver("socp-clarabel").solve(pr, warmup=False, interior=0).claimed_cost
    j8 = get_solver("socp-clarabel").solve(pr, warmup=False).claimed_cost
    assert j8 >= j0 * (1 - 1e-6)
    assert j8 > j0 * (1 + 1e-7)


# Lazy rows (socp_interior.solve_lazy) against the full interior problem (lazy=False).  Both are
# Clarabel optima to a relative duality gap of 1e-6 (socp_common.CLARABEL_SETTINGS), so their costs
# agree to that: LAZY_RTOL.  Measured differences are below 1e-7.
LAZY_RTOL = 1e-6


def _lazy_and_full(name, pr):
    lazy = get_solver(name).solve(pr, warmup=False)
    full = get_solver(name).solve(pr, warmup=False, lazy=False)
    assert lazy.status == full.status == "optimal", (lazy.message, full.message)
    v = judge(pr, lazy.s, lazy.sd)
    assert v.feasible and v.repair_scale == 1.0, v.message
    assert lazy.claimed_cost == pytest.approx(full.claimed_cost, rel=LAZY_RTOL)
    return lazy, full


@pytest.mark.parametrize("build", [turning_point_path, cusp_path])
@pytest.mark.parametrize("kappa", [1.0, 0.5])
def test_lazy_rows_give_the_full_problems_optimum_on_sharp_paths(build, kappa):
    """The node-only answer breaks the torque limit tenfold at the peak (above), so the loop must
    add rows: a second round at least, far fewer rows than the full problem, the same optimum."""
    from robots import get_robot

    pr = Problem.make(get_robot("delta"), build(), kappa=kappa)
    lazy, full = _lazy_and_full("socp-clarabel", pr)
    assert lazy.info["interior_rounds"] >= 2 and not lazy.info["interior_full"]
    it = interior_points(pr, pr.grid_dynamics(400), INTERIOR_DEFAULT)
    assert 0 < lazy.info["interior_rows_added"] < 0.1 * it.use.sum() * it.A.shape[2]


@pytest.mark.parametrize("name", ["socp-cvxpy", "socp-casadi"])
def test_lazy_rows_in_the_other_adapters(name):
    from robots import get_robot

    pr = Problem.make(get_robot("delta"), cusp_path(), kappa=0.5)
    lazy, _ = _lazy_and_full(name, pr)
    assert lazy.info["interior_rounds"] >= 2


def test_lazy_rows_on_corpus_paths_that_need_them():
    """Corpus path 0 breaks a torque limit between nodes with the nodes alone (above)."""
    from robots import get_robot

    delta = get_robot("delta")
    for idx, kappa in ((0, 1.0), (0, 0.5), (4, 1.0)):
        lazy, _ = _lazy_and_full("socp-clarabel", Problem.make(delta, random_path(0, idx, delta),
                                                               kappa=kappa))
        assert lazy.info["interior_rounds"] >= 2, idx


@pytest.mark.parametrize("fixture", ["adept", "arch"])
def test_lazy_rows_under_a_binding_deadline(fixture):
    """A deadline between the time optimum and the free optimum binds: the loop runs in every
    phase (free, time-optimal, with tf) and keeps its rows across them."""
    from dataclasses import replace

    fast = get_solver("socp-clarabel").solve(make_problem(fixture, 1.0), warmup=False)
    slow = get_solver("socp-clarabel").solve(make_problem(fixture, 0.5), warmup=False)
    tf = 0.5 * (fast.info["claimed_time"] + slow.info["claimed_time"])
    pr = replace(make_problem(fixture, 0.5), tf=tf)
    lazy, _ = _lazy_and_full("socp-clarabel", pr)
    assert lazy.info.get("deadline_binds") and lazy.info["claimed_time"] <= tf * (1 + 1e-6)
    assert lazy.info["interior_rounds"] >= 3  # the free problem's rows, then the deadline's


def test_lazy_rows_fall_back_to_the_full_problem_after_the_cap(monkeypatch):
    from robots import get_robot

    monkeypatch.setattr(socp_interior, "MAX_ROUNDS", 1)
    pr = Problem.make(get_robot("delta"), turning_point_path())
    lazy, full = _lazy_and_full("socp-clarabel", pr)
    # one lazy solve, then the full problem; certify's refinement (a worst point imposed on a
    # bumpy segment) solves the full problem once more per round
    assert lazy.info["interior_full"]
    assert lazy.info["interior_rounds"] == 2 + lazy.info.get("refine_rounds", 0)


def test_a_bad_lazy_value_exits_2_with_one_line(capsys):
    refused(capsys, ["solve", "--solver", "socp-clarabel", "--fixture", "line", "--param",
                     "lazy=maybe"], "lazy must be", "true or false")
