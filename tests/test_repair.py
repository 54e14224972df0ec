"""The referee's repair (the largest uniform speed scale lam <= 1 that makes a profile legal), held
to facts found without its closed form: a one-joint bang-bang profile whose lam is known by hand,
and on every fixture a bisection that uses only the referee's sampled limit ratios.  Each case
makes the braking side bind as well as the accelerating one, so a sign slip in either branch of
the closed form shows (a repaired profile 1-3 % over its torque limit was once accepted)."""

import numpy as np
import pytest

from bench.judge.referee import judge, reconstruct, repair_scale
from bench.judge.row import solve_and_judge
from paths import get_fixture
from paths.csv_path import SplinePath
from robots.base import PathDynamics, Robot
from solvers.problem import Problem

L = 4.0  # rad: the lift's joint moves from 0 to L along q = L s


class Lift(Robot):
    """One joint lifting a load: tau = M q'' + G with q = L s (gravity G makes the limits' centre
    move, so the upper and lower branches of the repair give different scales)."""

    name, n_joints, space = "lift", 1, "joint"
    M, G = 2.0, 3.0
    default_tau_max, default_vmax = 10.0, 1e3  # the speed cap never binds here

    def inverse_kinematics(self, p):
        return np.asarray(p, float)

    def path_dynamics(self, p, dp, ddp, s=None):
        q, dq, ddq = (np.asarray(x, float) for x in (p, dp, ddp))
        return PathDynamics(s=np.asarray(s, float), q=q, dq=dq, ddq=ddq, m=self.M * dq,
                            c=self.M * ddq, g=np.full_like(q, self.G))


def straight() -> SplinePath:
    return SplinePath("straight", np.linspace(0, L, 5)[:, None], space="joint")


def bang_bang(up: float, k: int, n: int = 200) -> tuple[np.ndarray, np.ndarray, float]:
    """s' with constant s'' = up until node k and -down after it, down = up s_k / (1 - s_k) so it
    stops at s = 1 (s'^2 linear per segment: the referee's reconstruction is exact).
    Returns (s, s', down)."""
    s = np.linspace(0, 1, n + 1)
    sw = s[k]
    down = up * sw / (1 - sw)
    sd2 = np.where(s <= sw, 2 * up * s, 2 * up * sw - 2 * down * (s - sw))
    sd = np.sqrt(np.maximum(sd2, 0.0))
    sd[-1] = 0.0  # exactly at rest (the formula leaves a rounding residue)
    return s, sd, down


@pytest.mark.parametrize("lo, hi, up, k", [
    (-4.0, 10.0, 20.0, 40),   # the accelerating limit binds: lam^2 = (hi - G) / (M L up)
    (-4.0, 10.0, 5.0, 160),   # the braking limit binds: lam^2 = (G - lo) / (M L down)
    (-10.0, 4.0, 1.0, 100),   # gravity takes most of the upper limit: accelerating binds
    (-10.0, 4.0, 1.0, 190),   # braking 19x harder binds against the far lower limit
], ids=["accel-binds", "brake-binds", "gravity-up", "gravity-down"])
def test_repair_of_a_bang_bang_lift_is_the_hand_computed_scale(lo, hi, up, k):
    pr = Problem.make(Lift(), straight(), tau_max=hi, tau_min=lo)
    s, sd, down = bang_bang(up, k)
    M, G = Lift.M, Lift.G
    # tau = M L s'' + G; scaled by lam, s'' -> lam^2 s''
    lam_up = np.sqrt((hi - G) / (M * L * up))
    lam_down = np.sqrt((G - lo) / (M * L * down))
    exact = min(1.0, lam_up, lam_down)
    assert exact < 1, "the case must need a repair"
    v = judge(pr, s, sd)
    assert not v.feasible
    assert v.repair_scale == pytest.approx(exact, rel=1e-12)
    fixed = judge(pr, s, v.repair_scale * sd)
    assert fixed.feasible and fixed.max_torque_ratio == pytest.approx(1.0, abs=1e-9)


def test_repair_with_asymmetric_acceleration_limits_by_hand():
    """No gravity, but a in [-1, 3]: the rows' centre is +1, so each branch has its own offset."""
    pr = Problem.make(Lift(), straight(), tau_max=1e6, amax=3.0, amin=-1.0)
    for up, k in ((5.0, 20), (0.5, 180)):
        s, sd, down = bang_bang(up, k)
        exact = min(np.sqrt(3.0 / (L * up)), np.sqrt(1.0 / (L * down)))
        v = judge(pr, s, sd)
        assert v.repair_scale == pytest.approx(exact, rel=1e-12), (up, down)
        assert judge(pr, s, exact * sd).max_accel_ratio == pytest.approx(1.0, abs=1e-9)


# --- every fixture: both torque sides bind, acceleration rows too --------------------------------
def worst(pr: Problem, s, sd) -> float:
    """The referee's worst limit ratio over every row and the joint velocities, from its samples."""
    smp = reconstruct(pr, s, sd)
    rows = np.abs(smp.x + smp.c) / smp.h
    return float(max(np.max(rows, initial=0.0), np.max(pr.velocity_ratio(smp.qd))))


def bisect_scale(pr: Problem, s, sd, iters: int = 80) -> float:
    """The largest lam with worst(lam sd) <= 1, by bisection on the sampled ratios alone."""
    lo, hi = 0.0, 1.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if worst(pr, s, mid * sd) <= 1.0 else (lo, mid)
    return lo


def binding_side(pr: Problem, s, sd, kind: str) -> set[str]:
    """Which sides ('upper', 'lower') of the rows of `kind` are within 1e-6 of their limit."""
    smp = reconstruct(pr, s, sd)
    sel = [i for i, k in enumerate(smp.kind) if k == kind]
    u = (smp.x[:, sel] + smp.c[:, sel]) / smp.h[sel]
    out = set()
    if np.any(u >= 1 - 1e-6):
        out.add("upper")
    if np.any(u <= -1 + 1e-6):
        out.add("lower")
    return out


FIXTURES = ["line", "arch", "spring", "adept"]


@pytest.fixture(scope="module")
def optimal_profiles(robot):
    """copp-ra's time-optimal profile per fixture at N = 100 with a loose speed cap (torques bind)."""
    out = {}
    for name in FIXTURES:
        pr = Problem.make(robot, get_fixture(name), vmax=1e3)
        row, sol = solve_and_judge(pr, "copp-ra", name, grid=100, warmup=False)
        assert row["status"] == "optimal", row
        out[name] = (pr, sol.s, sol.sd)
    return out


@pytest.mark.parametrize("name", FIXTURES)
@pytest.mark.parametrize("variant", ["scaled", "reversed"])
def test_repair_is_exact_on_every_fixture(optimal_profiles, name, variant):
    """A profile 25 % too fast (or the optimum run backwards, which brakes where it accelerated):
    the repaired worst ratio is 1 to 1e-9, 0.1 % more speed breaks a limit, and lam equals the
    bisection's whichever side binds."""
    pr, s, sd = optimal_profiles[name]
    sd = 1.25 * (sd if variant == "scaled" else sd[::-1])  # uniform grid: reversal keeps the nodes
    v = judge(pr, s, sd)
    assert not v.feasible
    lam = v.repair_scale
    assert 0 < lam < 1
    assert worst(pr, s, lam * sd) == pytest.approx(1.0, abs=1e-9)
    assert worst(pr, s, 1.001 * lam * sd) > 1.0 + 1e-4
    assert lam == pytest.approx(bisect_scale(pr, s, sd), rel=1e-9)
    assert judge(pr, s, lam * sd).feasible
    assert v.repaired_cost == pytest.approx(judge(pr, s, lam * sd).cost, rel=1e-12)


def test_both_torque_sides_bind_across_the_fixtures(optimal_profiles):
    """The cases above are only a check of both branches if both sides bind somewhere."""
    sides = set()
    for pr, s, sd in optimal_profiles.values():
        for prof in (sd, sd[::-1]):
            lam = repair_scale(pr, reconstruct(pr, s, 1.25 * prof))
            sides |= binding_side(pr, s, lam * 1.25 * prof, "torque")
    assert sides == {"upper", "lower"}


@pytest.mark.parametrize("name", FIXTURES)
def test_repair_with_acceleration_rows_on_every_fixture(optimal_profiles, robot, name):
    """The same profile judged under joint acceleration limits at 60 % of its own peak: the
    acceleration rows bind (on one side or both) and the repair is still exact."""
    pr0, s, sd = optimal_profiles[name]
    smp = reconstruct(pr0, s, sd)
    d = pr0.dynamics(smp.s)
    qdd = d.dq * smp.sdd[:, None] + d.ddq * (smp.sd**2)[:, None]
    amax = 0.6 * np.abs(qdd).max(axis=0)
    pr = Problem.make(robot, get_fixture(name), vmax=1e3, amax=amax, amin=-0.8 * amax)
    v = judge(pr, s, sd)
    lam = v.repair_scale
    assert not v.feasible and 0 < lam < 1
    assert binding_side(pr, s, lam * sd, "acceleration")  # the new rows are what binds
    assert worst(pr, s, lam * sd) == pytest.approx(1.0, abs=1e-9)
    assert worst(pr, s, 1.001 * lam * sd) > 1.0 + 1e-4
    assert lam == pytest.approx(bisect_scale(pr, s, sd), rel=1e-9)
    assert judge(pr, s, lam * sd).max_accel_ratio <= 1 + 1e-9


# --- the edges of the closed form: rows that do not move, small rows, no rows, slow profiles -----
def cruise(up: float, down: float, v2: float, n: int = 400):
    """Accelerate at `up`, cruise at s'^2 = v2 (s'' = 0: every torque row's lam-part is exactly 0
    there), brake at `down`; the switches sit on nodes."""
    s = np.linspace(0, 1, n + 1)
    sd2 = np.minimum(np.minimum(2 * up * s, v2), 2 * down * (1 - s))
    sd = np.sqrt(np.maximum(sd2, 0.0))
    sd[-1] = 0.0
    return s, sd


def test_repair_through_a_cruise_where_the_rows_do_not_move():
    pr = Problem.make(Lift(), straight(), tau_max=10.0, tau_min=-10.0)
    up, down = 2.0, 10.0  # v2 = 0.5: both ramps end exactly on a node (s = 0.125 and 0.975)
    s, sd = cruise(up, down, 0.5)
    exact = min(np.sqrt((10 - Lift.G) / (Lift.M * L * up)), np.sqrt((10 + Lift.G) / (Lift.M * L * down)))
    v = judge(pr, s, sd)
    assert v.repair_scale == pytest.approx(exact, rel=1e-9)


def test_repair_where_the_binding_row_moves_by_less_than_one():
    """tau in [-4, 3.2] with G = 3: only 0.2 of headroom upwards, and x = M L s'' = 0.8 < 1."""
    pr = Problem.make(Lift(), straight(), tau_max=3.2, tau_min=-4.0)
    s, sd, down = bang_bang(0.1, 100)
    v = judge(pr, s, sd)
    assert v.repair_scale == pytest.approx(np.sqrt(0.2 / (Lift.M * L * 0.1)), rel=1e-12)


def test_gravity_just_beyond_a_limit_cannot_be_repaired():
    """G = 3 against an upper limit of 2.5 (20 % over, not 2x): no speed scale helps."""
    pr = Problem.make(Lift(), straight(), tau_max=2.5, tau_min=-10.0)
    s, sd, _ = bang_bang(0.1, 100)
    v = judge(pr, s, sd)
    assert not v.feasible and v.repair_scale == 0.0 and v.verified_cost == float("inf")


def test_a_problem_without_rows_is_repaired_by_its_velocity_limit():
    from robots import Kinematic

    pr = Problem.make(Kinematic(1), straight(), vmax=2.0)
    s, sd = cruise(5.0, 5.0, 1.0)  # 4 rad/s at s' = 1: twice the cap
    v = judge(pr, s, sd)
    assert v.repair_scale == pytest.approx(0.5, rel=1e-12)


def test_a_slow_profile_that_misses_its_deadline_is_not_sped_up():
    """The repair only slows a profile down (lam <= 1): too slow for tf is infeasible, unrepaired."""
    free = Problem.make(Lift(), straight(), tau_max=10.0, tau_min=-10.0)
    s, sd = cruise(0.5, 0.5, 0.2)
    T = judge(free, s, sd).travel_time
    pr = Problem.make(Lift(), straight(), tau_max=10.0, tau_min=-10.0, tf=0.5 * T)
    v = judge(pr, s, sd)
    assert not v.feasible and v.repair_scale <= 1.0
    assert v.repaired_time >= T * (1 - 1e-12)


def test_the_dense_profile_is_the_referees_reconstruction():
    from bench.judge.referee import dense_profile

    pr = Problem.make(Lift(), straight(), tau_max=10.0, tau_min=-4.0)
    s, sd, _ = bang_bang(2.0, 50)
    a, b = dense_profile(pr, s, sd, 6), reconstruct(pr, s, sd, 6)
    assert len(a.t) == len(s[:-1]) * 8  # 6 interior points and both ends per segment
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.t, b.t)


def test_the_samples_follow_constant_acceleration_in_time():
    """At every sample: s'^2 = s_k'^2 + 2 a_k (s - s_k) (energy, not the time law the referee
    integrates), ds/dt = s' between neighbouring samples, each segment's first sample at its start
    node and its last at the next node, exactly."""
    pr = Problem.make(Lift(), straight(), tau_max=10.0, tau_min=-4.0)
    rng = np.random.default_rng(5)
    s = np.concatenate([[0.0], np.sort(rng.uniform(0, 1, 30)), [1.0]])
    sd = rng.uniform(0.5, 2.0, len(s))
    sd[0] = sd[-1] = 0.0
    smp = reconstruct(pr, s, sd, 8)
    P = 10
    a = np.diff(sd**2) / (2 * np.diff(s))
    k = np.repeat(np.arange(len(s) - 1), P)
    np.testing.assert_allclose(smp.sd**2, sd[k] ** 2 + 2 * a[k] * (smp.s - s[k]), rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(smp.s[::P], s[:-1])
    np.testing.assert_array_equal(smp.s[P - 1::P], s[1:])
    np.testing.assert_array_equal(smp.sd[P - 1::P], sd[1:])
    t, x = smp.t.reshape(-1, P), smp.s.reshape(-1, P)
    v = smp.sd.reshape(-1, P)
    mid = 0.5 * (v[:, 1:] + v[:, :-1])  # constant acceleration: the mean speed is exact
    np.testing.assert_allclose(np.diff(x, axis=1), mid * np.diff(t, axis=1), rtol=1e-9, atol=1e-13)
    T = np.concatenate([[0.0], np.cumsum(2 * np.diff(s) / (sd[:-1] + sd[1:]))])
    np.testing.assert_allclose(smp.t[::P], T[:-1], rtol=1e-12)
