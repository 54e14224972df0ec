"""`certify=True` of the SOCPs: every limit row and joint velocity held on the whole segment.

The rows `interior=k` imposes at the referee's k fractions (solvers.socp.interior) hold there and
nowhere else between them; a row can peak between two points.  With `certify` the rows are
imposed instead at the k + 1 points sigma_j = j / k of every segment (its two nodes among them),
each tightened by the chord bound of solvers.chord_bound -- the margin ra-certified takes, from
the same function -- so that between two points the row cannot bow past its limit.  In the
stage's (x, u) = (s'^2 at the segment's start, s'') a row is r = alpha u + beta x + gamma and its
margin m = m_alpha |u| + m_beta x + m_gamma; |r| + m <= 1 is four linear rows,

    r + m_+ <= 1,  r + m_- <= 1,  -(r - m_+) <= 1,  -(r - m_-) <= 1,   m_sg = sg m_alpha u + ...,

and each is stated as one more `Interior` row |w'| <= 1 (the other side of each is implied by the
four: r + m_sg >= r - m >= -1, r - m_sg <= r + m <= 1), so the conic, the lazy rows and casadi
take them unchanged.  A joint velocity is one row per joint, (q'_j / v_j)^2 s'^2 + m_sg <= 1.
Where a row's samples are bumpy (solvers.interior_peaks.bumpy, the nodes' samples included) the
second differences say nothing of the row between them: there the rows are imposed exactly, the
sharp peak is one more point, and, as in ra-certified, the profile's own worst point on such a
segment (solvers.worst_point: ra-certified's search) is imposed too and the problem solved again
while any breaks a limit (`refine`).  Unlike ra-certified, no margin is kept on those segments:
across a cusp the second differences are huge, and the margins made the out-and-back CSV path
8-30 % slower than the worst-point refinement alone (which the audit passes as well).
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.chord_bound import chord_margins, exact_path_ends, uniform_fractions
from solvers.interior_peaks import bumpy, knot_segments, peak_fractions, sample_rows
from solvers.problem import Problem
from solvers.socp.interior import INTERIOR_DEFAULT, Interior, LazyRows, interior_points, solve_lazy
from solvers.worst_point import worst_points

# `certify`: the socp-* default (docs/solvers.md, "One well-conditioned SOCP").  Off: with a
# deadline at N = 800 the certified problem ends AlmostSolved or InsufficientProgress in Clarabel
# and takes 20x the time (line, kappa = 0, tf = 0.3 t_free); the reference optimum sets it on.
CERTIFY_DEFAULT = False
# the parameters and defaults of the three adapters of the one SOCP (socp-clarabel, -cvxpy, -casadi)
SOCP_PARAMS = {"grid": 400, "interior": INTERIOR_DEFAULT, "lazy": True, "certify": CERTIFY_DEFAULT}
# a peaked segment's worst point is imposed while it breaks a limit by more than this: above the
# solver's own feasibility tolerance (1e-8), so a point already imposed is not added again
REFINE_TOL = 1e-7
# refinement solves at most: a cusp beside a node took up to 7 (out-and-back CSV, N = 400)
REFINE_ROUNDS = 12


def _columns(problem: Problem, dyn: PathDynamics, k: int):
    """The rows a, b, c over h and the joint velocities q' at sigma = j / k (the nodes from dyn),
    then the sharp peak's column: (sig (N, J), a, b, c (N, J, r), dq (N, J, n), peak or None,
    the segments whose samples are bumpy, those with a path knot inside (bool (N,) each)).
    Bumps are looked for among all k + 1 points, the
    nodes included: a cusp on a node stands out of no line through the points inside alone; and
    such a segment is refined even where its sharpest point is the node (no peak column), since
    the row s'^2 mixes in can still peak inside it."""
    N = len(dyn.s) - 1
    s0, s1 = dyn.s[:-1], dyn.s[1:]
    rows, end = problem.limit_rows(dyn), problem.limit_rows(dyn.end)
    a, b, c, h, dq, _ = sample_rows(problem, s0, s1, np.tile(uniform_fractions(k)[1:-1], (N, 1)))
    h = h if len(h) else np.ones(0)
    cat = lambda x0, x, x1: np.concatenate([x0[:, None], x, x1[:, None]], axis=1)  # noqa: E731
    sig = np.tile(uniform_fractions(k), (N, 1))
    a, b, c = (cat(x0[:-1] / h, x / h, x1[1:] / h) for x0, x, x1 in
               ((rows.a, a, end.a), (rows.b, b, end.b), (rows.c, c, end.c)))
    dq = cat(dyn.dq[:-1], dq, dyn.end.dq[1:])
    frac = peak_fractions(problem, s0, s1, sig, b) if len(rows.h) else np.full(N, np.nan)
    peak = np.isfinite(frac)
    rough = bumpy(b) if len(rows.h) else np.zeros(N, bool)
    knots = knot_segments(problem, dyn.s)
    if not peak.any():
        return sig, a, b, c, dq, None, rough, knots
    extra = [np.zeros((N, 1) + x.shape[2:]) for x in (sig, a, b, c, dq)]
    new = sample_rows(problem, s0[peak], s1[peak], frac[peak][:, None])
    extra[0][peak, 0] = frac[peak]
    for x, y in zip(extra[1:], (new[0] / h, new[1] / h, new[2] / h, new[4]), strict=True):
        x[peak] = y
    sig, a, b, c, dq = (np.concatenate([x, y], axis=1) for x, y in
                        zip((sig, a, b, c, dq), extra, strict=True))
    return sig, a, b, c, dq, peak, rough, knots


def _tightened(problem: Problem, g, abc, dq, margins=None):
    """The Interior rows (A, Bc, C) (N, J, 4 r + 2 n) of rows a s'' + b s'^2 + c and joint
    velocity weights w = (q' / v)^2 with chord margins (ma, mb, mc, mvl, mvb) in (u, x) form
    (g = 2 sigma ds: s'^2 = x + g u); None: exact points, the copies zero rows."""
    a, b, c = abc
    w = problem.velocity_ratio(dq) ** 2
    if margins is None:
        z, zv = np.zeros_like(a), np.zeros_like(w)
        rows = [(a, b, c), (z, z, z), (z, z, z), (z, z, z), (zv, w, zv), (zv, zv, zv)]
    else:
        ma, mb, mc, mvl, mvb = margins
        rows = []
        for sg in (1.0, -1.0):  # s'' >= 0 and s'' <= 0: |u| = sg u
            mu = sg * ma - g[..., None] * mb  # the margin's coefficient on s'' (x = s'^2 - g u)
            rows += [(a + mu, b + mb, c + mc), (a - mu, b - mb, c - mc)]
        for sg in (1.0, -1.0):
            rows.append((sg * mvl - g[..., None] * mvb, w + mvb, np.zeros_like(w)))
    return tuple(np.concatenate([r[i] for r in rows], axis=2) for i in range(3))


def certified_points(problem: Problem, dyn: PathDynamics, k: int):
    """The certified Interior (no velocity-curve rows: the joint velocities are rows) and the
    segments refined at the profile's worst point: (their indices, which of them are bumpy --
    their margins not trusted -- rather than refined for a path knot inside alone)."""
    sig, a, b, c, dq, peak, rough, knots = _columns(problem, dyn, k)
    N, J = sig.shape
    g = 2 * sig * np.diff(dyn.s)[:, None]
    w = problem.velocity_ratio(dq) ** 2
    U = slice(0, k + 1)
    al, vl = a + b * g[..., None], w * g[..., None]  # the coefficients on u, in (x, u)
    margins = [np.zeros_like(x) for x in (a, b, c, w, w)]
    for m, f in zip(margins, (al, b, c, vl, w), strict=True):
        m[:, U] = exact_path_ends(chord_margins(f[:, U], k), k)
        m[rough] = 0.0  # not trusted there (and huge across a cusp): worst points instead
    A, Bc, C = _tightened(problem, g, (a, b, c), dq, margins)
    use = np.ones((N, J), bool)
    if peak is not None:  # the peak's column: exact, where there is one
        A[:, k + 1:], Bc[:, k + 1:], C[:, k + 1:] = _tightened(
            problem, g[:, k + 1:], (a[:, k + 1:], b[:, k + 1:], c[:, k + 1:]), dq[:, k + 1:])
        use[:, k + 1] = peak
    # a segment with a knot inside keeps its margins (smooth on each side of the knot) and
    # is refined at the profile's worst point as well (solvers.interior_peaks.knot_segments)
    peaks = np.flatnonzero(rough | knots)
    return Interior(sig, A, Bc, C, np.full((N, J), np.inf), use), (peaks, rough[peaks])


def with_exact_points(problem: Problem, dyn: PathDynamics, it: Interior, segs, frac) -> Interior:
    """`it` and one more exact column: fraction frac[i] of segment segs[i] (padding elsewhere)."""
    N = len(dyn.s) - 1
    a, b, c, h, dq, _ = sample_rows(problem, dyn.s[:-1][segs], dyn.s[1:][segs], frac[:, None])
    h = h if len(h) else np.ones(0)
    sig = np.zeros((N, 1))
    sig[segs, 0] = frac
    g = 2 * sig[segs] * np.diff(dyn.s)[segs, None]
    new = _tightened(problem, g, (a / h, b / h, c / h), dq)
    cols = [np.zeros((N, 1, it.A.shape[2])) for _ in range(3)]
    for x, y in zip(cols, new, strict=True):
        x[segs] = y
    use = np.zeros((N, 1), bool)
    use[segs] = True
    cat = lambda x, y: np.concatenate([x, y], axis=1)  # noqa: E731
    return Interior(cat(it.phi, sig), cat(it.A, cols[0]), cat(it.Bc, cols[1]), cat(it.C, cols[2]),
                    cat(it.ub, np.full((N, 1), np.inf)), cat(it.use, use))


def refine(rows: LazyRows, refined: tuple, problem: Problem, dyn: PathDynamics, solve):
    """solve_lazy, then on the peaked segments the profile's worst point imposed exactly while it
    breaks a limit by more than REFINE_TOL (at most REFINE_ROUNDS more solves)."""
    peaks, fine = refined  # the segments, and which are bumpy (scanned finer)
    sol = solve_lazy(rows, dyn.s, solve)
    rounds = 0
    while peaks.size and sol.status == "optimal" and sol.has_profile and rounds < REFINE_ROUNDS:
        b = sol.sd**2
        frac, worst = worst_points(problem, dyn, b, peaks, fine)
        bad = worst > 1 + REFINE_TOL
        if not bad.any():
            break
        rows.extend(with_exact_points(problem, dyn, rows.it, peaks[bad], frac[bad]))
        rows.add(dyn.s, b)  # the new points' broken rows enter at once
        rounds += 1
        sol = solve_lazy(rows, dyn.s, solve)
    if sol.has_profile:
        sol.info["refine_rounds"] = rounds
    return sol


def imposed_rows(problem: Problem, dyn: PathDynamics, interior: int, *, certify: bool,
                 lazy: bool):
    """The interior rows of a problem and how one solve imposes them: `run(solve)` with
    `solve(Interior | None) -> Solution`, lazily, certified or at the referee's points."""
    if not certify or interior <= 0:
        rows = LazyRows(interior_points(problem, dyn, interior), lazy)
        return lambda solve: solve_lazy(rows, dyn.s, solve)
    it, refined = certified_points(problem, dyn, interior)
    rows = LazyRows(it, lazy)
    return lambda solve: refine(rows, refined, problem, dyn, solve)
