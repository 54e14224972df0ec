"""The referee: one independent judgement of every solver's answer.

A solution is only s'_k at nodes s_k.  The referee rebuilds the time law with constant path
acceleration on each segment (s'^2 linear in s), samples every segment at Gauss-Legendre points *in
time* (so the 1/s' singularity at rest never enters a quadrature) plus both ends, evaluates the
exact path dynamics there, and reports time, cost and the worst limit ratios.

An infeasible profile is repaired by the largest uniform speed scale lam <= 1 (s' -> lam s').
Under that scale tau = lam^2 (m s'' + c s'^2) + g and q_dot = lam q' s', so for every sample
the admissible lam^2 form an interval [0, lam_i^2] as long as gravity alone is within limits; lam is
their minimum, computed in closed form (the bisection of the issue, done exactly).

A third-order profile (a Solution with `sdd`) is read as bench.judge.third says: s'' linear in s
between moving nodes, constant path jerk on a segment at rest, and the joint jerk is judged as
well.  The same scale gives s'' -> lam^2 s'', s''' = s' ds''/ds -> lam^3 s''', so every term of the
joint jerk q''' s'^3 + 3 q'' s' s'' + q' s''' scales with lam^3: the jerk's own bound on lam is
the cube root of limit / jerk.

Boundary speeds.  A profile's end speeds must be the problem's sd_start and sd_end (to END_RTOL; a
solver that ignores them is not feasible, whatever its cost).  The first and last segments are
judged like any other (constant s'', time 2 ds / (s'_0 + s'_1)).  The uniform repair s' -> lam s'
scales the end speeds too, so it keeps only a boundary at rest: where the problem fixes a non-zero
boundary speed, a profile beyond a limit is reported not feasible and not repaired (repair_scale
0, no verified cost) -- a repaired profile would answer a different problem.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.judge import third
from solvers.problem import BREAK_EPS, JUDGE_POINTS, Problem, gauss_fractions

TOL = 1e-3  # a ratio up to 1 + TOL counts as within limits
# an end speed matches the problem's within END_ATOL + END_RTOL * (the profile's top speed): an
# error d in s'_0 changes the first segment's time by about d / (s'_0 + s'_1) of it, and an
# interior-point peer leaves s'^2 ~ 1e-16 at a rest end, so s' ~ 1e-8 (copp-socp)
END_ATOL, END_RTOL = 1e-9, 1e-6
BYTES_PER_NODE = 9e3  # judging's peak memory per grid node (8 points a segment), 3 joints, +25 %


@dataclass
class Verdict:
    travel_time: float
    cost: float  # J of the profile as given
    max_torque_ratio: float
    max_velocity_ratio: float
    feasible: bool
    repair_scale: float  # 1.0 when no repair was needed; 0.0 when no scale helps
    repaired_cost: float  # J after repair (== cost when feasible)
    repaired_time: float
    rest_to_rest: bool
    message: str = ""
    max_accel_ratio: float = float("nan")  # nan: the problem has no acceleration limits
    max_jerk_ratio: float = float("nan")  # nan: the problem has no jerk limits
    ends_match: bool = True  # the profile's end speeds are the problem's sd_start and sd_end

    @property
    def verified_cost(self) -> float:
        return self.cost if self.feasible else self.repaired_cost


@dataclass
class Samples:
    """The referee's dense reconstruction of a profile."""

    t: np.ndarray  # time at every sample (N_samples,)
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    tau: np.ndarray  # (N_samples, n); zeros for a robot without dynamics
    qd: np.ndarray  # joint velocities (N_samples, n)
    weights: np.ndarray  # quadrature weights in time (zero at segment ends)
    x: np.ndarray  # every limit row's a s'' + b s'^2: the part that scales with lam^2 (N_s, r)
    c: np.ndarray  # its constant part, centred: |x + c| <= h
    h: np.ndarray  # (r,)
    kind: tuple[str, ...]  # of each row
    jerk: np.ndarray | None = None  # joint jerks (N_s, n) of a third-order profile, jerk problems


def _segment_times(s, sd):
    ds = np.diff(s)
    den = sd[:-1] + sd[1:]
    with np.errstate(divide="ignore"):
        return np.where(den > 0, 2 * ds / den, np.inf)


def reconstruct(problem: Problem, s: np.ndarray, sd: np.ndarray, points: int = JUDGE_POINTS,
                sdd: np.ndarray | None = None) -> Samples:
    s, sd = np.asarray(s, float), np.asarray(sd, float)
    if sdd is not None:
        why = third.check_profile(s, sd, np.asarray(sdd, float))
        if why:
            raise ValueError(why)
        return Samples(**third.samples(problem, s, sd, sdd, points))
    dt = _segment_times(s, sd)
    if not np.all(np.isfinite(dt)):
        raise ValueError("profile stops inside the path (a segment with zero speed at both ends)")
    b = sd**2
    a = np.diff(b) / (2 * np.diff(s))  # constant path acceleration per segment
    xi, wi = gauss_fractions(points)
    tau_loc = np.concatenate([[0.0], xi, [1.0]])  # local time fractions: ends + interior
    w_loc = np.concatenate([[0.0], wi, [0.0]])
    T = dt[:, None] * tau_loc[None, :]  # (K, P) time into each segment
    sdk = sd[:-1, None] + a[:, None] * T
    sk = s[:-1, None] + sd[:-1, None] * T + 0.5 * a[:, None] * T**2
    sk[:, -1] = s[1:]  # pin segment ends exactly to the nodes
    sdk[:, -1] = sd[1:]
    t0 = np.concatenate([[0.0], np.cumsum(dt)[:-1]])
    flat_s = np.clip(sk.ravel(), s[0], s[-1])
    s_eval = sk.copy()
    if problem.path.breakpoints:  # evaluate each segment's ends from inside the segment
        s_eval[:, 0] += BREAK_EPS
        s_eval[:, -1] -= BREAK_EPS
    dyn = problem.dynamics(np.clip(s_eval.ravel(), s[0], s[-1]))
    rows = problem.limit_rows(dyn)
    sdd = np.repeat(a, len(tau_loc))
    sdf = np.maximum(sdk.ravel(), 0.0)
    return Samples(t=(t0[:, None] + T).ravel(), s=flat_s, sd=sdf, sdd=sdd,
                   tau=dyn.m * sdd[:, None] + dyn.c * (sdf**2)[:, None] + dyn.g,
                   qd=dyn.dq * sdf[:, None], weights=(dt[:, None] * w_loc[None]).ravel(),
                   x=rows.a * sdd[:, None] + rows.b * (sdf**2)[:, None], c=rows.c, h=rows.h,
                   kind=rows.kind)


def row_ratios(smp: Samples, kind: str) -> float:
    """The worst |row| / h over the rows of one kind (nan when there are none)."""
    sel = [i for i, k in enumerate(smp.kind) if k == kind]
    if not sel:
        return float("nan")
    return float(np.max(np.abs(smp.x[:, sel] + smp.c[:, sel]) / smp.h[sel]))


def _cost(problem: Problem, smp: Samples, travel_time: float) -> float:
    if problem.kappa == 1:
        return travel_time
    if not problem.has_dynamics:
        return float("nan")  # no energy term without torques (solvers call it unsupported)
    u2 = ((smp.tau / problem.tau_max) ** 2).sum(1)
    return problem.kappa * travel_time + (1 - problem.kappa) * float(smp.weights @ u2)


def repair_scale(problem: Problem, smp: Samples) -> float:
    """Largest lam in [0, 1] with the lam-scaled profile within limits (exact, per sample): every
    row is lam^2 x + c with |.| <= h, and every joint velocity scales with lam."""
    h, c, x = smp.h, smp.c, smp.x
    if np.any(np.abs(c) > h * (1 + 1e-12)):
        return 0.0  # gravity alone breaks a limit somewhere: no speed scale helps
    with np.errstate(divide="ignore", invalid="ignore"):
        lam2 = np.where(x > 0, (h - c) / x, np.where(x < 0, (h + c) / -x, np.inf))
        ratio = problem.velocity_ratio(smp.qd)
        lam_v = np.where(ratio > 0, 1.0 / ratio, np.inf)
    lam = min(1.0, float(np.sqrt(np.min(lam2, initial=np.inf))), float(np.min(lam_v)))
    if problem.j_hi is not None:  # every jerk term scales with lam^3
        if smp.jerk is None:
            return 0.0  # s'' jumps at every node: no scale bounds the jerk
        rj = third.jerk_ratio(problem, smp.jerk)
        with np.errstate(divide="ignore"):
            lam = min(lam, float(np.min(np.where(rj > 0, rj ** (-1.0 / 3.0), np.inf))))
    return max(lam, 0.0)


def _end_tolerance(problem: Problem, sd: np.ndarray) -> float:
    return END_ATOL + END_RTOL * max(float(np.max(sd)), problem.sd_start, problem.sd_end)


def _end_mismatch(problem: Problem, sd: np.ndarray, tol: float) -> str:
    """Why the profile's end speeds are not the problem's ('' when they are)."""
    out = []
    for verb, name, got, want in (("starts", "sd_start", sd[0], problem.sd_start),
                                  ("ends", "sd_end", sd[-1], problem.sd_end)):
        if abs(got - want) > tol:
            out.append(f"profile {verb} at s' = {got:.6g}, the problem fixes {name} = {want:.6g}")
    return "; ".join(out)



def judge(problem: Problem, s: np.ndarray, sd: np.ndarray, points: int = JUDGE_POINTS,
          sdd: np.ndarray | None = None) -> Verdict:
    """`sdd` (s'' at the nodes) makes it a third-order profile (bench.judge.third)."""
    s, sd = np.asarray(s, float), np.asarray(sd, float)
    if s.ndim != 1 or s.shape != sd.shape or len(s) < 2:
        raise ValueError("a profile needs matching 1-D arrays s and sd with at least 2 nodes")
    if np.any(np.diff(s) <= 0) or abs(s[0]) > 1e-12 or abs(s[-1] - 1) > 1e-12:
        raise ValueError("profile nodes must increase strictly from s = 0 to s = 1")
    if np.any(~np.isfinite(sd)) or np.any(sd < 0):
        raise ValueError("path speeds must be finite and non-negative")
    tol = _end_tolerance(problem, sd)
    rest = bool(sd[0] <= tol and sd[-1] <= tol)
    mismatch = _end_mismatch(problem, sd, tol)
    ends = not mismatch
    nan, inf = float("nan"), float("inf")
    try:
        smp = reconstruct(problem, s, sd, points, sdd)
    except ValueError as e:
        return Verdict(inf, inf, nan, nan, False, 0.0, inf, inf, rest, str(e), ends_match=ends)
    jr = _jerk_ratio(problem, smp)
    T = float(smp.t[-1])
    tr, ar = row_ratios(smp, "torque"), row_ratios(smp, "acceleration")
    vr = float(np.max(problem.velocity_ratio(smp.qd)))
    worst_row = float(np.max(np.abs(smp.x + smp.c) / smp.h, initial=0.0))
    within = worst_row <= 1 + TOL and vr <= 1 + TOL and not jr > 1 + TOL
    feasible = within and ends
    cost = _cost(problem, smp, T)
    msg = mismatch
    if problem.tf is not None and T > problem.tf * (1 + TOL):
        msg = (msg + "; " if msg else "") + f"misses the deadline: T = {T:.6g} s > tf = {problem.tf:g} s"
        feasible = False
    given = dict(max_accel_ratio=ar, max_jerk_ratio=jr, ends_match=ends)
    if not feasible and ends and not within and (problem.sd_start or problem.sd_end):
        # s' -> lam s' would move a boundary speed the problem fixes: no repair
        msg = (msg + "; " if msg else "") + (
            f"beyond a limit (worst ratio {max(worst_row, vr, jr if jr == jr else 0):.6g}); not "
            f"repaired: a speed scale would change the fixed boundary speeds (sd_start = "
            f"{problem.sd_start:.6g}, sd_end = {problem.sd_end:.6g})")
        return Verdict(T, cost, tr, vr, False, 0.0, inf, inf, rest, msg, **given)
    if feasible or not ends:
        return Verdict(T, cost, tr, vr, feasible, 1.0 if feasible else 0.0,
                       cost if feasible else inf, T if feasible else inf, rest, msg, **given)
    return _repaired(problem, s, sd, sdd, points=points, smp=smp,
                     v=Verdict(T, cost, tr, vr, False, 0.0, inf, inf, rest, msg, **given))


def _repaired(problem: Problem, s, sd, sdd, *, points: int, smp: Samples, v: Verdict) -> Verdict:
    """The verdict `v` of a profile beyond a limit, with the referee's repair: the largest uniform
    speed scale that brings it within every limit, and the cost of the profile so scaled."""
    lam = repair_scale(problem, smp)
    if lam <= 0:
        v.message = v.message or (
            "a second-order profile under jerk limits: s'' jumps at the nodes"
            if problem.j_hi is not None and sdd is None else
            "gravity alone exceeds a torque limit: no speed scale repairs it")
        return v
    fixed = reconstruct(problem, s, sd * lam, points, None if sdd is None else np.asarray(sdd) * lam**2)
    Tr = float(fixed.t[-1])
    v.repair_scale, v.repaired_cost, v.repaired_time = lam, _cost(problem, fixed, Tr), Tr
    v.message = v.message or f"repaired by speed scale {lam:.6f}"
    return v


def _jerk_ratio(problem: Problem, smp: Samples) -> float:
    """Worst joint jerk / its limit; nan without jerk limits, inf for a second-order profile
    (its s'' jumps at every node where the speed changes)."""
    if problem.j_hi is None:
        return float("nan")
    if smp.jerk is None:
        return float("inf")
    return float(np.max(third.jerk_ratio(problem, smp.jerk)))


def dense_profile(problem: Problem, s, sd, points: int = JUDGE_POINTS, sdd=None) -> Samples:
    """For plots: the referee's samples of a profile (torques against time)."""
    return reconstruct(problem, s, sd, points, sdd)
