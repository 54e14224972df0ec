"""Infeasibility that says why, before any solve: what the limits forbid at single points of the path.

`infeasible_reason(problem)` returns one line naming the joint, the limit and the numbers, or None.
Every reason is a proof that no motion exists, never a guess, so a solver may trust it blindly:

- a boundary path speed s' above the velocity-limit curve at its end (some joint would move faster
  than its limit at t = 0 or at the end);
- a boundary at rest where gravity (any constant term of a limit row) is beyond a limit: "at rest"
  means the robot stands still at that pose before the start or after the end, and holding still
  needs the torque g(s) itself (s' = s'' = 0);
- a moving boundary (s' > 0) where no path acceleration s'' keeps every limit row at once;
- a point inside the path where no state at all -- no s' in [0, velocity-limit curve] with any
  s'' -- keeps every limit: the motion has to pass there.  Gravity beyond a limit inside the path is
  not enough by itself: the robot may carry through with momentum (on the spring fixture with
  joint 2 limited to 0.7 Nm against 0.77 Nm of gravity at s = 0.165 every solver finds a motion).

What it does not prove -- a start speed that cannot be braked within the path, a pass that needs
more momentum than the path allows -- is left to the solvers, which answer `infeasible` with their
own reason.
"""

from __future__ import annotations

import weakref

import numpy as np

from solvers.problem import BREAK_EPS, LimitRows, Problem, velocity_bound

SLACK = 1e-9  # relative: a state exactly on a limit is allowed, rounding included
UNITS = {"torque": "Nm", "acceleration": "rad/s^2"}
INTERIOR_SAMPLES = 512  # points inside the path where a state must exist (~20 ms on the DELTA)
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # a Problem is immutable


def clashing_rows(a: np.ndarray, lo: np.ndarray, hi: np.ndarray, free: np.ndarray):
    """Rows lo <= a u <= hi on one unknown u (`free`: a = 0, the row does not involve u): None when
    some u meets them all (within SLACK), else ((i, the largest lower bound on u, from row i),
    (m, the smallest upper bound, from row m))."""
    with np.errstate(divide="ignore", invalid="ignore"):
        u1, u2 = lo / a, hi / a
    u_lo = np.where(free, -np.inf, np.minimum(u1, u2))
    u_hi = np.where(free, np.inf, np.maximum(u1, u2))
    i, m = int(np.argmax(u_lo)), int(np.argmin(u_hi))
    if u_lo[i] <= u_hi[m] + SLACK * max(1.0, abs(u_hi[m])):
        return None
    return (i, float(u_lo[i])), (m, float(u_hi[m]))


def _mid(problem: Problem) -> np.ndarray:
    """(lo + hi) / 2 of every limit row, in `Problem.limit_rows`' order: the centred rows' c is
    the raw constant (gravity for a torque) minus this."""
    parts = [(problem.tau_lo, problem.tau_hi)] if problem.has_dynamics else []
    parts += [(problem.a_lo, problem.a_hi)] if problem.a_hi is not None else []
    return np.concatenate([0.5 * (lo + hi) for lo, hi in parts]) if parts else np.zeros(0)


def _limit(h, mid, value):
    """The bound a raw row value crosses: hi above the centre, lo below."""
    return mid + h if value > mid else mid - h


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


def _hold_still(rows: LimitRows, k: int) -> int | None:
    """The first row that gravity alone (s' = s'' = 0) puts beyond its limit at sample k."""
    bad = np.flatnonzero(np.abs(rows.c[k]) > rows.h * (1 + SLACK))
    return int(bad[0]) if bad.size else None


def _at_boundary(rows: LimitRows, mid, k: int, sd: float, label: str, at: str) -> str | None:
    """Is there one s'' with |a s'' + b s'^2 + c| <= h for every row at the fixed speed sd?"""
    a, c, h = rows.a[k], rows.b[k] * sd * sd + rows.c[k], rows.h  # c: the row at s'' = 0
    if sd == 0.0:  # at rest: holding still is s'' = 0
        i = _hold_still(rows, k)
        if i is None:
            return None
        kind, j, g = rows.kind[i], rows.joint[i], rows.c[k, i] + mid[i]
        return (f"joint {j + 1} needs {g:.4g} {UNITS[kind]} at s = {at} to hold still, limit "
                f"{_limit(h[i], mid[i], g):.4g} ({kind}; the motion {label}s at rest there)")
    free = np.abs(a) <= 1e-12 * (np.abs(c) + h)
    bad = np.flatnonzero(free & (np.abs(c) > h * (1 + SLACK)))
    if bad.size:
        i = int(bad[0])
        kind, v = rows.kind[i], c[i] + mid[i]
        return (f"at s = {at} with sd_{label} = {sd:.6g}, joint {rows.joint[i] + 1}'s {kind} is "
                f"{v:.4g} {UNITS[kind]} whatever the path acceleration, limits "
                f"[{mid[i] - h[i]:.4g}, {mid[i] + h[i]:.4g}]")
    clash = clashing_rows(a, -h - c, h - c, free)
    if clash is None:
        return None
    (i, lo_i), (m, hi_m) = clash
    return (f"at s = {at} with sd_{label} = {sd:.6g}, no path acceleration keeps joint "
            f"{rows.joint[i] + 1}'s {rows.kind[i]} (needs s'' >= {lo_i:.4g}) and joint "
            f"{rows.joint[m] + 1}'s {rows.kind[m]} (needs s'' <= {hi_m:.4g}) within limits")


def _no_state(rows: LimitRows, X: np.ndarray) -> np.ndarray:
    """Per sample: True where no (x = s'^2 in [0, X], u = s'') has |a u + b x + c| <= h for all
    rows.  u is eliminated (Fourier-Motzkin): every row bounds u between two lines in x, and each
    (lower bound of row i, upper bound of row j) pair leaves one condition alpha x <= beta; a row
    without s'' (a = 0) bounds x alone, |b x + c| <= h.  Each condition is relaxed by SLACK of its
    terms, so rounding never proves anything."""
    a, b, c, h = rows.a, rows.b, rows.c, rows.h
    S, r = a.shape
    free = np.abs(a) <= 1e-12 * (np.abs(b) + np.abs(c) + h)
    sa = np.where(free, 1.0, a)
    p = np.where(a > 0, -h - c, h - c) / sa  # u >= p + q x
    P = np.where(a > 0, h - c, -h - c) / sa  # u <= P + q x
    q = -b / sa
    pair = ~(free[:, :, None] | free[:, None, :])  # (S, i, j)
    alpha = np.where(pair, q[:, :, None] - q[:, None, :], 0.0).reshape(S, r * r)
    beta = np.where(pair, P[:, None, :] - p[:, :, None], 1.0).reshape(S, r * r)
    size = np.where(pair, np.abs(P[:, None, :]) + np.abs(p[:, :, None]), 1.0).reshape(S, r * r)
    alpha = np.concatenate([alpha, np.where(free, b, 0.0), np.where(free, -b, 0.0)], axis=1)
    beta = np.concatenate([beta, np.where(free, h - c, 1.0), np.where(free, h + c, 1.0)], axis=1)
    size = np.concatenate([size, np.where(free, h + np.abs(c), 1.0)[:, [*range(r)] * 2]], axis=1)
    beta = beta + SLACK * size
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = beta / alpha
    x_hi = np.min(np.where(alpha > 0, ratio, np.inf), axis=1, initial=np.inf)
    x_lo = np.max(np.where(alpha < 0, ratio, -np.inf), axis=1, initial=-np.inf)
    x_hi, x_lo = np.minimum(x_hi, X * (1 + SLACK)), np.maximum(x_lo, 0.0)
    return np.any((alpha == 0) & (beta < 0), axis=1) | (x_lo > x_hi)


def interior_samples(problem: Problem) -> tuple[np.ndarray, LimitRows, np.ndarray]:
    """(s, limit rows, velocity-limit curve squared) at the points inside the path where a state
    is asked for: INTERIOR_SAMPLES uniform points, and every zero of a row's s'' coefficient found
    between them (linear interpolation).  There s'' has no hold on that joint, so its torque is
    c s'^2 + g whatever s'' -- the points where no state exists are typically exactly these, too
    narrow for uniform samples to hit (a joint's path inertia m_j(s) crossing zero)."""
    s = np.linspace(0.0, 1.0, INTERIOR_SAMPLES + 2)[1:-1]
    rows = problem.limit_rows(problem.dynamics(s))
    a = rows.a
    k, i = np.nonzero(np.sign(a[:-1]) * np.sign(a[1:]) < 0)
    roots = s[k] - a[k, i] * (s[k + 1] - s[k]) / (a[k + 1, i] - a[k, i])
    s = np.union1d(s, roots)
    for bp in problem.path.breakpoints:  # a state need not exist exactly where p'' jumps
        s = s[np.abs(s - bp) > 2 * BREAK_EPS]
    dyn = problem.dynamics(s)
    return s, problem.limit_rows(dyn), problem.speed_limit(dyn) ** 2


def _interior(problem: Problem) -> str | None:
    s, rows, X = interior_samples(problem)
    if not len(rows.h):
        return None
    bad = np.flatnonzero(_no_state(rows, X))
    if not bad.size:
        return None
    k, mid = int(bad[0]), _mid(problem)
    i = _hold_still(rows, k)
    tail = "no path speed or acceleration there keeps every limit (the motion has to pass there)"
    if i is None:
        return f"at s = {s[k]:.4g} {tail}"
    kind, g = rows.kind[i], rows.c[k, i] + mid[i]
    return (f"joint {rows.joint[i] + 1} needs {g:.4g} {UNITS[kind]} at s = {s[k]:.4g} to hold "
            f"still, limit {_limit(rows.h[i], mid[i], g):.4g}, and {tail}")


def infeasible_reason(problem: Problem) -> str | None:
    """One line saying why no motion can exist (the first reason found, the ends first); None when
    nothing this module checks forbids one.  Computed once per problem (every solver asks)."""
    if problem not in _CACHE:
        _CACHE[problem] = _reason(problem)
    return _CACHE[problem]


def _reason(problem: Problem) -> str | None:
    dyn = problem.dynamics(np.array([0.0, 1.0]))
    rows, mid = problem.limit_rows(dyn), _mid(problem)
    for k, label, at, sd in ((0, "start", "0", problem.sd_start), (1, "end", "1", problem.sd_end)):
        why = _velocity(problem, dyn.dq[k], sd, label, at)
        if why is None and len(rows.h):
            why = _at_boundary(rows, mid, k, sd, label, at)
        if why:
            return why
    return _interior(problem)
