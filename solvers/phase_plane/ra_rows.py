"""ra-certified's stage half-planes, assembled in one compiled pass (numba), and their labels.

Each limit row at a point is r = alpha u + beta x + gamma over its half-width, with chord margins
m = m_alpha |u| + m_beta x + m_gamma (solvers.chord_bound); each side of it is two half-planes
(u >= 0, u <= 0) where there are margins, one where there are none.  A joint velocity at a point
is w (x + g u) <= 1 with its margins the same way.  Column order: for the upper, then the lower
side of the rows, per sign of u, the points j and rows i (j major); then the velocities per sign,
points j and joints i; last, s'^2 >= 0 at the segment's far end (`Labels` names each column).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def assemble(al, be, ga, vl, vb, margins, use, two_signs, ds, slack):
    """P, Q, R (N, m) of the half-planes P x + Q u <= R: al, be, ga (N, J, r) the rows'
    coefficients on u, x and the constant, vl, vb (N, J, n) the velocities' on u and x, margins
    (mal, mbe, mga, mvl, mvb) of the same shapes, use (N, J) (False: padding, a row 0 x + 0 u <= 1),
    slack added to every R (a state on a limit is allowed, rounding included)."""
    mal, mbe, mga, mvl, mvb = margins
    N, J, r = al.shape
    n = vl.shape[2]
    ns = 2 if two_signs else 1
    m = 2 * ns * J * r + ns * J * n + 1
    P, Q, R = np.zeros((N, m)), np.zeros((N, m)), np.ones((N, m))
    for t in range(N):
        for si in range(2):
            side = 1.0 if si == 0 else -1.0
            for gi in range(ns):
                sg = 1.0 if gi == 0 else -1.0
                base = (si * ns + gi) * J * r
                for j in range(J):
                    if not use[t, j]:
                        continue
                    for i in range(r):
                        c = base + j * r + i
                        P[t, c] = side * be[t, j, i] + mbe[t, j, i]
                        Q[t, c] = side * al[t, j, i] + sg * mal[t, j, i]
                        R[t, c] = 1.0 - side * ga[t, j, i] - mga[t, j, i] + slack
        for gi in range(ns):
            sg = 1.0 if gi == 0 else -1.0
            base = 2 * ns * J * r + gi * J * n
            for j in range(J):
                if not use[t, j]:
                    continue
                for i in range(n):
                    c = base + j * n + i
                    P[t, c] = vb[t, j, i] + mvb[t, j, i]
                    Q[t, c] = vl[t, j, i] + sg * mvl[t, j, i]
                    R[t, c] = 1.0 + slack
        P[t, m - 1], Q[t, m - 1], R[t, m - 1] = -1.0, -2 * ds[t], 0.0
    return P, Q, R


class Labels:
    """What column c of `assemble`'s rows is: (kind, side, point j, row or joint index)."""

    def __init__(self, J: int, r: int, n: int, two_signs: bool):
        self.J, self.r, self.n, self.ns = J, r, n, 2 if two_signs else 1

    def __len__(self) -> int:
        return 2 * self.ns * self.J * self.r + self.ns * self.J * self.n + 1

    def __getitem__(self, c: int):
        if not 0 <= c < len(self):
            raise IndexError(c)
        J, r, n, ns = self.J, self.r, self.n, self.ns
        if c < 2 * ns * J * r:
            block, rest = divmod(c, J * r)
            return ("row", 1.0 if block < ns else -1.0, rest // r, rest % r)
        c -= 2 * ns * J * r
        if c < ns * J * n:
            rest = c % (J * n)
            return ("velocity", 1.0, rest // n, rest % n)
        return ("rest", 1.0, J - 1, 0)
