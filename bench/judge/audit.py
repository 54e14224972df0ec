"""The referee's audit: every limit checked far more densely than the referee's own judgement.

The referee (bench.judge.referee) reads a profile at its nodes and JUDGE_POINTS Gauss-Legendre
points in time per segment; a row can peak between those points.  The audit reads the same time
law (constant s'' per segment, s'^2 linear in s) at

- POINTS Gauss-Legendre points per segment in time (the referee's reconstruction, more points),
- POINTS points per segment uniform in s,
- and each local maximum of every row and joint velocity ratio: wherever the samples in s rise and
  fall again above NEAR of a limit, the zero of the ratio's derivative between them is found by
  bisection (the derivative a central difference), and the ratio is read there.

It changes nothing the referee computes: it is a second opinion, asked for with `--audit` (solve
and run) and in tests.  `Audit.within` is the referee's own test (ratio <= 1 + TOL).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.judge.referee import TOL, Verdict, reconstruct
from solvers.problem import Problem

POINTS = 64
NEAR = 0.9  # local maxima above this share of a limit are refined
ROUNDS = 30  # bisection steps on the derivative: a bracket of 2 / POINTS shrinks to ~1e-11
MAX_PEAKS = 4000  # the highest local maxima refined (a row on its limit for long has many)


@dataclass
class Audit:
    worst: float  # the largest ratio found (row / half-width, or joint velocity / its limit)
    what: str  # which row or joint velocity, in words
    s: float  # where
    within: bool  # worst <= 1 + TOL, the referee's own test
    peaks: int  # local maxima refined


def _labels(problem: Problem, rows) -> list[str]:
    out = [f"joint {j + 1}'s {k} (upper)" for k, j in zip(rows.kind, rows.joint, strict=True)]
    out += [f"joint {j + 1}'s {k} (lower)" for k, j in zip(rows.kind, rows.joint, strict=True)]
    return out + [f"joint {j + 1}'s velocity" for j in range(problem.robot.n_joints)]


def _values(problem: Problem, s, b, k, sig):
    """Every signed ratio (rows up, rows down, velocities) at fraction sig (C,) of segments k (C,),
    s'^2 linear in s between the nodes' b = s'^2: (C, 2 r + n), and the limit rows."""
    ds = s[k + 1] - s[k]
    u = (b[k + 1] - b[k]) / (2 * ds)
    y = np.maximum(b[k] + sig * (b[k + 1] - b[k]), 0.0)
    dyn = problem.dynamics(s[k] + sig * ds)
    rows = problem.limit_rows(dyn)
    w = (rows.a * u[:, None] + rows.b * y[:, None] + rows.c) / rows.h if len(rows.h) else \
        np.zeros((len(k), 0))
    v = problem.velocity_ratio(dyn.dq * np.sqrt(y)[:, None])
    return np.hstack([w, -w, v]), rows


def _in_s(problem: Problem, s, sd):
    """The ratios at POINTS uniform fractions of every segment (N, POINTS, cols), and those
    fractions."""
    N = len(s) - 1
    sig = np.linspace(0.0, 1.0, POINTS + 2)[1:-1]
    k = np.repeat(np.arange(N), POINTS)
    f, rows = _values(problem, s, sd**2, k, np.tile(sig, N))
    return f.reshape(N, POINTS, -1), sig, rows


def _peaks(problem: Problem, s, sd, f, sig):
    """Refine the local maxima of the samples f (N, P, cols) above NEAR: (values, s, col)."""
    mid = f[:, 1:-1]
    up = (mid >= f[:, :-2]) & (mid >= f[:, 2:]) & (mid > NEAR)
    k, j, col = np.nonzero(up)
    if not k.size:
        return np.zeros(0), np.zeros(0), np.zeros(0, int)
    if k.size > MAX_PEAKS:
        top = np.argsort(-mid[k, j, col])[:MAX_PEAKS]
        k, j, col = k[top], j[top], col[top]
    lo, hi = sig[j].copy(), sig[j + 2].copy()  # the bracket around sample j + 1
    b = sd**2
    for _ in range(ROUNDS):
        m = 0.5 * (lo + hi)
        e = 1e-3 * (hi - lo) + 1e-12
        both, _ = _values(problem, s, b, np.concatenate([k, k]), np.concatenate([m + e, m - e]))
        C = len(k)
        slope = both[np.arange(C), col] - both[C + np.arange(C), col]
        rising = slope > 0
        lo, hi = np.where(rising, m, lo), np.where(rising, hi, m)
    at = 0.5 * (lo + hi)
    vals, _ = _values(problem, s, b, k, at)
    return vals[np.arange(len(k)), col], s[k] + at * (s[k + 1] - s[k]), col


def audit(problem: Problem, s, sd, sdd=None) -> Audit:
    """The dense check of a profile (s, sd), read as the referee reads it.  A third-order profile
    (sdd) is checked at the POINTS time samples only."""
    s, sd = np.asarray(s, float), np.asarray(sd, float)
    smp = reconstruct(problem, s, sd, POINTS, sdd)
    r = len(smp.h)
    # the time samples: every row (both sides at once) and joint velocity, one table
    tab = np.hstack([np.abs(smp.x + smp.c) / smp.h if r else np.zeros((len(smp.s), 0)),
                     problem.velocity_ratio(smp.qd)])
    n_t, c_t = np.unravel_index(int(np.argmax(tab)), tab.shape)
    names = [f"joint {j + 1}'s {k}" for k, j in
             zip(smp.kind, problem.limit_rows(problem.dynamics(smp.s[:1])).joint, strict=True)]
    names += [f"joint {j + 1}'s velocity" for j in range(problem.robot.n_joints)]
    worst, where, what = float(tab[n_t, c_t]), float(smp.s[n_t]), names[c_t]
    peaks = 0
    if sdd is None:
        f, sig, rows = _in_s(problem, s, sd)
        labels = _labels(problem, rows)
        pv, ps, pc = _peaks(problem, s, sd, f, sig)
        peaks = len(pv)
        flat = f.reshape(-1, f.shape[2])
        n_s = int(np.argmax(flat.max(axis=1)))
        c_s = int(np.argmax(flat[n_s]))
        s_pts = (s[:-1, None] + sig[None] * np.diff(s)[:, None]).ravel()
        for val, at, col in [(flat[n_s, c_s], s_pts[n_s], c_s)] + list(zip(pv, ps, pc, strict=True)):
            if val > worst:
                worst, where, what = float(val), float(at), labels[int(col)]
    return Audit(worst, what, where, worst <= 1 + TOL, peaks)


def audit_fields(problem: Problem, s, sd, verdict: Verdict, sdd=None) -> dict:
    """The audit of the profile the referee passed: as given when it was within limits, as
    repaired (s' scaled by repair_scale) when it was repaired; none when neither."""
    if verdict.feasible:
        scale = 1.0
    elif verdict.repair_scale > 0:
        scale = verdict.repair_scale
    else:
        return {"audit_ratio": None, "audit_within": None, "audit_at": None}
    a = audit(problem, s, np.asarray(sd, float) * scale,
              None if sdd is None else np.asarray(sdd, float) * scale**2)
    return {"audit_ratio": a.worst, "audit_within": a.within, "audit_at": a.s,
            "audit_what": a.what, "audit_scale": scale}


AUDIT_COLUMNS = ["key", "solver", "fixture", "grid", "kappa", "status", "referee_within",
                 "audit_ratio", "audit_within", "audit_what", "audit_at", "audit_scale"]


def write_audit(csv_file: Path, row: dict) -> None:
    """Append one row's audit to csv_file (its header first when the file is new)."""
    new = not csv_file.exists()
    with open(csv_file, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=AUDIT_COLUMNS, extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow(row)
