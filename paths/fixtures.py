"""The named DELTA path fixtures (issue 2).  All rest-to-rest, s in [0, 1]."""

from __future__ import annotations

import numpy as np

from paths.base import FunctionPath, GeometricPath


def line() -> GeometricPath:
    a, b = np.array([-0.10, -0.05, -0.40]), np.array([0.10, 0.08, -0.33])
    return FunctionPath("line", lambda s: a + np.outer(s, b - a),
                        lambda s: np.tile(b - a, (len(s), 1)),
                        lambda s: np.zeros((len(s), 3)), lambda s: np.zeros((len(s), 3)))


def arch() -> GeometricPath:
    """Pick-and-place gate, the paper's Example 1 kind."""
    x0, x1, y0, y1 = -0.12, 0.12, -0.04, 0.06
    h, z0 = 0.06, -0.40

    def p(s):
        return np.stack([x0 + (x1 - x0) * s, y0 + (y1 - y0) * s, z0 + h * np.sin(np.pi * s)], 1)

    def dp(s):
        return np.stack([np.full_like(s, x1 - x0), np.full_like(s, y1 - y0),
                         h * np.pi * np.cos(np.pi * s)], 1)

    def ddp(s):
        z = np.zeros_like(s)
        return np.stack([z, z, -h * np.pi**2 * np.sin(np.pi * s)], 1)

    def dddp(s):
        z = np.zeros_like(s)
        return np.stack([z, z, -h * np.pi**3 * np.cos(np.pi * s)], 1)

    return FunctionPath("arch", p, dp, ddp, dddp)


def spring() -> GeometricPath:
    """The paper's Example 2: a 3D spring, two turns of radius 5 cm rising 6 cm."""
    r, w = 0.05, 4 * np.pi

    def p(s):
        return np.stack([r * np.cos(w * s), r * np.sin(w * s), -0.38 + 0.06 * s], 1)

    def dp(s):
        return np.stack([-r * w * np.sin(w * s), r * w * np.cos(w * s), np.full_like(s, 0.06)], 1)

    def ddp(s):
        return np.stack([-r * w**2 * np.cos(w * s), -r * w**2 * np.sin(w * s), np.zeros_like(s)], 1)

    def dddp(s):
        return np.stack([r * w**3 * np.sin(w * s), -r * w**3 * np.cos(w * s), np.zeros_like(s)], 1)

    return FunctionPath("spring", p, dp, ddp, dddp)


class PiecewisePath(GeometricPath):
    """Lines and circular arcs in a plane, parametrised proportional to arc length."""

    def __init__(self, name: str, pieces: list[tuple]):
        # piece: ("line", start(3), end(3)) or ("arc", centre(3), radius, u(3), v(3), a0, a1):
        # point = centre + radius (cos t u + sin t v), t from a0 to a1
        # `parts`, not `pieces`: GeometricPath.pieces() is the path's polynomial form (None here:
        # arcs are not polynomials in s), and an attribute of that name hid the method
        self.name, self.parts = name, pieces
        lengths = []
        for pc in pieces:
            if pc[0] == "line":
                lengths.append(np.linalg.norm(np.asarray(pc[2]) - pc[1]))
            else:
                lengths.append(pc[2] * abs(pc[6] - pc[5]))
        self.total = float(sum(lengths))
        self.breaks = np.concatenate([[0.0], np.cumsum(lengths) / self.total])
        self.breakpoints = tuple(float(b) for b in self.breaks[1:-1])

    def evaluate(self, s):
        return self._eval(s)[:3]

    def third(self, s):
        """Zero on lines, constant magnitude on arcs; the path is only C1 (p'' jumps at the
        joins), so `c3` stays False and no jerk limit applies to it."""
        return self._eval(s)[3]

    def _eval(self, s):
        s = np.clip(np.asarray(s, float), 0, 1)
        k = np.clip(np.searchsorted(self.breaks, s, side="right") - 1, 0, len(self.parts) - 1)
        p, dp, ddp, d3p = (np.zeros((len(s), 3)) for _ in range(4))
        L = self.total
        for i, pc in enumerate(self.parts):
            sel = k == i
            if not sel.any():
                continue
            ls = (s[sel] - self.breaks[i]) * L  # arc length into this piece
            if pc[0] == "line":
                a, b = np.asarray(pc[1], float), np.asarray(pc[2], float)
                t = (b - a) / np.linalg.norm(b - a)
                p[sel] = a + np.outer(ls, t)
                dp[sel] = L * t
            else:
                c, R, u, v, a0, a1 = pc[1:]
                c, u, v = (np.asarray(x, float) for x in (c, u, v))
                sgn = np.sign(a1 - a0)
                t = a0 + sgn * ls / R
                ct, st = np.cos(t)[:, None], np.sin(t)[:, None]
                p[sel] = c + R * (ct * u + st * v)
                dp[sel] = L * sgn * (-st * u + ct * v)
                ddp[sel] = -(L**2) / R * (ct * u + st * v)
                d3p[sel] = -(L**3) * sgn / R**2 * (-st * u + ct * v)
        return p, dp, ddp, d3p


def adept() -> GeometricPath:
    """Adept cycle one way: up 25 mm, across 305 mm, down 25 mm, corners blended (r = 10 mm)."""
    x0, x1, z0, h, R = -0.1525, 0.1525, -0.40, 0.025, 0.010
    ex, ez = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    top = z0 + h
    pieces = [
        ("line", np.array([x0, 0, z0]), np.array([x0, 0, top - R])),
        ("arc", np.array([x0 + R, 0, top - R]), R, ex, ez, np.pi, np.pi / 2),
        ("line", np.array([x0 + R, 0, top]), np.array([x1 - R, 0, top])),
        ("arc", np.array([x1 - R, 0, top - R]), R, ex, ez, np.pi / 2, 0.0),
        ("line", np.array([x1, 0, top - R]), np.array([x1, 0, z0])),
    ]
    return PiecewisePath("adept", pieces)


FIXTURES = {"line": line, "arch": arch, "spring": spring, "adept": adept}
FIXTURES_ROBOT = "delta"  # these are plate paths in the DELTA's workspace
