"""bobrow's phase plane on the grid: the rows at the nodes, the maximum-velocity curve as the
steps see it, and the extreme-s'' curves (`bobrow_kernels.curve`).

A profile of the segment law holds s'' constant across each segment, and the rows bind at both of
its nodes; so the largest x a profile can have at a node is not only the node's own MVC (some s''
keeps its rows) but also what a step to each neighbour allows, landing under the neighbour's
largest x.  `step_mvc` is that curve: the node MVC cut by both one-step LPs, repeated until it
settles.  A node MVC that rises faster between two nodes than any step can follow (a kink where
the binding pair of rows changes, a pinch between nodes) is cut to what a step reaches, so the
curves start from, and the envelope rides, values a profile can have.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.phase_plane import bobrow_kernels as K
from solvers.phase_plane.integration import max_x, rows_of, u_bounds
from solvers.problem import Problem

ROUNDS = 1  # passes of the one-step cut


class Plane:
    """The rows at the grid nodes, seen from a segment: the node it leaves (right-hand values)
    and the node it reaches (left-hand values at a path breakpoint)."""

    def __init__(self, problem: Problem, dyn: PathDynamics):
        self.s = dyn.s
        self.ds = np.ascontiguousarray(np.diff(dyn.s))
        self.R = tuple(np.ascontiguousarray(v, dtype=float) for v in rows_of(problem, dyn))
        self.L = tuple(np.ascontiguousarray(v, dtype=float) for v in rows_of(problem, dyn.end))
        a, b, c, h, xv = self.R
        aL, bL, cL, _, xvL = self.L
        self.h = h
        self.node_mvc = np.minimum(max_x(a, b, c, h, xv), max_x(aL, bL, cL, h, xvL))
        # the arrival rows of a step, u-coefficient a' +- 2 ds b' (x' = x +- 2 ds u)
        self.fwd_a = np.ascontiguousarray(aL[1:] + 2 * self.ds[:, None] * bL[1:])
        self.bwd_a = np.ascontiguousarray(a[:-1] - 2 * self.ds[:, None] * b[:-1])
        self.mvc = step_mvc(self, self.node_mvc)
        self._cuts = [self.mvc]
        self.seen = {True: np.full(len(self.s), np.inf), False: np.full(len(self.s), np.inf)}
        # (segment, row) where a row's s'' coefficient changes sign: a joint's turning point, a
        # dynamic singularity (a sign change of rounding noise, q' = 0 over a stretch, is none)
        noise = 1e-9 * np.abs(a).max(axis=0, initial=0.0)
        self.sign_change = (a[:-1] * aL[1:] < 0) & (np.abs(a[:-1]) > noise) & (np.abs(aL[1:]) > noise)
        seg = self.sign_change.any(axis=1)
        self.turning = np.zeros(len(self.s), bool)  # nodes next to one
        self.turning[:-1] |= seg
        self.turning[1:] |= seg

    def cut(self, depth: int) -> np.ndarray:
        """The MVC cut by `depth` more rounds of `step_mvc` (0: `mvc` itself)."""
        while len(self._cuts) <= depth:
            self._cuts.append(step_mvc(self, self._cuts[-1]))
        return self._cuts[depth]

    def forward(self, k, x):
        """u interval of the step k -> k + 1 from x (arrays), and the departure-only top."""
        a, b, c, h, _ = self.R
        aL, bL, cL, _, xvL = self.L
        lo, hi = u_bounds(a[k], b[k], c[k], h, x)
        top = hi
        lo2, hi2 = u_bounds(self.fwd_a[k], bL[k + 1], cL[k + 1], h, x)
        two = 2 * self.ds[k]
        lo = np.maximum(np.maximum(lo, lo2), -x / two)
        hi = np.minimum(np.minimum(hi, hi2), (xvL[k + 1] - x) / two)
        return lo, hi, top

    def backward(self, k, x):
        """u interval of the step k + 1 -> k from x at node k + 1, and the departure-only bottom."""
        a, b, c, h, xv = self.R
        aL, bL, cL, _, _ = self.L
        lo, hi = u_bounds(aL[k + 1], bL[k + 1], cL[k + 1], h, x)
        bottom = lo
        lo2, hi2 = u_bounds(self.bwd_a[k], b[k], c[k], h, x)
        two = 2 * self.ds[k]
        lo = np.maximum(np.maximum(lo, lo2), (x - xv[k]) / two)
        hi = np.minimum(np.minimum(hi, hi2), x / two)
        return lo, hi, bottom

    def curve(self, k0: int, x0: float, forward: bool, budget: list,
              from_mvc: bool = True) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """The pieces of one extreme-s'' curve from (k0, x0): (first node, x at its nodes in
        increasing node order, where a step onto the MVC would have landed or nan).  from_mvc:
        a switching point's curve, which ends if its first step is not monotone
        (`bobrow_kernels`), unless it starts next to a turning point, where a row's a changes
        sign: there Pham's curves through the singularity go on the same way."""
        n_max = len(self.s) + 1
        node, val, ext = np.empty(n_max, np.int64), np.empty(n_max), np.empty(n_max)
        a, b, c, h, xv = self.R
        aL, bL, cL, _, xvL = self.L
        n, budget[0] = K.curve(int(k0), float(x0), bool(forward), a, b, c, aL, bL, cL, h, xv, xvL,
                               self.ds, self.fwd_a, self.bwd_a, self.mvc,
                               bool(from_mvc and not self.turning[k0]),
                               int(budget[0]), node, val, ext, self.seen[bool(forward)])
        if forward:
            return [(int(k0), val[:n].copy(), ext[:n].copy())]
        return [(int(node[n - 1]), val[:n][::-1].copy(), ext[:n][::-1].copy())]


def _step_x(P: Plane, m: np.ndarray, forward: bool) -> np.ndarray:
    """Per segment, the largest x at its start node (forward) or end node (backward) from which
    one step of constant s'' keeps every row at both ends and lands at or under the other node's
    m: a 2-D LP in (x, s''), solved exactly by `max_x`."""
    a, b, c, h, xv = P.R
    aL, bL, cL, _, xvL = P.L
    n = len(P.ds)
    hh = np.broadcast_to(h, (n, len(h)))
    top = (np.minimum(m[1:], xvL[1:]) if forward else np.minimum(m[:-1], xv[:-1]))[:, None]
    # the far node's 0 <= x +- 2 ds u <= top as one more row (none where nothing bounds it)
    two = np.where(np.isfinite(top), 2 * P.ds[:, None], 0.0) * (1 if forward else -1)
    top = np.where(np.isfinite(top), top, 1.0)
    if forward:  # unknowns x_k, u_k
        A, B = np.hstack([a[:-1], P.fwd_a, two]), np.hstack([b[:-1], bL[1:], np.ones((n, 1))])
        C = np.hstack([c[:-1], cL[1:], -top / 2])
        return max_x(A, B, C, np.hstack([hh, hh, top / 2]), np.minimum(xv[:-1], m[:-1]))
    A, B = np.hstack([aL[1:], P.bwd_a, two]), np.hstack([bL[1:], b[:-1], np.ones((n, 1))])
    C = np.hstack([cL[1:], c[:-1], -top / 2])  # unknowns x_{k+1}, u_k
    return max_x(A, B, C, np.hstack([hh, hh, top / 2]), np.minimum(xvL[1:], m[1:]))


def step_mvc(P: Plane, m: np.ndarray) -> np.ndarray:
    """m cut to what the steps allow: the largest x at a node from which a step to each
    neighbour exists that lands under the neighbour's m, the cut repeated ROUNDS times."""
    m = m.copy()
    for _ in range(ROUNDS):
        new = m.copy()
        new[:-1] = np.minimum(new[:-1], _step_x(P, m, True))
        new[1:] = np.minimum(new[1:], _step_x(P, m, False))
        new = np.where(np.isnan(new), m, new)
        done = np.array_equal(new, m)
        m = new
        if done:
            break
    return m
