"""idp's inner contracts, each against a fact from outside the code under test or a contract its
docs state (found missing by a mutation audit: each test here fails on a mutant that the other idp
tests let through, checked by hand).

- A coarse pass checks its transitions at the final grid's nodes inside each coarse segment: the
  referee's own reconstruction of a coarse pass's profile, at those nodes, keeps every limit.
- subgrid keeps both ends of the path on every grid, whatever it is asked to keep.
- A start speed that cannot be braked within the path (a closed form) is answered infeasible.
- With tol = 0 every coarse grid whose cost keeps changing gets its PER_GRID passes
  (docs/solvers.md).
- When every final-grid sweep finds nothing (forced), the answer is infeasible, not a coarse
  profile.
- (in test_idp_oracles) the claimed cost is the referee's with and without the refinement."""

import numpy as np
import pytest

import solvers.dp.idp as idp
from bench.judge.referee import reconstruct
from paths import get_fixture
from paths.random_paths import random_path
from robots import Kinematic
from solvers import get_solver
from solvers.problem import Problem
from tests.test_constraints import L, straight

# idp lets a speed exceed its cap by 1e-12 (relative, squared) and the referee recomputes the
# joint velocities and limit rows from the path: measured worst 2.2e-11 over the four fixtures; a
# mutant that drops the between-node rows breaks them by 3e-2 (spring) to 0.44 (adept), one that
# doubles the squared speed cap breaks the velocity limit by 3e-3 to 2e-2
NODE_TOL = 1e-8


@pytest.fixture
def passes(monkeypatch):
    """Every pass's grid and profile, recorded around dp_core's sweep (which it leaves alone)."""
    seen, sweep = [], idp.bellman

    def record(problem, d, *args, **kwargs):
        cost, sd = sweep(problem, d, *args, **kwargs)
        seen.append((d.s.copy(), None if sd is None else sd.copy()))
        return cost, sd

    monkeypatch.setattr(idp, "bellman", record)
    return seen


def at_fine_nodes(pr: Problem, fine: np.ndarray, s: np.ndarray, sd: np.ndarray):
    """The worst limit-row and velocity ratios of the profile (s, sd) at the nodes `fine` (a
    superset of s), as the referee reconstructs them: s'^2 linear in s on a segment is the same
    motion on the finer nodes, and the referee samples every segment's two ends."""
    sdf = np.sqrt(np.interp(fine, s, sd**2))
    smp = reconstruct(pr, fine, sdf, 1)  # per segment: start, one Gauss point, end
    ends = np.ones(len(smp.s), bool)
    ends[1::3] = False
    rows = float(np.max(np.abs(smp.x + smp.c)[ends] / smp.h))
    return rows, float(np.max(pr.velocity_ratio(smp.qd[ends])))


@pytest.mark.parametrize("fixture", ["spring", "adept"])
def test_a_coarse_pass_keeps_every_limit_at_the_final_grids_nodes(robot, passes, fixture):
    """spring and adept at kappa = 1: the torque binds inside the coarse segments on both and the
    velocity limit on spring, so a coarse pass that left a joint's rows or the speed cap unchecked
    between its nodes would cross them there."""
    pr = Problem.make(robot, get_fixture(fixture))
    sol = get_solver("idp").solve(pr, grid=200, refine=0, warmup=False)
    assert sol.status == "optimal", sol.message
    coarse = [(s, sd) for s, sd in passes if sd is not None and len(s) < len(sol.s)]
    assert len({len(s) for s, _ in coarse}) == 3, [len(s) for s, _ in coarse]  # 25, 50, 100
    for s, sd in coarse:
        assert np.all(np.isin(s, sol.s))
        rows, vel = at_fine_nodes(pr, sol.s, s, sd)
        assert rows <= 1 + NODE_TOL and vel <= 1 + NODE_TOL, (len(s) - 1, rows, vel)


def test_a_start_too_fast_to_brake_within_the_path_is_infeasible():
    """q = 4 s, braking at most 0.1 rad/s^2: from s' = 0.5 (2 rad/s) the joint needs
    2^2 / (2 0.1) = 20 rad to stop and the path has 4, so no motion exists; the pre-check does not
    prove this (it looks at single points), idp's band has no profile and must say so."""
    pr = Problem.make(Kinematic(1), straight(1.0), vmax=2.0, amax=5.0, amin=-0.1, sd_start=0.5)
    assert (2.0**2 / (2 * 0.1)) > L
    sol = get_solver("idp").solve(pr, grid=100, warmup=False)
    assert sol.status == "infeasible" and sol.sd is None and sol.message, sol.message


@pytest.mark.parametrize("n", [1, 2, 3, 50])
def test_a_subgrid_keeps_both_ends_whatever_it_is_asked_to_keep(problems, n):
    """A grid of the path runs from s = 0 to s = 1: its ends stay nodes even when a kept node lies
    next to one or there is no room for it (n = 1); the kept nodes are all in when there is room."""
    dyn = problems["line"].grid_dynamics(400)
    for keep in (np.array([1]), np.array([399]), np.array([137, 263])):
        idx = idp.subgrid(dyn, n, keep)
        assert idx[0] == 0 and idx[-1] == 400 and np.all(np.diff(idx) > 0), (n, keep, idx)
        if n > len(keep):
            assert set(keep) <= set(idx), (n, keep, idx)


@pytest.mark.parametrize("i", range(3))
def test_every_coarse_grid_gets_its_passes_when_none_settles(robot, i):
    """docs/solvers.md: at most PER_GRID passes on each coarse grid, fewer once a pass changes the
    cost by less than tol.  With tol = 0 only an exact repeat of the cost settles a grid, so every
    coarse grid whose costs kept changing ran exactly PER_GRID passes (one pass fewer, e.g. a pass
    count that starts at 1, would lose a third of the coarse work without a word)."""
    pr = Problem.make(robot, random_path(11, i, robot))
    sol = get_solver("idp").solve(pr, grid=200, nv=5, tol=0.0, refine=0, warmup=False)
    assert sol.status == "optimal", sol.message
    costs: dict[int, list] = {}
    for h in sol.info["history"]:
        if np.isfinite(h["cost"]):
            costs.setdefault(h["grid"], []).append(h["cost"])
    coarse = {n: c for n, c in costs.items() if n < 200}
    assert sorted(coarse) == [25, 50, 100], sorted(costs)
    for n, c in coarse.items():
        repeated = len(c) >= 2 and c[-1] == c[-2]
        assert len(c) == idp.PER_GRID or (len(c) < idp.PER_GRID and repeated), (n, c)


@pytest.mark.parametrize("refine", [0, 4])
def test_no_coarse_profile_is_answered_when_every_final_grid_sweep_fails(robot, monkeypatch,
                                                                         refine):
    """Only a final-grid sweep checks a profile at the interior points, so when each of them finds
    nothing (forced here: the sweep on the final grid returns no profile) idp has no checked answer
    and must say infeasible -- after widening its band and starting over, as its loop does --
    rather than hand back a coarse pass's profile on the final grid's nodes."""
    sweep, N = idp.bellman, 100

    def final_fails(problem, d, *args, **kwargs):
        cost, sd = sweep(problem, d, *args, **kwargs)
        return (np.inf, None) if len(d.s) == N + 1 else (cost, sd)

    monkeypatch.setattr(idp, "bellman", final_fails)
    pr = Problem.make(robot, get_fixture("arch"))
    sol = get_solver("idp").solve(pr, grid=N, refine=refine, warmup=False)
    assert sol.status == "infeasible" and sol.sd is None and sol.message, (sol.status, sol.message)
    grids = [h["grid"] for h in sol.info["history"]]
    assert grids.count(N) >= 3 and grids[0] < N, grids  # narrow, widened, then the whole band


def test_a_command_line_schedule_is_read_and_a_zero_refine_tol_taken():
    """`--param grid_schedule=16,4,1` arrives as a string; refine_tol = 0 (refine while anything
    improves) is a valid choice, not a refusal."""
    full = get_solver("idp").check_params({"grid_schedule": "16,4,1", "refine_tol": 0.0})
    assert full["grid_schedule"] == (16, 4, 1) and full["refine_tol"] == 0.0
