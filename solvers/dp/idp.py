"""Iterative dynamic programming over a reachability-bounded band (after Field et al. 1996).

A plain (s, s') DP spends most of its levels where no profile can go and resolves the rest coarsely,
so it lands 2-5 % above the optimum at 80 x 80.  `idp` runs a short series of small DPs instead:

1. **Band.**  At every node of a grid, the largest speed any profile between the boundary speeds
   (rest to rest by default) can have there under constant s'' per segment: the controllable set
   (backward from the end's speed) intersected with the reachable set (forward from the start's),
   within the velocity-limit curve; the start and end level sets are the exact boundary speeds
   (`core.boundary_levels`).  Each
   node's bound is a two-variable feasibility question in (s'_k^2, s'_k+1^2), answered exactly by
   bisection because the feasible set is convex (`_reach`, compiled).  It keeps the same limits
   as the interior-checked sweep (node rows, interior rows and velocities), so it contains every
   profile that sweep can take on the grid.
2. **Passes.**  Pass 0 spreads `nv` levels over [0, top_k] at each node.  Every later pass spreads
   them over [g_k - w_k, g_k + w_k] within [0, top_k] around the previous optimum g, and adds g
   itself (so a pass on the same grid never does worse than the last) and top_k.  The half-width w
   shrinks by `shrink` per pass, and grows by 1 / shrink at nodes whose optimum sat on its band's
   edge.
3. **Grids.**  The passes climb the grids grid // d for d in `grid_schedule`, at most PER_GRID
   passes on each coarse grid (fewer once a pass changes the cost by less than `tol`).  A coarse
   grid is a subset of the final grid's nodes (breakpoints kept); the previous optimum carries over
   with s'^2 linear in s, which is the same motion.  A coarse pass checks its transitions at the
   final grid's nodes inside each coarse segment; the final grid's passes at INTERIOR_POINTS per
   segment, the check of every DP here, so the answer needs no repair.

4. **Refinement** (`idp_refine`, since the refine parameters came in; `refine = 0` is the solver
   as it was).  On the final grid the time lost to constant s'' sits in a few segments (the starts
   from and stops at rest, the switches between limits); idp halves the segments that carry most
   of the loss the last grid change revealed, and runs band passes on the split grid, for at most
   `refine` rounds, stopping once a grid change moved the cost by less than `refine_tol`.  The
   answer's grid (Solution.s) is the last split grid, `info["final_segments"]` its size.  At
   kappa = 1 this is what brings idp from 0.1-0.3 % to under 0.1 % of the best known optimum.

The passes on the final grid stop after one whose cost changed by less than `tol` (relative), or
after `passes` passes (the last always on the final grid).  Any J(kappa): the Bellman sweep is
core.py's.

Parameters (defaults): grid 400 (the final grid's segments before refinement), nv 12 (levels per
node besides the guide and the top), passes 16, shrink 0.3, grid_schedule (8, 4, 2, 1), tol 1e-4,
refine 4 (rounds; new, the solver before it had none), refine_tol 2e-4 (relative), guide "band"
("ra": at kappa = 1 ra-certified's profile seeds the final grid, solvers.dp.idp_guide).
"""

from __future__ import annotations

import time

import numba
import numpy as np

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.dp.core import bellman
from solvers.dp.idp_guide import seed as guide_seed
from solvers.dp.idp_refine import refine as refine_grid
from solvers.dp.interior import interior_rows
from solvers.problem import Problem, Solution

SCAN = 32  # feasibility probes before the bisection, when the top and rest both fail


@numba.njit(cache=True)
def _clip(coef, const, h, lo, hi):  # pragma: no cover -- compiled
    """[lo, hi] intersected with {x : |coef x + const| <= h}."""
    if coef > 0.0:
        return max(lo, (-h - const) / coef), min(hi, (h - const) / coef)
    if coef < 0.0:
        return max(lo, (h - const) / coef), min(hi, (-h - const) / coef)
    if const > h or const < -h:
        return 1.0, 0.0  # empty
    return lo, hi


@numba.njit(cache=True)
def _other_fits(k, t, forward, rows, inside, ds, lo, hi):  # pragma: no cover -- compiled
    """Whether segment k admits a squared speed x at its other end within [lo, hi] when one end's
    squared speed is t (the start's when not `forward`, else the end's).  Every limit is linear in x
    for a fixed t: the rows at both nodes, and at the interior points theta the rows and the
    velocity limit, with the squared speed b0 + theta (b1 - b0) there (constant s'')."""
    a0, b0, c0, a1, b1, c1, h = rows
    theta, ai, bi, ci, hi_, vb = inside
    inv = 0.5 / ds
    for r in range(h.shape[0]):
        if forward:  # x = b at the start, a = (t - x) inv
            lo, hi = _clip(b0[k, r] - a0[k, r] * inv, a0[k, r] * inv * t + c0[k, r], h[r], lo, hi)
            lo, hi = _clip(-a1[k + 1, r] * inv,
                           a1[k + 1, r] * inv * t + b1[k + 1, r] * t + c1[k + 1, r], h[r], lo, hi)
        else:  # x = b at the end, a = (x - t) inv
            lo, hi = _clip(a0[k, r] * inv, -a0[k, r] * inv * t + b0[k, r] * t + c0[k, r], h[r],
                           lo, hi)
            lo, hi = _clip(a1[k + 1, r] * inv + b1[k + 1, r], -a1[k + 1, r] * inv * t + c1[k + 1, r],
                           h[r], lo, hi)
        if lo > hi:
            return False
    for m in range(theta.shape[1]):
        th = theta[k, m]
        # b(theta) = wx x + wt t; the velocity limit b(theta) <= vb bounds x from above
        wx, wt = (1.0 - th, th) if forward else (th, 1.0 - th)
        if wx > 0.0:
            hi = min(hi, (vb[k, m] - wt * t) / wx)
        elif wt * t > vb[k, m]:
            return False
        sa = -inv if forward else inv  # a = sa (x - t)
        for r in range(hi_.shape[0]):
            lo, hi = _clip(ai[k, m, r] * sa + bi[k, m, r] * wx,
                           -ai[k, m, r] * sa * t + bi[k, m, r] * wt * t + ci[k, m, r], hi_[r], lo, hi)
        if lo > hi:
            return False
    return lo <= hi


@numba.njit(cache=True)
def _largest(k, cap, forward, rows, inside, ds, lo, hi):  # pragma: no cover -- compiled
    """The largest t in [0, cap] for which `_other_fits` with the other end in [lo, hi]; -1 when
    none.  The feasible t form an interval (the projection of a convex polygon), so a scan finds a
    feasible t and bisection the interval's upper end to 1e-12 of cap."""
    if _other_fits(k, cap, forward, rows, inside, ds, lo, hi):
        return cap
    low = -1.0
    for i in range(SCAN + 1):  # 0 first (rest is feasible almost always), then from the top down
        t = 0.0 if i == 0 else cap * (SCAN - i) / SCAN
        if _other_fits(k, t, forward, rows, inside, ds, lo, hi):
            low = t
            break
    if low < 0.0:
        return -1.0
    up = cap if low == 0.0 else min(cap, low + cap / SCAN)
    while up - low > 1e-12 * cap:
        mid = 0.5 * (low + up)
        if _other_fits(k, mid, forward, rows, inside, ds, lo, hi):
            low = mid
        else:
            up = mid
    return low


@numba.njit(cache=True)
def _reach(rows, inside, ds, cap, b0, bN):  # pragma: no cover -- compiled
    """Per node, the largest squared speed on a profile from b_0 to b_N (the squared boundary
    speeds) with constant s'' per segment that keeps every limit at the nodes and the interior
    points: backward controllability from b_N, then forward reachability from b_0 within it.
    cap: the velocity-limit curve squared.  Returns (N+1,), -1 where nothing fits."""
    N = ds.shape[0]
    bc = np.empty(N + 1)
    bc[N] = bN
    for k in range(N - 1, -1, -1):  # the end's other node is b_N exactly, the others [0, bc]
        lo = bN if k == N - 1 else 0.0
        bc[k] = -1.0 if bc[k + 1] < 0.0 else _largest(k, cap[k], False, rows, inside, ds[k], lo,
                                                      bc[k + 1])
    top = np.empty(N + 1)
    top[0] = b0 if bc[0] >= b0 else -1.0
    for k in range(N):
        if top[k] < 0.0 or bc[k + 1] < 0.0:
            top[k + 1] = -1.0
        else:  # the other end (the start) anywhere in [0, top_k]: a superset, so a safe bound
            top[k + 1] = _largest(k, bc[k + 1], True, rows, inside, ds[k], b0 if k == 0 else 0.0,
                                  top[k])
    return top


def reachable_top(problem: Problem, dyn: PathDynamics, inside) -> np.ndarray:
    """The band's top at every node of `dyn` (path speed s', (N+1,)): no profile between the
    problem's boundary speeds with constant s'' per segment that meets the limit rows at the nodes
    and at the interior points `inside` (as `core.interior_rows` gives them) is faster there.
    Where the bound finds no profile at all (a limit broken at rest), the velocity-limit curve
    instead."""
    rows = problem.limit_rows(dyn)
    e = rows.end
    vlc = problem.speed_limit(dyn)
    cap = np.where(np.isfinite(vlc), vlc, VLC_CAP) ** 2
    pick = np.ascontiguousarray
    top2 = _reach(tuple(pick(x, dtype=float) for x in (rows.a, rows.b, rows.c, e.a, e.b, e.c, rows.h)),
                  tuple(inside), np.diff(dyn.s), cap, float(problem.sd_start) ** 2,
                  float(problem.sd_end) ** 2)
    if np.any(top2 < 0):
        return np.sqrt(cap)
    return np.sqrt(top2)


VLC_CAP = 1e3  # path speed (1/s) where no joint moves and no limit binds s' (never on a real path)


def subgrid(dyn: PathDynamics, n: int, keep: np.ndarray) -> np.ndarray:
    """Indices of about n + 1 of dyn's nodes, spread evenly, both ends and the nodes `keep` (the
    path's breakpoints, where its curvature jumps) included."""
    N = len(dyn.s) - 1
    idx = np.rint(np.linspace(0, N, min(n, N) + 1)).astype(int)
    for k in keep:  # the nearest coarse node moves onto the breakpoint, as Problem.grid does
        j = int(np.clip(np.abs(idx - k).argmin(), 1, len(idx) - 2)) if len(idx) > 2 else 0
        if 0 < j < len(idx) - 1:
            idx[j] = k
    return np.unique(idx)


def restrict(dyn: PathDynamics, idx: np.ndarray) -> PathDynamics:
    """The path dynamics at the nodes idx (left limits kept)."""
    fields = {k: v[idx] for k, v in dyn.__dict__.items() if k != "left" and v is not None}
    return PathDynamics(**fields, left=None if dyn.left is None else restrict(dyn.left, idx))


def between_nodes(problem: Problem, dyn: PathDynamics, idx: np.ndarray, joints: np.ndarray):
    """The interior check of a coarse grid idx: the fine nodes inside each coarse segment, in the
    form of `core.interior_rows` (a segment with fewer inner nodes repeats its start node,
    which the sweep checks anyway)."""
    inner = np.diff(idx) - 1
    M = int(inner.max())
    pos = idx[:-1, None] + np.minimum(np.arange(1, M + 1)[None, :], inner[:, None] + 1)
    pos = np.where(np.arange(1, M + 1)[None, :] <= inner[:, None], pos, idx[:-1, None])
    s = dyn.s
    theta = (s[pos] - s[idx[:-1], None]) / (s[idx[1:]] - s[idx[:-1]])[:, None]
    rows = problem.limit_rows(dyn)
    sel = np.flatnonzero(np.isin(np.asarray(rows.joint, dtype=int), joints))
    pick = np.ascontiguousarray
    vb = problem.speed_limit(dyn)[pos] ** 2 * (1 + 1e-12)
    return (pick(theta), *(pick(x[:, sel][pos]) for x in (rows.a, rows.b, rows.c)),
            pick(rows.h[sel], dtype=float), pick(vb))


def grid_context(problem: Problem, dyn: PathDynamics, n: int, keep: np.ndarray,
                 joints: np.ndarray, clock: dict):
    """The grid of about n segments among dyn's nodes: (idx, its dynamics, the band's top, its
    interior check, its velocity bound per node); the final grid is checked at INTERIOR_POINTS per
    segment, a coarse one at the final grid's nodes inside each segment."""
    N = len(dyn.s) - 1
    t0 = time.perf_counter()
    idx = subgrid(dyn, n, keep)
    d = dyn if len(idx) == N + 1 else restrict(dyn, idx)
    inside = (interior_rows(problem, d.s, joints, True) if len(idx) == N + 1
              else between_nodes(problem, dyn, idx, joints))
    t1 = time.perf_counter()
    top = reachable_top(problem, d, inside)
    clock["interior"] += t1 - t0
    clock["band"] += time.perf_counter() - t1
    return idx, d, top, inside, problem.speed_limit(d)[:, None] * (1 + 1e-12)


def band_levels(top, s, guide, s_prev, width, nv):
    """The levels at the nodes s: nv spread over [g_k - w_k, g_k + w_k] within [0, top_k], plus
    g_k, the previous optimum (so a pass on the same grid never loses it), and top_k (at kappa = 1
    the optimum rides the top on its arcs); without a guide (pass 0) nv over [0, top_k].  The guide
    and the width carry over from the grid s_prev (s'^2 linear in s: the same motion).
    Returns (levels, lo, hi, w), w None without a guide."""
    if guide is None:
        lo, hi, extra, w = np.zeros_like(top), top, [], None
    else:
        g = np.minimum(np.sqrt(np.interp(s, s_prev, guide**2)), top)
        w = np.minimum(np.interp(s, s_prev, width), 0.5 * top)
        lo, hi, extra = np.maximum(g - w, 0.0), np.minimum(g + w, top), [g, top]
    levels = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, nv)[None, :]
    return np.sort(np.column_stack([levels, *extra]), axis=1), lo, hi, w


def seeded(seed, top, s, n):
    """The guide, its grid and the band's half-width for a pass on a grid of n segments seeded by
    ra-certified's profile `seed` on the grid s: the width a grid change gives (REFINE_WIDTH)."""
    return np.minimum(seed, top), s, REFINE_WIDTH / n * top


# At most PER_GRID passes on each coarse grid of the schedule; on moving to a grid of n segments
# the band's half-width becomes REFINE_WIDTH / n of the top (measured on the four DELTA fixtures:
# with 1 and 2, kappa = 0.5 ends 0.2-0.3 % off on line at N = 800; with 4, under 0.1 %).
PER_GRID, REFINE_WIDTH = 3, 4.0


class Idp(Solver):
    name = "idp"
    family = "dp"
    description = "iterative DP: passes over a shrinking, reachability-bounded band, grid refined"
    supports = Supports(mixed_cost=True, final_time=False, boundary_speeds=True)
    # grid: the final grid's segments; nv: speed levels spread over each node's band (the previous
    # optimum and the top are added); passes: the most passes in all, the last on the final grid;
    # shrink: the band's half-width factor per pass; grid_schedule: the grids, as divisors of grid
    # (8, 4, 2, 1: 50, 100, 200, 400 for grid 400); tol: a grid is done after a pass that changed
    # the cost by less than this (relative), and the final grid ends the solve
    # refine: the most rounds of splitting after the final grid (0: the final grid is the answer's);
    # refine_tol: no further round once a grid change moved the cost by less than this (relative)
    params = {"grid": 400, "nv": 12, "passes": 16, "shrink": 0.3, "grid_schedule": (8, 4, 2, 1),
              "tol": 1e-4, "refine": 4, "refine_tol": 2e-4, "guide": "band"}
    bytes_per_node = 1.2e4  # the interior check at 8 points per segment (measured 8 kB/node)
    bytes_per_cell = 120

    @classmethod
    def work_estimate(cls, grid: int, nv: int | None = None) -> float:
        """Every pass may run on the final grid, with nv + 2 levels a node (the optimum and top)."""
        return float(cls.params["passes"]) * grid * ((nv or cls.params["nv"]) + 2) ** 2

    def check_params(self, params: dict) -> dict:
        full = super().check_params(params)
        if not isinstance(full["passes"], int | np.integer) or full["passes"] < 1:
            raise ValueError(f"idp: passes must be an integer >= 1, got {full['passes']!r}")
        if not 0 < float(full["shrink"]) <= 1:
            raise ValueError(f"idp: shrink must lie in (0, 1], got {full['shrink']!r}")
        if not float(full["tol"]) >= 0:
            raise ValueError(f"idp: tol must be >= 0, got {full['tol']!r}")
        if not isinstance(full["refine"], int | np.integer) or full["refine"] < 0:
            raise ValueError(f"idp: refine must be an integer >= 0, got {full['refine']!r}")
        if not float(full["refine_tol"]) >= 0:
            raise ValueError(f"idp: refine_tol must be >= 0, got {full['refine_tol']!r}")
        sched = tuple(full["grid_schedule"])  # the shared rules have parsed "8,4,2,1" already
        if not sched or any(not isinstance(d, int | np.integer) or d < 1 for d in sched) or \
                list(sched) != sorted(sched, reverse=True) or sched[-1] != 1:
            raise ValueError("idp: grid_schedule must be divisors of the grid, descending, ending "
                             f"in 1 (the final grid), got {full['grid_schedule']!r}")
        full["grid_schedule"] = sched
        return full

    def _solve(self, problem: Problem, dyn: PathDynamics, *, grid: int, nv: int, passes: int,
               shrink: float, grid_schedule: tuple, tol: float, refine: int = 0,
               refine_tol: float = 0.0, guide: str = "band") -> Solution:
        joints = np.arange(problem.robot.n_joints)
        N = len(dyn.s) - 1
        clock = {"band": 0.0, "interior": 0.0, "sweep": 0.0, "guide": 0.0}
        grids, history = {}, []  # per grid size: (idx, dyn, top, inside, vlc bound)
        keep = np.flatnonzero(np.isin(dyn.s, problem.path.breakpoints))

        def on(n):
            if n not in grids:
                grids[n] = grid_context(problem, dyn, n, keep, joints, clock)
            return grids[n]

        seed = guide_seed(problem, dyn, guide, clock)  # guide "ra": ra-certified's profile, or None
        # coarse: the last answer on a grid coarser than the final one (for the refinement)
        guide = width = s_prev = coarse = None
        widened, best, cost_prev = False, (np.inf, None), np.inf
        level, on_level = 0, 0  # the grid of the schedule in use, and passes run on it
        last = len(grid_schedule) - 1
        if seed is not None:  # one pass on the last coarse grid (for the refinement), then the final
            level = max(last - 1, 0) if refine > 0 else last
            guide, s_prev, width = seeded(seed, on(N)[2], dyn.s, max(2, N // grid_schedule[level]))
        for p in range(passes):
            if p == passes - 1 and level < last:  # the last pass runs on the final grid, always
                level = last
                if guide is not None:
                    width = np.full_like(width, REFINE_WIDTH / N) * np.interp(s_prev, dyn.s, on(N)[2])
            n_grid = max(2, N // grid_schedule[level])
            idx, d, top, inside, vlc = on(n_grid)
            s = d.s
            levels, lo, hi, w = band_levels(top, s, guide, s_prev, width, nv)
            valid = levels <= vlc
            n = len(s) - 1
            t0 = time.perf_counter()
            stats = {}
            cost, sd = bellman(problem, d, levels=levels, valid=valid, loop_joints=joints,
                               check="interior", inside=inside, stats=stats)
            clock["sweep"] += time.perf_counter() - t0
            history.append({"grid": n, "cost": cost, "transitions": stats["transitions"]})
            if sd is None:
                if guide is None:
                    break  # no profile even in the whole band
                if widened:
                    guide = None  # lost in a widened band too: start again over all of it
                else:
                    # too narrow around the guide: widen it (w is on this grid, the guide and
                    # its width on s_prev's, which differs right after a grid change)
                    widened, width = True, np.interp(s_prev, s, w) / shrink**2
                continue
            widened = False
            final = n == N
            if final and cost < best[0]:
                best = (cost, sd)
            if not final:
                coarse = (s, sd, cost)
            # the optimum on (or past) an edge of its band that is not a limit: too narrow there
            edge = ((sd <= lo) & (lo > 0)) | ((sd >= hi) & (hi < top))
            half = 0.5 * top if guide is None else w
            width = np.where(edge, half / shrink, half * shrink)
            on_level += 1
            settled = abs(cost_prev - cost) <= tol * cost
            cost_prev = cost
            guide, s_prev = sd, s
            if settled and final:
                break
            if not final and (settled or on_level >= (PER_GRID if seed is None else 1)):
                # a finer grid's levels must be closer together (a jump of one level costs an
                # acceleration ~ level spacing / ds): the band there is REFINE_WIDTH top / n wide
                level, on_level = level + 1, 0
                width = np.full_like(width, REFINE_WIDTH / (N // grid_schedule[level])) * top
                if seed is not None and level == last:  # the final grid from the exact guide
                    guide, s_prev, width = seeded(seed, on(N)[2], dyn.s, N)
        if best[1] is not None and refine > 0 and coarse is not None:
            state = (dyn, on(N)[3], best[1], best[0], *coarse)
            return self._answer(*refine_grid(
                problem, lambda d, ins: reachable_top(problem, d, ins), state, nv=nv, shrink=shrink,
                tol=tol, rounds=refine, refine_tol=refine_tol, width0=REFINE_WIDTH,
                history=history, clock=clock), history, clock)
        return self._answer(best[0], dyn.s, best[1], history, clock)

    def _answer(self, cost, s, sd, history, clock) -> Solution:
        info = {"passes": len(history), "history": history, "final_segments": len(s) - 1,
                **{f"{k}_ms": round(v * 1e3, 3) for k, v in clock.items()}}
        if sd is None:
            return Solution(self.name, "infeasible", message="no admissible path through the band",
                            info=info)
        return Solution(self.name, "optimal", s=s, sd=sd, claimed_cost=cost, info=info)
