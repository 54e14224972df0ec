"""`interior=k` of the SOCPs: every limit row imposed at k points inside each segment as well.

On a segment the path acceleration a_k = (b_k+1 - b_k) / (2 ds_k) is constant and s'^2 is linear
in s, so at s = s_k + phi ds_k a row a s'' + b s'^2 + c (its a, b, c evaluated at that s) is linear
in the segment's two squared speeds, and so is the joint velocity bound s'^2 <= vlc(s)^2: linear
rows, the problem stays an SOCP.  The fractions phi are the referee's Gauss-Legendre points
(solvers.problem.gauss_fractions; the referee takes them in time, the rows in s, which agree where
a segment's two end speeds do).  With them an answer meets every limit where the referee looks
(docs/robustness.md, "Limits between nodes", has the cost and the time this takes).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from robots.base import PathDynamics
from solvers.interior_peaks import rows_with_peaks
from solvers.problem import JUDGE_POINTS, Problem, gauss_fractions, velocity_bound

INTERIOR_DEFAULT = JUDGE_POINTS  # `interior=k`: the limit rows at k points inside every segment
# `lazy=True`: interior rows enter only where an answer breaks them (`LazyRows`).  A row counts as
# broken above 1 + VIOLATION of its bound (rows are scaled to |w| <= 1, the velocity rows to
# s'^2 <= ub): far below the referee's 1e-3 and below Clarabel's own feasibility tolerance (1e-8),
# so an interior row left out is never broken by more than an imposed row may be; rounding cannot
# loop, because the imposed set only grows and every round adds at least one row.
VIOLATION = 1e-9
# What enters for a broken row: that row alone, one side of one limit at one point ("rows"), every
# row at the point ("points") or in its segment ("segments"); measured in docs/robustness.md.
ADD = "rows"
MAX_ROUNDS = 8  # lazy solves before the full interior problem is solved instead


def _sparse(entries, shape):
    r, c, v = (np.concatenate(x) for x in zip(*entries, strict=True))
    return sp.csr_matrix((v, (r, c)), shape=shape)


@dataclass
class Interior:
    """The limit rows at points inside every segment, s = s_k + phi[k, p] ds_k (the referee's
    Gauss-Legendre fractions, and where a row peaks sharply between them one more point there:
    solvers.interior_peaks).  On a segment s'' = a_k is constant and s'^2 = (1 - phi) b_k + phi
    b_k+1 (s'^2 is linear in s), so each row, with its a, b, c evaluated at the interior s, is
    linear in the segment's variables: w = A a_k + Bc s'^2 + C with |w| <= 1 (scaled like
    `limit_rows`), and the joint velocities are s'^2 <= ub.  Points where `use` is False are
    padding (a segment without a peak) and are not imposed.  `sides` (w <= 1, -w <= 1 per row)
    and `vel` narrow what is imposed at the used points (lazy rows); None: everything."""

    phi: np.ndarray  # (N, P)
    A: np.ndarray  # (N, P, r) each
    Bc: np.ndarray
    C: np.ndarray
    ub: np.ndarray  # (N, P): the velocity-limit curve squared (inf where no joint moves)
    use: np.ndarray  # (N, P) bool
    sides: np.ndarray | None = None  # (N, P, r, 2) bool: w <= 1 and -w <= 1 imposed
    vel: np.ndarray | None = None  # (N, P) bool: s'^2 <= ub imposed


def interior_points(problem: Problem, dyn: PathDynamics, k: int) -> Interior | None:
    """The exact path dynamics at k Gauss-Legendre fractions of every segment, and at the peak
    of a sharp row (None for k = 0)."""
    if k <= 0:
        return None
    N = len(dyn.s) - 1
    phi = np.tile(gauss_fractions(k)[0], (N, 1))
    phi, A, Bc, C, h, dq, _, peak = rows_with_peaks(problem, dyn.s[:-1], dyn.s[1:], phi)
    use = np.ones(phi.shape, bool)
    if peak is not None:
        use[:, -1] = peak
    P = phi.shape[1]
    # the velocity-limit curve (Problem.speed_limit) at every point
    vlc = velocity_bound(dq.reshape(N * P, -1), problem.v_lo, problem.v_hi).min(axis=1)
    return Interior(phi, A / h, Bc / h, C / h, (vlc**2).reshape(N, P), use)

def interior_rows(fr, it: Interior):
    """`it`'s rows in the columns of conic.py's frame `fr`: W x + w0 (segment k, point p, row i)
    and the velocity rows V x <= v where finite, linear in (bt_k, bt_k+1) with b = B bt and
    a_k = B (bt_k+1 - bt_k) / (2 ds_k); the fixed end values bt_fix go into w0 and v."""
    N, P, r = it.A.shape
    phi = it.phi[:, :, None]
    alpha = it.A * (fr.B / (2 * fr.ds))[:, None, None]
    c0 = (-alpha + it.Bc * fr.B * (1 - phi), alpha + it.Bc * fr.B * phi)  # on bt_k, bt_k+1
    fix0, fix1 = fr.bt_fix[:-1, None, None], fr.bt_fix[1:, None, None]
    w0 = it.C + c0[0] * fix0 + c0[1] * fix1
    row = np.arange(N * P * r).reshape(N, P, r)
    vrow = np.arange(N * P).reshape(N, P)
    fin = np.isfinite(it.ub) & it.use
    v = it.ub / fr.B - (1 - it.phi) * fr.bt_fix[:-1, None] - it.phi * fr.bt_fix[1:, None]
    empty = (np.zeros(0, int), np.zeros(0, int), np.zeros(0))
    ent, vent = [empty], [empty]
    for kk, coef, vw in ((fr.k, c0[0], 1 - it.phi), (fr.k + 1, c0[1], it.phi)):
        inner = ((kk >= 1) & (kk <= N - 1))[:, None] & it.use
        cols = np.broadcast_to(fr.col_bt(kk)[:, None], (N, P))
        ent.append((row[inner].ravel(), np.repeat(cols[inner], r), coef[inner].ravel()))
        sel = inner & fin
        vent.append((vrow[sel], cols[sel], vw[sel]))
    keep = np.repeat(it.use.ravel(), r)
    W = _sparse(ent, (N * P * r, fr.nx))[np.flatnonzero(keep)]
    V = _sparse(vent, (N * P, fr.nx))[np.flatnonzero(fin.ravel())]
    return W, w0.ravel()[keep], V, v[fin]


def interior_block(fr, it: Interior):
    """The nonnegative rows of `it` for conic.py: G x <= g, the rows w <= 1 and -w <= 1 and the
    velocity rows, each only where `sides` / `vel` impose it."""
    W, w0, V, v = interior_rows(fr, it)
    if it.sides is None:
        return sp.vstack([W, -W, V]), np.concatenate([1.0 - w0, 1.0 + w0, v])
    side = it.sides[it.use]  # (used points, r, 2) in W's row order
    up, lo = side[..., 0].ravel(), side[..., 1].ravel()
    vm = it.vel[np.isfinite(it.ub) & it.use]
    return (sp.vstack([W[np.flatnonzero(up)], -W[np.flatnonzero(lo)], V[np.flatnonzero(vm)]]),
            np.concatenate([1.0 - w0[up], 1.0 + w0[lo], v[vm]]))


def _excess(it: Interior, s: np.ndarray, b: np.ndarray):
    """How far squared speeds b (at the nodes s) break each interior row: w - 1 and -w - 1
    (N, P, r, 2), s'^2 / ub - 1 (N, P); -inf at padding points and where nothing is bounded.
    Vectorised: one evaluation of the stored a, b, c, no dynamics."""
    b = np.asarray(b, float)
    acc = (np.diff(b) / (2 * np.diff(s)))[:, None, None]
    sd2 = (1 - it.phi) * b[:-1, None] + it.phi * b[1:, None]
    w = it.A * acc + it.Bc * sd2[:, :, None] + it.C
    rows = np.stack([w - 1, -w - 1], axis=3)
    with np.errstate(divide="ignore", invalid="ignore"):
        vel = np.where(np.isfinite(it.ub) & (it.ub > 0), sd2 / it.ub - 1, -np.inf)
    rows[~it.use] = -np.inf
    vel[~it.use] = -np.inf
    return rows, vel


def interior_excess(it: Interior, s: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, P): the largest excess at every interior point, max over its rows (|w| - 1) and its
    velocity bound (s'^2 / ub - 1); -inf at padding points."""
    rows, vel = _excess(it, s, b)
    return np.maximum(rows.max(axis=(2, 3), initial=-np.inf), vel)


class LazyRows:
    """The interior rows imposed so far (a cutting-plane loop): `subset()` is `it` restricted to
    them (None: none yet), `add(s, b)` adds the segments whose rows b breaks beyond VIOLATION and
    tells whether any were added (what enters: ADD).  The set lives across the solves of
    one problem (free, time-optimal, deadline), so rows found in one are known in the next."""

    def __init__(self, it: Interior | None, lazy: bool = True):
        self.it = it
        self.on = np.zeros(it.use.shape, bool) if it is not None else None  # points
        if it is not None:
            self.sides = np.zeros(it.A.shape + (2,), bool)
            self.vel = np.zeros(it.use.shape, bool)
        self.full = it is None or not lazy
        self.rounds = 0
        self.added = 0  # linear rows added (one side of a limit row, or a velocity row)

    def subset(self) -> Interior | None:
        if self.full or self.it is None:
            return self.it
        if not self.on.any():
            return None
        return replace(self.it, use=self.it.use & self.on, sides=self.sides, vel=self.vel)

    def add(self, s: np.ndarray, b: np.ndarray) -> bool:
        if self.full or self.it is None:
            return False
        rows, vel = _excess(self.it, s, b)
        # rows imposed already are broken only to the solver's tolerance: not cuts
        bad_r, bad_v = (rows > VIOLATION) & ~self.sides, (vel > VIOLATION) & ~self.vel
        if ADD != "rows":  # every row at a broken point, or in a broken segment
            pt = bad_r.any(axis=(2, 3)) | bad_v
            if ADD == "segments":
                pt = np.broadcast_to(pt.any(axis=1)[:, None], pt.shape)
            bad_r = pt[:, :, None, None] & ~self.sides & self.it.use[:, :, None, None]
            bad_v = pt & ~self.vel & self.it.use
        self.sides |= bad_r
        self.vel |= bad_v & np.isfinite(self.it.ub)
        self.on |= bad_r.any(axis=(2, 3)) | bad_v
        self.added += int(bad_r.sum() + (bad_v & np.isfinite(self.it.ub)).sum())
        return bool(bad_r.any() or bad_v.any())

    def extend(self, it: Interior) -> None:
        """`it` in place of the rows so far: the same points first, more after them (certify's
        refinement); what was imposed stays imposed."""
        P = self.it.phi.shape[1]
        self.it = it
        if self.on is not None:
            for name in ("on", "sides", "vel"):
                old = getattr(self, name)
                new = np.zeros(it.A.shape + (2,) if name == "sides" else it.use.shape, bool)
                new[:, :P] = old
                setattr(self, name, new)

    def info(self) -> dict:
        return {"interior_rounds": self.rounds, "interior_rows_added": self.added,
                "interior_segments": int(self.on.any(axis=1).sum()) if self.on is not None else 0,
                "interior_full": bool(self.full)}


def solve_lazy(rows: LazyRows, s: np.ndarray, solve):
    """`solve(interior) -> Solution` with the interior rows entering lazily: solve with the rows
    known so far, add those the answer breaks, repeat.  An answer that breaks none is the full
    problem's optimum (optimal for a relaxation, feasible for the full set).  A relaxed solve that
    does not end `optimal`, or MAX_ROUNDS without settling, gives way to the full problem, so
    laziness changes neither a status nor the answer."""
    for _ in range(MAX_ROUNDS):
        if rows.full:
            break
        rows.rounds += 1
        sol = solve(rows.subset())
        if sol.status != "optimal" or not sol.has_profile:
            break
        if not rows.add(s, sol.sd**2):
            sol.info.update(rows.info())
            return sol
    rows.full = True
    rows.rounds += 1
    sol = solve(rows.it)
    sol.info.update(rows.info())
    return sol
