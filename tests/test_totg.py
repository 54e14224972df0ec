"""totg at ends where every q' vanishes, its compiled loop against the same loop run in Python,
its switching points against a closed form, and the exactness of the paths' own pieces.

The rest-to-rest quintic below, q(s) = dq (10 s^3 - 15 s^4 + 6 s^5), is a straight joint-space
line traversed with r(s) = 10 s^3 - 15 s^4 + 6 s^5, monotone on [0, 1] with r' = r'' = 0 at both
ends -- the situation of copp's quintic splines, where s'' is unbounded at the ends.  As r is a
monotone reparametrisation of the line, the time-optimal motion along it is the line's: the
trapezoid in r with the path-space limits of `line_limits`, a closed form independent of r.
"""

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from paths.copp_spline import instance
from paths.csv_path import SplinePath
from paths.stress import ProfilePath, line_limits, straight, trapezoid_time
from robots import Kinematic
from solvers import get_solver
from solvers.phase_plane import totg
from solvers.phase_plane import totg_kernels as K
from solvers.phase_plane import totg_rows as R
from solvers.phase_plane.integration import profile_time
from solvers.phase_plane.totg_switch import switching_points
from solvers.problem import Problem
from tests.test_phase_integration import _TangentPath

DQ = np.array([1.2, -0.5])
SMOOTHSTEP = [6.0, -15.0, 10.0, 0.0, 0.0, 0.0]  # 6 s^5 - 15 s^4 + 10 s^3, highest first


def _rest_to_rest(vmax=(0.9, 1.0), amax=(2.3, 3.0)) -> tuple[Problem, float]:
    path = ProfilePath("smoothstep", np.zeros(2), [(DQ, SMOOTHSTEP)])
    pr = Problem.make(Kinematic(2), path, vmax=list(vmax), amax=list(amax))
    V, A = line_limits(DQ, np.array(vmax), np.array(amax))
    return pr, trapezoid_time(1.0, V, A)


@pytest.mark.parametrize("limits", [((0.9, 1.0), (2.3, 3.0)), ((5.0, 5.0), (2.3, 3.0))])
def test_rest_to_rest_quintic_matches_the_lines_closed_form(limits):
    """Both ends have q' = 0 (every joint): the trajectory leaves and enters them with s''
    unbounded.  Speed limit reached (first) and not (second).  The explicit time steps are
    first order in their length in s (5e-5 here, the cap at the suite's grid of 1000): the
    integrated time lies within 1e-4 of the closed form, and so does the referee's verified
    one of the trajectory itself (`samples=steps`), never below it.  Sampled on the grid (the
    default), constant s'' per segment cannot follow s'' ~ 1/s out of a rest end: the referee
    repairs it, within 1 % of the closed form (measured 0.5 %), never below."""
    pr, T = _rest_to_rest(*limits)
    assert totg.at_rest_ends(pr) == (True, True)
    sol = get_solver("totg").solve(pr, grid=1000, samples="steps", warmup=False)
    assert sol.status == "optimal", sol.message
    assert sol.claimed_cost == pytest.approx(T, rel=1e-4)
    row, _ = solve_and_judge(pr, "totg", "smoothstep", grid=1000, samples="steps", warmup=False)
    assert row["status"] == "optimal", row["message"]
    assert T * (1 - 1e-6) <= row["cost"] <= T * (1 + 1e-4), (row["cost"], T, row["message"])
    on_grid, _ = solve_and_judge(pr, "totg", "smoothstep", grid=1000, warmup=False)
    assert on_grid["status"] == "optimal", on_grid["message"]
    assert T * (1 - 1e-6) <= on_grid["cost"] <= T * 1.01, (on_grid["cost"], T)


def test_the_first_step_out_of_a_rest_end_does_not_set_the_answer(monkeypatch):
    """The implicit first step reaches s = EPS; the max-s'' curves from any x there draw together
    within a few EPS (the rows change on the scale of s), and the time spent within EPS of an end
    scales as EPS^1.5: EPS five times smaller changes the time by less than 1e-6 (ten times
    larger, 1e-4, moves it by 1e-5)."""
    pr, _ = _rest_to_rest()
    t = []
    for eps in (1e-5, 2e-6):
        monkeypatch.setattr(totg, "EPS", eps)
        t.append(get_solver("totg").solve(pr, grid=200, warmup=False).claimed_cost)
    assert t[0] == pytest.approx(t[1], rel=1e-6)


def test_compiled_loop_equals_the_same_loop_run_in_python():
    """The kernel on the path's pieces against integrate.py_func on the path's own evaluation:
    the same steps, the same trajectory to the rounding of the two evaluations (next to an end
    where q' ~ (1 - s)^2 both lose digits to cancellation: 1e-5 of x there) and the same time."""
    pr, _ = _rest_to_rest()
    sing0, sing1 = totg.at_rest_ends(pr)
    n = totg.SEARCH * 50
    sw = switching_points(pr, n, sing0, sing1, totg.EPS)[:3]
    args = ((pr.a_lo, pr.a_hi, pr.v_lo, pr.v_hi), (True, sing0, sing1),
            (1e-3, 1.0 / n, totg.EPS, float(totg.MAX_STEPS)), sw, (0.0, 0.0))
    fast = K.integrate(totg.compiled_path(pr), *args)
    slow = K.integrate.py_func(totg.PathEvaluator(pr), *args)
    assert fast[3] == slow[3] == R.OK
    assert fast[5] == slow[5] and len(fast[0]) == len(slow[0])
    assert np.allclose(fast[0], slow[0], rtol=1e-9, atol=1e-15)
    assert np.allclose(fast[1], slow[1], rtol=1e-5, atol=1e-12)
    inner = (fast[0] > 1e-2) & (fast[0] < 1 - 1e-2)
    assert np.allclose(fast[1][inner], slow[1][inner], rtol=1e-9)
    assert profile_time(fast[0], fast[1]) == pytest.approx(profile_time(slow[0], slow[1]), rel=1e-9)


def test_tangent_switching_point_found_to_rounding_not_to_the_scan():
    """Root-finding on the exact slope condition puts the tangent point of the closed-form path
    (tests/test_phase_integration.py) within 1e-6 of s_t, far inside one scan spacing (2.5e-4)."""
    path = _TangentPath()
    pr = Problem.make(Kinematic(2), path, vmax=[1e3, 1e3], amax=[1.0, path.A2])
    s, _, _, kinds = switching_points(pr, totg.SEARCH * 200, False, False, totg.EPS)
    s_t = path.S0 + 1 / path.BETA
    acc = s[[k == "acceleration" for k in kinds]]
    assert np.min(np.abs(acc - s_t)) < 1e-6


@pytest.mark.parametrize("index", [0, 1])
def test_copp_spline_instance_solves_below_the_grid_profile(index):
    """copp-spline instances (q' = 0 at both ends; instance 1 has a switching point 3e-5 past
    the VLC giving way to the ALC, inside one scan interval, found only by the kink refinement):
    totg answers, and its integrated time lies below toppra's grid profile (the grid costs time;
    totg's trajectory is continuous) but by less than 1 %."""
    path, lim = instance(0, index)
    pr = Problem.make(Kinematic(7), path, **lim)
    sol = get_solver("totg").solve(pr, grid=1000, warmup=False)
    assert sol.status == "optimal", sol.message
    ref = get_solver("toppra").solve(pr, grid=1000, warmup=False).claimed_cost
    assert 0.99 * ref < sol.claimed_cost < ref


@pytest.mark.parametrize("make", [
    lambda: instance(0, 1)[0],
    lambda: SplinePath("c", np.random.default_rng(1).uniform(-1, 1, (40, 3)), space="joint"),
    lambda: SplinePath("q", np.random.default_rng(2).uniform(-1, 1, (40, 3)), space="joint",
                       interp="quintic"),
    lambda: ProfilePath("p", np.zeros(2), [(DQ, SMOOTHSTEP), (np.array([0.0, 1.0]), [1.0, 0.0])]),
])
def test_the_kernels_path_pieces_are_the_path(make):
    """q', q'' from the pieces the kernel evaluates equal the path's own at random s (1e-12
    of their scale): the same polynomials, only rounding differs."""
    path = make()
    pp = path.pieces()
    s = np.random.default_rng(0).uniform(0, 1, 500)
    _, dp, ddp = path.evaluate(s)
    for k, ref in ((1, dp), (2, ddp)):
        assert np.max(np.abs(pp.derivative(k)(s) - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_samples_grid_gives_the_grid_and_a_bad_value_is_refused():
    pr, T = _rest_to_rest()
    sol = get_solver("totg").solve(pr, grid=50, samples="grid", warmup=False)
    assert sol.status == "optimal" and len(sol.s) == 51
    with pytest.raises(ValueError, match="samples must be one of steps, grid"):
        get_solver("totg").solve(pr, grid=50, samples="time", warmup=False)


def test_without_acceleration_limits_totg_says_so():
    """TOTG integrates s'' between acceleration bounds; with velocity limits alone s'' is
    unbounded and its forward pass used to end on an outcome code it had no message for
    (KeyError: 100, a `failed` row).  Now `unsupported`, naming the option."""
    pr = Problem.make(Kinematic(2), straight("vel-only", [1.0, 0.5]), vmax=1.0)
    sol = get_solver("totg").solve(pr, grid=100, warmup=False)
    assert sol.status == "unsupported" and "--amax" in sol.message, sol.message


def test_a_start_speed_the_braking_curve_stays_below_is_infeasible_with_its_reason():
    """A start above the braking curve into the end: the forward curve lies above that curve from
    the start and meets it nowhere.  It used to be cut at a made-up meeting point and the answer
    called optimal with a drop of s' that no limit allows; now `infeasible`, saying why.  Just
    below the critical start speed (2 L a)^(1/2) for one joint, the same problem solves."""
    L, a = 1.0, 0.5
    crit = np.sqrt(2 * L * a)  # the start speed that brakes to rest exactly at the end
    for sd, expected in ((1.2 * crit, "infeasible"), (0.8 * crit, "optimal")):
        pr = Problem.make(Kinematic(1), straight("brake", [L]), vmax=5.0, amax=a, sd_start=sd)
        sol = get_solver("totg").solve(pr, grid=100, warmup=False)
        assert sol.status == expected, (sd, sol.status, sol.message)
    assert "cannot be braked in time" in get_solver("totg").solve(
        Problem.make(Kinematic(1), straight("brake", [L]), vmax=5.0, amax=a, sd_start=1.2 * crit),
        grid=100, warmup=False).message
