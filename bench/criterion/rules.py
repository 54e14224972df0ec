"""The joint selection rules the study compares.  Each picks one reference joint from the path
geometry alone, as the source paper's Criterion 1 (eq. 18) does:

- `criterion-1`: eq. 18, the lowest sum among the comparable joints (sum >= 1/3 of the largest);
- `criterion-1-strict`: eq. 18 read strictly, the lowest sum among all joints that move;
- `largest-sum`: the joint that moves most;
- `farthest-from-zero`: the joint whose min_s |q'_i(s)| is largest (never turns back);
- `share`: the joint with the largest share of its velocity levels at or below the velocity-limit
  curve, counted exactly on the grid: the levels the modified DP can use;
- `random`: a joint drawn from the path's own seeded generator.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from bench.judge.row import solve_and_judge
from solvers.dp.singh import abs_diff_sums, criterion_pick, level_share
from solvers.problem import Problem

# rules that pick one joint from the geometry; "random" is one seeded draw per path, and the
# summary adds "random (exact)", the expectation over a uniform pick among the usable joints
RULES = ["criterion-1", "criterion-1-strict", "largest-sum", "farthest-from-zero", "share", "random"]


RANKINGS = ("verified", "claimed")


EXACT_RANDOM = "random (exact)"  # best joint by the referee's cost, or by the DP's own


def rule_picks(problem: Problem, dyn, nv: int, rng: np.random.Generator,
               shares: dict[int, float] | None = None) -> dict[str, int]:
    """Every rule's reference joint (1-based) from the path geometry (and, for `share`, the
    velocity-limit curve the DP's levels are checked against):

    - criterion-1: eq. 18, the lowest sum among the comparable joints (sum >= 1/3 of the largest);
    - criterion-1-strict: eq. 18 read strictly, the lowest sum among all joints that move;
    - largest-sum: the joint that moves most;  farthest-from-zero: the largest min_s |q'_i|;
    - share: the joint with the largest share of its velocity levels at or below the
      velocity-limit curve, counted exactly on this grid (the levels the modified DP can use);
    - random: one draw from the path's own seeded generator.

    `shares`: `joint_shares` already counted (levels on [0, vmax] when not given)."""
    sums = abs_diff_sums(dyn.q)
    aq = np.abs(dyn.dq)
    shares = shares if shares is not None else joint_shares(problem, dyn, nv)
    return {"criterion-1": criterion_pick(sums) + 1,
            "criterion-1-strict": criterion_pick(sums, fraction=0.0) + 1,
            "largest-sum": int(np.argmax(sums)) + 1,
            "farthest-from-zero": int(np.argmax(aq.min(axis=0))) + 1,
            "share": max(shares, key=shares.get),
            "random": int(rng.integers(0, dyn.q.shape[1])) + 1}


def joint_shares(problem: Problem, dyn, nv: int, level_top=None) -> dict[int, float]:
    """Each moving joint's (1-based) share of levels at or below the velocity-limit curve."""
    sums = abs_diff_sums(dyn.q)
    return {int(i) + 1: level_share(problem, dyn, int(i), nv, level_top=level_top)
            for i in np.flatnonzero(sums > 1e-9)}


def reachable_top(problem: Problem, grid: int) -> tuple[float, ...]:
    """Per joint, the largest |q'_i| s' on the time-optimal profile (copp-ra on this grid): no
    feasible profile moves the joint faster, so levels above it are never usable."""
    fastest = replace(problem, kappa=1.0, tf=None)
    row, sol = solve_and_judge(fastest, "copp-ra", problem.name, grid=grid, warmup=False)
    if not sol.has_profile:
        raise RuntimeError(f"{problem.name}: no time-optimal profile for the reachable top "
                           f"({row['status']})")
    dq = fastest.node_dynamics(sol.s).dq
    return tuple(float(v) for v in (np.abs(dq) * sol.sd[:, None]).max(axis=0))

