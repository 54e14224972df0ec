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

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from robots.base import PathDynamics
from solvers.interior_peaks import rows_with_peaks
from solvers.problem import JUDGE_POINTS, Problem, gauss_fractions, velocity_bound

INTERIOR_DEFAULT = JUDGE_POINTS  # `interior=k`: the limit rows at k points inside every segment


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
    padding (a segment without a peak) and are not imposed."""

    phi: np.ndarray  # (N, P)
    A: np.ndarray  # (N, P, r) each
    Bc: np.ndarray
    C: np.ndarray
    ub: np.ndarray  # (N, P): the velocity-limit curve squared (inf where no joint moves)
    use: np.ndarray  # (N, P) bool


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
    """`it`'s rows in the columns of socp_conic's frame `fr`: W x + w0 (segment k, point p, row i)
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
