"""A geometric path: s in [0, 1] -> plate position (m), with exact first and second derivatives,
and the third where the path has one (`third`, for jerk limits)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from scipy.interpolate import PPoly


class GeometricPath(ABC):
    name: str = "path"
    # "cartesian": p(s) is the plate position (N, 3), through the robot's inverse kinematics;
    # "joint": p(s) is q(s) itself (N, n), for a robot that takes joint-space paths
    space: str = "cartesian"
    # interior s values where p'' jumps (C1 joins); solvers put grid nodes there
    breakpoints: tuple[float, ...] = ()
    # True when p''' exists and is continuous on [0, 1] (C3): only then is a joint jerk defined
    # everywhere, so only then may a problem state jerk limits (a cubic spline is C2: its p''' is
    # piecewise constant and jumps at every knot)
    c3: bool = False

    @abstractmethod
    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p(s), p'(s), p''(s), each (N, 3) -- or (N, n) in joint space -- for s (N,) in [0, 1]."""

    def third(self, s: np.ndarray) -> np.ndarray | None:
        """p'''(s), shaped like `evaluate`'s arrays; None where the path does not provide it."""
        return None

    def pieces(self):
        """p(s) as a scipy PPoly (breaks, coefficients per piece) when the path is piecewise
        polynomial -- the same polynomials, so evaluating it is exact up to rounding -- else None."""
        return None

    def __call__(self, s) -> np.ndarray:
        return self.evaluate(np.atleast_1d(np.asarray(s, float)))[0]

    def length(self, n: int = 4001) -> float:
        s = np.linspace(0, 1, n)
        return float(np.linalg.norm(np.diff(self(s), axis=0), axis=1).sum())

    def fingerprint(self, n: int = 257) -> bytes:
        """Bytes that change when the geometry changes (cache keys)."""
        p, dp, ddp = self.evaluate(np.linspace(0, 1, n))
        return np.round(np.concatenate([p, dp, ddp]), 12).tobytes()


class FunctionPath(GeometricPath):
    """A path given by vectorised callables p, p', p'' and optionally p''' (then it is C3)."""

    def __init__(self, name, p, dp, ddp, dddp=None):
        self.name, self._f, self._f3 = name, (p, dp, ddp), dddp
        self.c3 = dddp is not None

    def evaluate(self, s):
        s = np.asarray(s, float)
        return tuple(np.broadcast_to(f(s), (len(s), 3)).astype(float) for f in self._f)

    def third(self, s):
        if self._f3 is None:
            return None
        s = np.asarray(s, float)
        return np.broadcast_to(self._f3(s), (len(s), 3)).astype(float)


def spline_pieces(spline):
    """A scipy spline (a BSpline, or a PPoly such as CubicSpline) as a PPoly: on each knot interval
    the Taylor coefficients of the spline at its left knot (derivatives of the piece itself, the
    spline being right-continuous there), so it is the same piecewise polynomial.  scipy's own
    PPoly.from_spline takes only scalar-valued splines."""
    if isinstance(spline, PPoly):
        return spline
    k, t = spline.k, spline.t
    x = np.unique(t[k:len(t) - k])
    c = np.stack([spline(x[:-1], k - m) / math.factorial(k - m) for m in range(k + 1)])
    return PPoly(c, x, extrapolate=True)
