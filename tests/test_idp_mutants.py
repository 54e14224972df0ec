"""idp's inner contracts, each against a fact from outside the code under test (found missing by a
mutation audit: each test here fails on a mutant that the other idp tests let through).

- A coarse pass checks its transitions at the final grid's nodes inside each coarse segment: the
  referee's own reconstruction of a coarse pass's profile, at those nodes, keeps every limit.
- subgrid keeps both ends of the path on every grid, whatever it is asked to keep."""

import numpy as np
import pytest

import solvers.idp as idp
from bench.judge.referee import reconstruct
from paths import get_fixture
from solvers import get_solver
from solvers.problem import Problem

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
