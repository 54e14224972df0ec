"""Infeasibility that says why, before any solve: what the limits forbid at the path's two ends.

`infeasible_reason(problem)` returns one line naming the joint, the limit and the numbers, or None.
Every reason is a proof that no motion exists, never a guess, so a solver may trust it blindly:

- a boundary path speed s' above the velocity-limit curve at its end (some joint would move faster
  than its limit at t = 0 or at the end);
- a boundary at rest where gravity (any constant term of a limit row) is beyond a limit: "at rest"
  means the robot stands still at that pose before the start or after the end, and holding still
  needs the torque g(s) itself (s' = s'' = 0);
- a moving boundary (s' > 0) where no path acceleration s'' keeps every limit row at once
  (a joint's torque or acceleration out of reach at that speed, or two rows that pull apart).

What it does not prove -- a start speed that cannot be braked within the path, a gravity overload
inside the path that the robot may carry through with momentum -- is left to the solvers, which
answer `infeasible` with their own reason.
"""

from __future__ import annotations

import numpy as np

from solvers.problem import Problem, velocity_bound

SLACK = 1e-9  # relative: a boundary speed exactly on a limit is allowed, rounding included
UNITS = {"torque": "Nm", "acceleration": "rad/s^2"}


def _row_bounds(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of every limit row, in `Problem.limit_rows`' order (torques, then accelerations)."""
    lo, hi = [], []
    if problem.has_dynamics:
        lo.append(problem.tau_lo)
        hi.append(problem.tau_hi)
    if problem.a_hi is not None:
        lo.append(problem.a_lo)
        hi.append(problem.a_hi)
    return (np.concatenate(lo), np.concatenate(hi)) if lo else (np.zeros(0), np.zeros(0))


def _velocity(problem: Problem, dq: np.ndarray, sd: float, label: str, at: str) -> str | None:
    qd = dq * sd
    ratio = problem.velocity_ratio(qd[None])[0]
    j = int(np.argmax(ratio))
    if ratio[j] <= 1 + SLACK:
        return None
    lim = problem.v_hi[j] if qd[j] > 0 else problem.v_lo[j]
    curve = float(np.min(velocity_bound(dq, problem.v_lo, problem.v_hi)))
    return (f"sd_{label} = {sd:.6g} moves joint {j + 1} at {qd[j]:.6g} rad/s at s = {at}, limit "
            f"{lim:.6g} rad/s (the velocity limits allow s' <= {curve:.6g} there)")


def _rows(problem: Problem, a, b, c, sd: float, label: str, at: str) -> str | None:
    """Is there one s'' with lo <= a s'' + b s'^2 + c <= hi for every row?  (c: the raw constant,
    gravity for a torque row.)"""
    lo, hi = _row_bounds(problem)
    if not len(lo):
        return None
    rows = problem_rows_kind(problem)
    x = sd * sd
    const = b * x + c  # the row's value at s'' = 0
    tol = SLACK * np.maximum(hi - lo, 1.0)
    if sd == 0.0:  # at rest: holding still is s'' = 0
        bad = np.flatnonzero((const > hi + tol) | (const < lo - tol))
        if bad.size:
            i = int(bad[0])
            kind, j = rows[i]
            lim = hi[i] if const[i] > hi[i] else lo[i]
            return (f"joint {j + 1} needs {const[i]:.4g} {UNITS[kind]} at s = {at} to hold still, "
                    f"limit {lim:.4g} ({kind}; the motion {label}s at rest there)")
        return None
    free = np.abs(a) <= 1e-12 * np.maximum(np.abs(b) * x + np.abs(c), 1.0)
    bad = np.flatnonzero(free & ((const > hi + tol) | (const < lo - tol)))
    if bad.size:
        i = int(bad[0])
        kind, j = rows[i]
        return (f"at s = {at} with sd_{label} = {sd:.6g}, joint {j + 1}'s {kind} is "
                f"{const[i]:.4g} {UNITS[kind]} whatever the path acceleration, limits "
                f"[{lo[i]:.4g}, {hi[i]:.4g}]")
    with np.errstate(divide="ignore", invalid="ignore"):
        u1, u2 = (lo - const) / a, (hi - const) / a
    u_lo = np.where(free, -np.inf, np.minimum(u1, u2))
    u_hi = np.where(free, np.inf, np.maximum(u1, u2))
    i, k = int(np.argmax(u_lo)), int(np.argmin(u_hi))
    if u_lo[i] <= u_hi[k] + SLACK * max(1.0, abs(u_hi[k])):
        return None
    (ki, ji), (kk, jk) = rows[i], rows[k]
    return (f"at s = {at} with sd_{label} = {sd:.6g}, no path acceleration keeps joint {ji + 1}'s "
            f"{ki} (needs s'' >= {u_lo[i]:.4g}) and joint {jk + 1}'s {kk} (needs s'' <= "
            f"{u_hi[k]:.4g}) within limits")


def problem_rows_kind(problem: Problem) -> list[tuple[str, int]]:
    """(kind, joint) of every limit row, in `Problem.limit_rows`' order."""
    n = problem.robot.n_joints
    kinds = (["torque"] if problem.has_dynamics else []) + \
        (["acceleration"] if problem.a_hi is not None else [])
    return [(k, j) for k in kinds for j in range(n)]


def infeasible_reason(problem: Problem) -> str | None:
    """One line saying why no motion can exist, from the two ends of the path alone; None when
    nothing there forbids one."""
    dyn = problem.dynamics(np.array([0.0, 1.0]))
    for k, label, at, sd in ((0, "start", "0", problem.sd_start), (1, "end", "1", problem.sd_end)):
        why = _velocity(problem, dyn.dq[k], sd, label, at)
        if why:
            return why
        zeros = np.zeros(problem.robot.n_joints)
        parts_a, parts_b, parts_c = [], [], []
        if problem.has_dynamics:
            parts_a.append(dyn.m[k])
            parts_b.append(dyn.c[k])
            parts_c.append(dyn.g[k])
        if problem.a_hi is not None:
            parts_a.append(dyn.dq[k])
            parts_b.append(dyn.ddq[k])
            parts_c.append(zeros)
        if parts_a:
            why = _rows(problem, np.concatenate(parts_a), np.concatenate(parts_b),
                        np.concatenate(parts_c), sd, label, at)
            if why:
                return why
    return None
