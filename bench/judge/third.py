"""The referee's reading of a third-order profile (docs/third_order.md).

A third-order Solution gives s'_k and s''_k at its nodes.  Between nodes the profile is
- on a segment between two moving nodes: s'' linear in s, s'^2 its integral, so
  b_k+1 = b_k + ds_k (a_k + a_k+1)  (b = s'^2, a = s'');
- on a segment that leaves rest (b_0 = 0, a_0 = 0) or reaches it: constant path jerk in time,
  s = s_0 + sigma t^3, so s'' grows like (s - s_0)^(1/3), b_1 = 3/2 ds_0 a_1 and the segment
  takes 3 ds_0 / s'_1.  (A linear s'' from s'' = 0 at rest never leaves rest: s' ~ s gives an
  infinite time, so no rest-to-rest profile can be linear on its end segments.)
A profile whose nodes break these relations (relative 1e-6) is not a profile at all: infeasible.

Samples: on a moving segment, both ends and the Gauss-Legendre points in s (fixed fractions xi of
the segment, where every quantity is affine in the segment's b and a); on a rest segment both ends
and the Gauss-Legendre points in time (s = s_0 + ds tau^3).  Joint jerk
    q''' s'^3 + 3 q'' s' s'' + q' s''',   s''' = s' ds''/ds (moving), = a_1 s'_1 / (3 ds) (rest).
Time on a moving segment: 24-point Gauss-Legendre of 1/s' in s (s' stays away from zero there).

A moving end (s'_0 > 0 or s'_N > 0) is judged as a moving segment; under jerk limits its state must
be (s', s'' = 0) (solvers/third_order/boundary.py): s'' != 0 there would be a jump in s'' from the
motion before, an infinite jerk, so such a profile is not feasible.
"""

from __future__ import annotations

import numpy as np

from solvers.problem import BREAK_EPS, Problem

RELATION_TOL = 1e-6  # relative to the largest b: what a solver's equality rows meet
TIME_POINTS = 24


def _gl(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1), 0.5 * w


def check_profile(s, sd, sdd) -> str:
    """'' when (sd, sdd) is a third-order profile in the representation, else why not."""
    b, a, ds = sd**2, np.asarray(sdd, float), np.diff(s)
    scale = max(float(b.max()), 1e-300)
    if len(s) < 3:
        return "a third-order profile needs at least 2 segments"
    rest = b <= 1e-12 * scale
    if rest[1:-1].any():
        return f"the profile stops inside the path (s' = 0 at s = {s[1:-1][rest[1:-1]][0]:.6g})"
    for k in (0, -1):
        if rest[k] and abs(a[k]) > RELATION_TOL * scale / ds[k]:
            return f"s'' = {a[k]:.3g} at rest (s = {s[k]:g}): the acceleration jumps there"
    r = np.diff(b) - ds * (a[:-1] + a[1:])
    if rest[0]:
        r[0] = b[1] - 1.5 * ds[0] * a[1]
    if rest[-1]:
        r[-1] = b[-2] + 1.5 * ds[-1] * a[-2]
    bad = np.flatnonzero(np.abs(r) > RELATION_TOL * scale)
    if bad.size:
        k = int(bad[0])
        return (f"s'^2 and s'' disagree on segment {k} (residual {r[k]:.3g}, "
                f"{bad.size} segment(s)): not a third-order profile")
    return ""


def moving_end_acceleration(s, sd, sdd) -> str:
    """'' when s'' = 0 at every moving end (to RELATION_TOL, as at rest), else why not."""
    b, a, ds = np.asarray(sd, float) ** 2, np.asarray(sdd, float), np.diff(s)
    scale = max(float(b.max()), 1e-300)
    for k, label in ((0, "start"), (-1, "end")):
        if b[k] > 1e-12 * scale and abs(a[k]) > RELATION_TOL * scale / ds[k]:
            return (f"s'' = {a[k]:.3g} at the moving {label} (s' = {sd[k]:.6g}): under jerk limits "
                    f"a moving end has s'' = 0, or s'' jumps there (an infinite jerk)")
    return ""


def _moving(b0, a0, a1, ds, xi):
    """b, s'' and ds''/ds at fractions xi (P,) of moving segments (K,): (K, P) each."""
    sdd = a0[:, None] * (1 - xi) + a1[:, None] * xi
    b = b0[:, None] + ds[:, None] * (a0[:, None] * (2 * xi - xi**2) + a1[:, None] * xi**2)
    return b, sdd, np.broadcast_to(((a1 - a0) / ds)[:, None], sdd.shape)


def layout(s, sd, sdd, points: int = 8):
    """Per segment (K) and point (P + 2): s, s', s'', s''', time since the segment's start and
    quadrature weight in time; the segment times (K,)."""
    s, sd, a = (np.asarray(x, float) for x in (s, sd, sdd))
    b, ds, K = sd**2, np.diff(s), len(s) - 1
    xg, wg = _gl(points)
    frac = np.concatenate([[0.0], xg, [1.0]])
    wloc = np.concatenate([[0.0], wg, [0.0]])
    bb, acc, slope = _moving(b[:-1], a[:-1], a[1:], ds, frac)
    xt, wt = _gl(TIME_POINTS)
    bt = _moving(b[:-1], a[:-1], a[1:], ds, xt)[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = ds * (wt / np.sqrt(np.maximum(bt, 0.0))).sum(1)
        # time into the segment at each sample: the same quadrature on [0, xi]
        bsub = _moving(b[:-1], a[:-1], a[1:], ds, (frac[:, None] * xt[None]).ravel())[0]
        tin = ds[:, None] * frac[None] * (wt[None, None] / np.sqrt(np.maximum(
            bsub.reshape(K, len(frac), TIME_POINTS), 0.0))).sum(-1)
    sk = s[:-1, None] + ds[:, None] * frac[None]
    sdk = np.sqrt(np.maximum(bb, 0.0))
    jerk_s = sdk * slope  # s''' = s' ds''/ds
    wtime = ds[:, None] * wloc[None] / np.where(sdk > 0, sdk, np.inf)
    at_rest = b <= 1e-12 * max(b.max(), 1e-300)
    rests = [(k, start) for k, start, node in ((0, True, 0), (K - 1, False, K)) if at_rest[node]]
    for k, start in rests:  # constant path jerk in time from (or to) rest
        node = k + 1 if start else k
        v1 = sd[node]
        T1 = 3 * ds[k] / v1
        u = frac if start else 1 - frac  # time fraction measured from the rest node
        sk[k] = s[k] + ds[k] * u**3 if start else s[k + 1] - ds[k] * u**3
        sdk[k], acc[k] = v1 * u**2, a[node] * u
        jerk_s[k] = (1 if start else -1) * a[node] * v1 / (3 * ds[k])
        dt[k], tin[k], wtime[k] = T1, T1 * frac, T1 * wloc
    sk[:, 0], sk[:, -1] = s[:-1], s[1:]
    return sk, sdk, acc, jerk_s, tin, wtime, dt


def jerk_ratio(problem: Problem, jerk: np.ndarray) -> np.ndarray:
    """Joint jerks (N, n) as fractions of the limit they move towards."""
    return np.where(jerk > 0, jerk / problem.j_hi, np.where(jerk < 0, jerk / problem.j_lo, 0.0))


def samples(problem: Problem, s, sd, sdd, points: int = 8) -> dict:
    """The referee's samples of a third-order profile: everything `referee.Samples` holds, plus
    the joint jerk (None without jerk limits: q''' is only evaluated for a jerk problem)."""
    if problem.j_hi is not None:
        why = moving_end_acceleration(s, sd, sdd)
        if why:
            raise ValueError(why)
    sk, sdk, acc, jerk_s, tin, wtime, dt = layout(s, sd, sdd, points)
    s_eval = sk.copy()
    if problem.path.breakpoints:
        s_eval[:, 0] += BREAK_EPS
        s_eval[:, -1] -= BREAK_EPS
    dyn = problem.dynamics(np.clip(s_eval.ravel(), s[0], s[-1]))
    rows = problem.limit_rows(dyn)
    v, a, j = sdk.ravel(), acc.ravel(), jerk_s.ravel()
    t0 = np.concatenate([[0.0], np.cumsum(dt)[:-1]])
    jerk = None
    if dyn.dddq is not None:
        jerk = (dyn.dddq * (v**3)[:, None] + 3 * dyn.ddq * (v * a)[:, None]
                + dyn.dq * j[:, None])
    return dict(t=(t0[:, None] + tin).ravel(), s=sk.ravel(), sd=v, sdd=a,
                tau=dyn.m * a[:, None] + dyn.c * (v**2)[:, None] + dyn.g, qd=dyn.dq * v[:, None],
                weights=wtime.ravel(), x=rows.a * a[:, None] + rows.b * (v**2)[:, None],
                c=rows.c, h=rows.h, kind=rows.kind, jerk=jerk)
