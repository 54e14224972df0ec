"""Singh & Leu 1987 dynamic programming over one reference joint's velocity (paper, Section 3).

The state at path point k is the velocity level j of the reference joint i*:
q_dot(j) = vmax_i* j / (Nv - 1) in the joint's direction of motion, so the path speed there is
s' = q_dot(j) / |q'_i*(s_k)|.  A transition takes the time of eq. (15),
dt = 2 |dq_i*| / (|q_dot_k| + |q_dot_k+1|), the other joints follow the path at the same s (eq. 16
in the limit of a fine grid: q_dot_m = q'_m s'), and the torques of eq. (9) are evaluated from the
exact path dynamics at both ends of the segment with its constant path acceleration.

Degeneracy: where q'_i* crosses zero (the reference joint turns back) eq. (15) divides by a chord
that no longer measures the motion, and the joint's velocity levels spread so far apart in s' that
only "stop here" stays admissible.  The adapters therefore floor |q'_i*| at TURN_FLOOR (10 %) of
its largest value along the path -- the levels near a turning point are those of a joint moving at
that floor rate -- and use dt = 2 ds / (s'_k + s'_k+1) on every segment that touches a floored node
or in which the joint turns.  `turn_floor=0` restores the unhandled algorithm for comparison.

Three adapters:
- `singh`: the original algorithm, only the reference joint's limits in the loop; the other joints
  are checked once at the end (Step 17) and a violation is reported in the status.
- `singh-modified`: the paper's method, i* by Criterion 1 (eq. 18) and all joints in the loop.
- `singh-all`: the modified algorithm with every usable joint as i*, keeping the best.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.dp.core import bellman, check_profile
from solvers.dp.interior import interior_rows
from solvers.problem import Problem, Solution, velocity_bound

# Near a turning point of the reference joint |q'_i*| -> 0 and its velocity levels stop resolving
# the path speed (spacing vmax / ((Nv - 1) |q'|) in s').  Below this fraction of its largest |q'|
# along the path, |q'_i*| is floored there, and the segment time uses the path-parameter form.
TURN_FLOOR = 0.1

# A non-stationary joint is "comparable" (usable as i*) when its sum of absolute angle differences
# is at least this fraction of the largest joint's sum; stationary joints (sum < 1e-9 rad) never are.
COMPARABLE_FRACTION = 1.0 / 3.0


def abs_diff_sums(q: np.ndarray) -> np.ndarray:
    """Eq. (18): sum over the path of |q_i(m+1) - q_i(m)|, per joint (radians)."""
    return np.abs(np.diff(q, axis=0)).sum(axis=0)


def criterion_pick(sums: np.ndarray, fraction: float = COMPARABLE_FRACTION) -> int:
    """Criterion 1: the lowest sum among the non-stationary joints whose sums are comparable."""
    usable = (sums > 1e-9) & (sums >= fraction * sums.max())
    return int(np.flatnonzero(usable)[np.argmin(sums[usable])])


SEGMENT_TIMES = ("eq15", "path")


def reference_levels(problem: Problem, dyn: PathDynamics, ref: int, nv: int,
                     turn_floor: float = TURN_FLOOR, level_top=None):
    """The path speeds (N+1, Nv) of reference joint `ref`'s velocity levels, q_dot uniform on
    [0, top] divided by |q'_ref| (floored near turning points); (levels, finite, floored).

    top is the joint's velocity limit, or level_top[ref] when given (a reachable top: the
    largest joint speed any feasible profile reaches, so no level is spent above it)."""
    dq_ref = dyn.dq[:, ref]
    gain = np.abs(dq_ref)
    floored = gain < turn_floor * gain.max()
    gain = np.where(floored, turn_floor * gain.max(), gain)
    # the levels span the joint's limit in the direction it moves (the larger one where it turns)
    top = problem.v_hi[ref] if dq_ref.min() >= 0 else (-problem.v_lo[ref] if dq_ref.max() <= 0
                                                       else problem.vmax[ref])
    if level_top is not None:
        if len(level_top) != problem.robot.n_joints or not all(v > 0 for v in level_top):
            raise ValueError(f"level_top needs {problem.robot.n_joints} positive joint speeds")
        top = min(top, float(level_top[ref]))
    qd_levels = np.linspace(0.0, top, nv)
    with np.errstate(divide="ignore", invalid="ignore"):  # gain 0 only with turn_floor = 0
        levels = qd_levels[None, :] / gain[:, None]  # s' at each node and level
    finite = np.isfinite(levels)
    return np.where(finite, levels, 0.0), finite, floored


def level_share(problem: Problem, dyn: PathDynamics, ref: int, nv: int,
                turn_floor: float = TURN_FLOOR, level_top=None) -> float:
    """The share of reference joint `ref`'s levels, over all nodes, that lie at or below the
    velocity-limit curve -- the levels the modified DP can use -- counted exactly."""
    levels, finite, _ = reference_levels(problem, dyn, ref, nv, turn_floor, level_top)
    usable = finite & (levels <= problem.speed_limit(dyn)[:, None] * (1 + 1e-12))
    return float(usable.mean())


def singh_inputs(problem: Problem, dyn: PathDynamics, ref: int, *, nv: int, all_joints: bool,
                 turn_floor: float = TURN_FLOOR, segment_time: str = "eq15", level_top=None):
    """The DP's grid for reference joint `ref`: (levels, valid, D, alpha, beta, n degenerate
    segments), the arguments of `core.bellman`.

    segment_time "eq15": the paper's joint-form time 2 |dq_ref| / (|q'_k| sd_k + |q'_k+1| sd_k+1)
    where the reference joint moves monotonically (the path form elsewhere); "path": the path
    form 2 ds / (sd_k + sd_k+1) everywhere, the time the referee judges."""
    if not 0 <= turn_floor < 1:
        raise ValueError(f"turn_floor must lie in [0, 1), got {turn_floor}")
    if segment_time not in SEGMENT_TIMES:
        raise ValueError(f"segment_time must be one of {', '.join(SEGMENT_TIMES)}, got {segment_time!r}")
    dq_ref = dyn.dq[:, ref]
    levels, finite, floored = reference_levels(problem, dyn, ref, nv, turn_floor, level_top)
    valid = finite | (np.arange(nv) == 0)[None, :]
    if all_joints:  # the paper's modification: every joint's velocity limit in the loop
        valid &= levels <= problem.speed_limit(dyn)[:, None] * (1 + 1e-12)
    elif problem.v_hi[ref] != -problem.v_lo[ref]:  # asymmetric: the levels span the larger side
        own = velocity_bound(dyn.dq[:, [ref]], problem.v_lo[[ref]], problem.v_hi[[ref]])[:, 0]
        valid &= levels <= own[:, None] * (1 + 1e-12)
    dqr = np.diff(dyn.q[:, ref])
    monotone = (np.sign(dq_ref[:-1]) == np.sign(dqr)) & (np.sign(dq_ref[1:]) == np.sign(dqr))
    monotone &= (np.abs(dqr) > 0) & ~floored[:-1] & ~floored[1:]
    reversals = int((~monotone).sum())  # segments where eq. (15) does not apply
    if segment_time == "path":
        monotone[:] = False
    D = np.where(monotone, np.abs(dqr), np.diff(dyn.s))  # eq. (15), or its path-parameter form
    alpha = np.where(monotone, np.abs(dq_ref[:-1]), 1.0)
    beta = np.where(monotone, np.abs(dq_ref[1:]), 1.0)
    return levels, valid, D, alpha, beta, reversals


def singh_dp(problem: Problem, dyn: PathDynamics, ref: int, *, nv: int, all_joints: bool,
             turn_floor: float = TURN_FLOOR, check: str = "interior", segment_time: str = "eq15",
             level_top=None, inside=None, stats: dict | None = None):
    """One DP run with reference joint `ref` (0-based): (cost, sd or None, n degenerate segments);
    the grid as `singh_inputs` builds it, `stats` as `core.bellman` fills it."""
    levels, valid, D, alpha, beta, reversals = singh_inputs(
        problem, dyn, ref, nv=nv, all_joints=all_joints, turn_floor=turn_floor,
        segment_time=segment_time, level_top=level_top)
    joints = np.arange(problem.robot.n_joints) if all_joints else np.array([ref])
    cost, sd = bellman(problem, dyn, levels=levels, valid=valid, loop_joints=joints, D=D,
                       alpha=alpha, beta=beta, check=check, inside=inside, stats=stats)
    return cost, sd, reversals


class _SinghBase(Solver):
    family = "dp"
    supports = Supports(mixed_cost=True, final_time=False, boundary_speeds=True)
    params = {"grid": 80, "nv": 80, "ref_joint": None, "turn_floor": TURN_FLOOR, "check": "interior",
              "segment_time": "eq15", "level_top": None}
    bytes_per_cell = 70

    def _report(self, problem, dyn, info):
        sums = abs_diff_sums(dyn.q)
        info["abs_diff_sums_deg"] = np.rad2deg(sums).round(4).tolist()
        info["criterion_joint"] = criterion_pick(sums) + 1
        return sums

    def _one_joint(self, problem, dyn, ref: int, all_joints: bool, info: dict, **dp):
        """The DP with reference joint `ref`: (cost, sd), sd None when no profile got through."""
        info["ref_joint"] = ref + 1
        cost, sd, info["reversal_segments"] = singh_dp(problem, dyn, ref, all_joints=all_joints,
                                                       stats=info, **dp)
        return cost, sd

    def _no_profile(self, info: dict) -> Solution:
        return Solution(self.name, "infeasible", message="no admissible path through the grid",
                        info=info)


class Singh(_SinghBase):
    name = "singh"
    description = "Singh & Leu 1987 DP, reference joint's limits only in the loop (Step 17 check)"
    params = {"grid": 80, "nv": 80, "ref_joint": 1, "turn_floor": TURN_FLOOR, "check": "interior",
              "segment_time": "eq15", "level_top": None}

    def _solve(self, problem, dyn, *, grid, nv, ref_joint, turn_floor, check, segment_time,
               level_top) -> Solution:
        n = problem.robot.n_joints
        if not 1 <= int(ref_joint) <= n:
            raise ValueError(f"ref_joint must be 1..{n}, got {ref_joint}")
        info = {}
        self._report(problem, dyn, info)
        cost, sd = self._one_joint(problem, dyn, int(ref_joint) - 1, False, info, nv=nv,
                                   turn_floor=turn_floor, check=check, segment_time=segment_time,
                                   level_top=level_top)
        if sd is None:
            return self._no_profile(info)
        rows, tr, vr = check_profile(problem, dyn, sd)  # Step 17: the other joints, at the end
        worst_t, worst_v = tr.max(axis=0, initial=0.0), vr.max(axis=0)
        broken = [f"joint {rows.joint[i] + 1} {rows.kind[i]} x{worst_t[i]:.3f} at segment "
                  f"{int(tr[:, i].argmax())}" for i in range(tr.shape[1]) if worst_t[i] > 1 + 1e-9]
        broken += [f"joint {i + 1} velocity x{worst_v[i]:.3f} at node {int(vr[:, i].argmax())}"
                   for i in range(n) if worst_v[i] > 1 + 1e-9]
        if broken:
            return Solution(self.name, "infeasible", s=dyn.s, sd=sd, claimed_cost=cost,
                            message="Step 17 check failed: " + "; ".join(broken), info=info)
        return Solution(self.name, "optimal", s=dyn.s, sd=sd, claimed_cost=cost, info=info)


class SinghModified(_SinghBase):
    name = "singh-modified"
    description = "Shareef & Traechtler 2014: Criterion 1 picks i*, all joints checked in the loop"

    def _solve(self, problem, dyn, *, grid, nv, ref_joint, turn_floor, check, segment_time,
               level_top) -> Solution:
        info = {}
        sums = self._report(problem, dyn, info)
        ref = (int(ref_joint) - 1) if ref_joint else criterion_pick(sums)
        cost, sd = self._one_joint(problem, dyn, ref, True, info, nv=nv, turn_floor=turn_floor,
                                   check=check, segment_time=segment_time, level_top=level_top)
        if sd is None:
            return self._no_profile(info)
        return Solution(self.name, "optimal", s=dyn.s, sd=sd, claimed_cost=cost, info=info)


class SinghAll(_SinghBase):
    name = "singh-all"
    description = "modified Singh DP with every usable joint as i*, best kept (paper's Tables 2-3)"
    params = {"grid": 80, "nv": 80, "turn_floor": TURN_FLOOR, "check": "interior",
              "segment_time": "eq15", "level_top": None}
    bytes_per_cell = 120  # every joint's tables in turn, plus their profiles

    def _solve(self, problem, dyn, *, grid, nv, turn_floor, check, segment_time, level_top) -> Solution:
        info = {}
        sums = self._report(problem, dyn, info)
        usable = np.flatnonzero(sums > 1e-9)
        per_joint, profiles, best = {}, {}, (np.inf, None, None)
        # every joint's DP checks every joint inside each segment: evaluate that once
        joints = np.arange(problem.robot.n_joints)
        inside = interior_rows(problem, dyn.s, joints, True) if check == "interior" else None
        for ref in usable:
            cost, sd, _ = singh_dp(problem, dyn, int(ref), nv=nv, all_joints=True,
                                   turn_floor=turn_floor, check=check, segment_time=segment_time,
                                   level_top=level_top, inside=inside)
            per_joint[int(ref) + 1] = cost
            profiles[int(ref) + 1] = sd
            if cost < best[0]:
                best = (cost, sd, int(ref) + 1)
        info["joint_costs"] = per_joint  # the DP's own (claimed) cost per reference joint
        info["joint_profiles"] = profiles  # for the referee's per-joint verdicts
        info["best_joint"] = best[2]
        info["ref_joint"] = best[2]
        if best[1] is None:
            return Solution(self.name, "infeasible", message="no joint gives an admissible path",
                            info=info)
        return Solution(self.name, "optimal", s=dyn.s, sd=best[1], claimed_cost=best[0], info=info)
