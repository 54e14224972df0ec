"""The boundary state of a jerk-limited motion, and what the limits forbid there.

A third-order problem with a boundary speed sd > 0 starts (or ends) in the state (s' = sd, s'' = 0):
the motion before it ran at that speed, and s'' cannot jump without an infinite jerk, so the state
is the one of B&M's double-S with v0 != 0 and a0 = 0.  At rest, (s', s'') = (0, 0) as before.

`solvers.feasibility` proves, for every solver, that *some* s'' keeps the limit rows at a moving
end; a third-order solver needs s'' = 0 itself to keep them, and the joint jerks
q''' s'^3 + q' s''' (s'' = 0) to fit their limits with one path jerk s''' for every joint.
`boundary_reason` says which limit forbids that state, in one line, or None.
"""

from __future__ import annotations

import numpy as np

from solvers.feasibility import SLACK, clashing_rows  # a state exactly on a limit is allowed
from solvers.problem import Problem


def boundary_reason(problem: Problem) -> str | None:
    for s_end, label, sd in ((0.0, "start", problem.sd_start), (1.0, "end", problem.sd_end)):
        if sd <= 0:
            continue
        dyn = problem.dynamics(np.array([s_end]))
        rows = problem.limit_rows(dyn)
        value = rows.b[0] * sd * sd + rows.c[0]  # every row at s'' = 0, centred
        bad = np.flatnonzero(np.abs(value) > rows.h * (1 + SLACK))
        if bad.size:
            i = int(bad[0])
            j = rows.joint[i]
            lo, hi = ((problem.tau_lo, problem.tau_hi) if rows.kind[i] == "torque"
                      else (problem.a_lo, problem.a_hi))
            mid = 0.5 * (lo[j] + hi[j])  # rows.c is the row's constant minus this
            return (f"at s = {s_end:g} the motion {label}s at sd_{label} = {sd:.6g} with s'' = 0 "
                    f"(a jerk-limited motion cannot jump in s''), and there joint "
                    f"{j + 1}'s {rows.kind[i]} is {value[i] + mid:.6g}, limits "
                    f"[{lo[j]:.6g}, {hi[j]:.6g}]")
        if problem.j_hi is not None:
            why = _jerk(problem, dyn.dq[0], dyn.dddq[0], sd, s_end, label)
            if why:
                return why
    return None


def _jerk(problem: Problem, dq, dddq, sd: float, s_end: float, label: str) -> str | None:
    """One path jerk u = s''' with j_lo <= q''' sd^3 + q' u <= j_hi for every joint?"""
    base = dddq * sd**3
    lo, hi = problem.j_lo, problem.j_hi
    scale = np.abs(base) + hi - lo
    free = np.abs(dq) <= 1e-12 * np.maximum(scale, 1e-300)
    stuck = np.flatnonzero(free & ((base > hi * (1 + SLACK)) | (base < lo * (1 + SLACK))))
    if stuck.size:
        j = int(stuck[0])
        return (f"at s = {s_end:g} with sd_{label} = {sd:.6g}, joint {j + 1}'s jerk is "
                f"{base[j]:.6g} rad/s^3 whatever the path jerk, limits [{lo[j]:.6g}, {hi[j]:.6g}]")
    clash = clashing_rows(dq, lo - base, hi - base, free)
    if clash is None:
        return None
    (i, lo_i), (m, hi_m) = clash
    return (f"at s = {s_end:g} with sd_{label} = {sd:.6g} and s'' = 0, no path jerk keeps joint "
            f"{i + 1}'s jerk (needs s''' >= {lo_i:.4g}) and joint {m + 1}'s (needs s''' <= "
            f"{hi_m:.4g}) within limits")
