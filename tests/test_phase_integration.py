"""totg and bobrow, the numerical-integration planners, against closed forms and the reference.

The travel times compared are each solver's own integrated time (`claimed_cost`): both hold s''
constant on every step or piece, so x = s'^2 is linear in s there and the time is exact, with the
kinks where two curves (or a curve and a limit curve) meet found inside a step or segment.  The
grids below are chosen so that no switching point falls on a node: the profile sampled on the
grid then differs from the integrated one, and only the integrated time can meet 1e-6.
"""

import numpy as np
import pytest

from bench.judge.optimum import get_reference
from bench.judge.row import solve_and_judge
from paths import get_fixture
from paths.base import GeometricPath
from paths.stress import straight, trapezoid_time
from robots import Delta, Kinematic
from solvers import get_solver
from solvers.phase_plane import totg
from solvers.problem import Problem

GRID = 97  # segments: the trapezoids' corners fall inside segments


def _line(length, vmax, amax, amin=None):
    return Problem.make(Kinematic(1), straight("line", [length]), vmax=vmax, amax=amax, amin=amin)


def _asymmetric_time(length, v, a_up, a_down):
    """Rest to rest over `length` at speed <= v, accelerating <= a_up and braking <= a_down."""
    if length >= 0.5 * v * v * (1 / a_up + 1 / a_down):
        return length / v + 0.5 * v / a_up + 0.5 * v / a_down
    peak = np.sqrt(2 * length * a_up * a_down / (a_up + a_down))
    return peak / a_up + peak / a_down


@pytest.mark.parametrize("solver", ["totg", "bobrow"])
@pytest.mark.parametrize("length", [1.3, 0.3])  # 1.3: the speed limit is reached; 0.3: not
def test_trapezoid_closed_form(solver, length):
    sol = get_solver(solver).solve(_line(length, 0.9, 2.3), grid=GRID, warmup=False)
    assert sol.status == "optimal", sol.message
    T = trapezoid_time(length, 0.9, 2.3)
    assert sol.claimed_cost == pytest.approx(T, rel=1e-6)
    # the samples lie on the exact profile: s' = min(sqrt(2 A s), V, sqrt(2 A (1 - s)))
    V, A = 0.9 / length, 2.3 / length
    exact = np.minimum.reduce([np.sqrt(2 * A * sol.s), np.full_like(sol.s, V),
                               np.sqrt(2 * A * (1 - sol.s))])
    assert np.allclose(sol.sd, exact, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("solver", ["totg", "bobrow"])
@pytest.mark.parametrize("length", [1.3, 0.3])
def test_asymmetric_limits_closed_form(solver, length):
    """Accelerating at up to 2.3, braking at up to 0.7 rad/s^2 (and the mirror: a joint moving
    the other way brakes with its upper limit)."""
    for dq, up, down in ((length, 2.3, 0.7), (-length, 0.7, 2.3)):
        pr = Problem.make(Kinematic(1), straight("line", [dq]), vmax=0.9, vmin=-0.9, amax=2.3,
                          amin=-0.7)
        sol = get_solver(solver).solve(pr, grid=GRID, warmup=False)
        assert sol.status == "optimal", sol.message
        assert sol.claimed_cost == pytest.approx(_asymmetric_time(length, 0.9, up, down), rel=1e-6)


class _TangentPath(GeometricPath):
    """Two joints whose acceleration-limit curve is x_acc(s) = X0 + beta (s - s0)^2 in closed form.

    Joint 1 moves straight (q1' = 1, q1'' = 0, |q1''(t)| <= 1: s'' <= 1).  Joint 2 has q2' = w(s)
    > 0 with w' < 0, solving w' = -(a2 + w) / x_acc(s), so that its lower s'' bound
    (-a2 - q2'' x) / q2' reaches joint 1's upper bound 1 exactly at x = x_acc(s):
    w(s) = K exp(-F(s)) - a2 with F = integral of 1 / x_acc.  On the ALC s'' = 1, so the forward
    curve is tangent to it where x_acc' = 2: s_t = s0 + 1 / beta -- a tangent switching point.
    K keeps 0 < w <= a2 on [0, 1], so joint 2 never holds s'' below 1 under the ALC: the forward
    curve from rest (x = 2 s) meets the ALC before s_t, and the braking curve from the end lies
    above it at s_t, so the optimal profile passes through (s_t, x_acc(s_t)).  q2 itself (not
    needed by any limit) is integrated numerically."""

    space = "joint"
    X0, BETA, S0, A2, K = 0.5, 60.0, 0.5, 1.0, 1.45
    name = "tangent"

    def _w(self, s):
        r = np.sqrt(self.X0 * self.BETA)
        F = np.arctan(np.sqrt(self.BETA / self.X0) * (s - self.S0)) / r
        x_acc = self.X0 + self.BETA * (s - self.S0) ** 2
        w = self.K * np.exp(-F) - self.A2
        return w, -(self.A2 + w) / x_acc

    def evaluate(self, s):
        s = np.asarray(s, float)
        w, dw = self._w(s)
        fine = np.linspace(0, 1, 20001)
        wf = self._w(fine)[0]
        q2 = np.interp(s, fine, np.concatenate([[0], np.cumsum(0.5 * (wf[1:] + wf[:-1]) * np.diff(fine))]))
        return (np.stack([s, q2], 1), np.stack([np.ones_like(s), w], 1),
                np.stack([np.zeros_like(s), dw], 1))


@pytest.mark.parametrize("solver", ["totg", "bobrow"])
def test_tangent_switching_point_where_the_closed_form_puts_it(solver):
    path = _TangentPath()
    pr = Problem.make(Kinematic(2), path, vmax=[1e3, 1e3], amax=[1.0, path.A2])
    s_t = path.S0 + 1 / path.BETA
    grid = 200
    sol = get_solver(solver).solve(pr, grid=grid, warmup=False)
    assert sol.status == "optimal", sol.message
    tangents = [s for kind, s in sol.info["switching_points"] if kind in ("tangent", "acceleration")]
    assert tangents, sol.info["switching_points"]
    assert min(abs(s - s_t) for s in tangents) <= 1.0 / grid
    # the profile touches the ALC there: s'^2 = x_acc(s_t) within a grid step's change of it
    x = np.interp(s_t, sol.s, sol.sd**2)
    assert x == pytest.approx(path.X0 + path.BETA * (s_t - path.S0) ** 2, rel=0.02)


def test_totg_and_bobrow_agree_on_the_tangent_path():
    path = _TangentPath()
    pr = Problem.make(Kinematic(2), path, vmax=[1e3, 1e3], amax=[1.0, path.A2])
    t = [get_solver(n).solve(pr, grid=400, warmup=False).claimed_cost for n in ("totg", "bobrow")]
    assert t[0] == pytest.approx(t[1], rel=2e-3)


@pytest.mark.parametrize("fixture", ["line", "arch", "spring", "adept"])
def test_bobrow_within_five_hundredths_of_a_percent_of_the_reference(fixture):
    """At kappa = 1 on the DELTA fixtures, judged by the referee, against the shipped reference
    (the fine-grid SOCP, Richardson-extrapolated: bench.judge.optimum)."""
    pr = Problem.make(Delta(), get_fixture(fixture))
    ref = get_reference(pr, fixture, 1600, 3200, cache_dir=None)["cost"]
    row, _ = solve_and_judge(pr, "bobrow", fixture, grid=1000)
    assert row["status"] == "optimal", row["message"]
    assert abs(row["cost"] - ref) / ref <= 5e-4, (row["cost"], ref, row["message"])


def test_bobrow_crosses_the_spring_fixtures_dynamic_singularities():
    """The spring's torque rows change the sign of their s'' coefficient inside the path (Pham's
    dynamic singularities): bobrow finds them and passes them at the row's own s''."""
    pr = Problem.make(Delta(), get_fixture("spring"))
    sol = get_solver("bobrow").solve(pr, grid=400, warmup=False)
    assert sol.status == "optimal", sol.message
    assert any(kind == "singular" for kind, _ in sol.info["switching_points"])


def test_totg_refuses_torque_limits():
    sol = get_solver("totg").solve(Problem.make(Delta(), get_fixture("line")), grid=50)
    assert sol.status == "unsupported" and "torque" in sol.message


def test_a_zero_acceleration_limit_is_refused_with_its_joint():
    with pytest.raises(ValueError, match="acceleration limits must be finite with lower < 0 < upper"):
        Problem.make(Kinematic(2), straight("z", [1.0, 0.5]), vmax=1.0, amax=[1.0, 0.0])


def test_totg_stops_a_motion_too_long_for_its_step_budget(monkeypatch):
    """A joint at the smallest admissible acceleration limit (1e-6 rad/s^2) makes a motion of
    about 2000 s, 2 million steps of 1e-3 s: totg says so instead of running on (its budget
    lowered here from 300 000 steps so that the test takes a second)."""
    monkeypatch.setattr(totg, "MAX_STEPS", 2000)
    pr = Problem.make(Kinematic(2), straight("slow", [1.0, 1.0]), vmax=1.0, amax=[1.0, 1e-6])
    sol = get_solver("totg").solve(pr, grid=50, warmup=False)
    assert sol.status == "failed" and "steps" in sol.message
    assert get_solver("bobrow").solve(pr, grid=50, warmup=False).claimed_cost == pytest.approx(
        trapezoid_time(1.0, 1.0, 1e-6), rel=1e-6)
