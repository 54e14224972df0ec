"""Joint-space paths built to stress a time-law solver, each with a motion whose optimum is known.

Every path here is q(s) = q0 + dq * r(s) for a scalar profile r, possibly with a second joint on its
own profile, and is C-infinity (c3 = True).  With one shared profile the joints move along a
straight line in joint space, so on a robot with only velocity and acceleration limits the
minimum time follows in closed form from the path-space limits V = min_j v_j / |dq_j| and
A = min_j a_j / |dq_j| (`trapezoid_time`).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

from paths.base import GeometricPath


class ProfilePath(GeometricPath):
    """q(s) = q0 + sum_k dq_k r_k(s): each r_k a polynomial in s (numpy coefficients, highest
    first), its derivatives exact."""

    space = "joint"
    c3 = True

    def __init__(self, name: str, q0, terms: list[tuple[np.ndarray, np.ndarray]]):
        self.name, self.q0 = name, np.asarray(q0, float)
        self.terms = [(np.asarray(dq, float), np.poly1d(coef)) for dq, coef in terms]

    def _derivative(self, s, order: int) -> np.ndarray:
        s = np.asarray(s, float)
        out = np.zeros((len(s), len(self.q0))) + (self.q0 if order == 0 else 0.0)
        for dq, r in self.terms:
            out += np.outer(r.deriv(order)(s) if order else r(s), dq)
        return out

    def evaluate(self, s):
        s = np.clip(np.asarray(s, float), 0, 1)
        return tuple(self._derivative(s, k) for k in range(3))

    def third(self, s):
        return self._derivative(np.clip(np.asarray(s, float), 0, 1), 3)

    def pieces(self):
        """One polynomial piece on [0, 1]: q0 + sum_k dq_k r_k(s), coefficients highest first."""
        deg = max([r.order for _, r in self.terms], default=0)
        c = np.zeros((deg + 1, 1, len(self.q0)))
        c[-1, 0] = self.q0
        for dq, r in self.terms:
            c[deg - r.order:, 0] += np.outer(r.coeffs, dq)
        return PPoly(c, [0.0, 1.0])


def straight(name: str, dq) -> ProfilePath:
    """From 0 to dq along a straight line, r(s) = s."""
    dq = np.atleast_1d(np.asarray(dq, float))
    return ProfilePath(name, np.zeros_like(dq), [(dq, [1.0, 0.0])])


def out_and_back(name: str, dq) -> ProfilePath:
    """A cusp: out to dq at s = 1/2 and back along the same line, r(s) = 4 s (1 - s).  Every joint
    reverses at once, where q'(1/2) = 0: the velocity limits allow any s' there, only the
    acceleration q'' s'^2 bounds it."""
    dq = np.atleast_1d(np.asarray(dq, float))
    return ProfilePath(name, np.zeros_like(dq), [(dq, [-4.0, 4.0, 0.0])])


def turning_point(name: str, forward: float, reverse: float) -> ProfilePath:
    """Joint 1 moves on (r = s) while joint 2 goes out and back (r = 4 s (1 - s)): joint 2
    reverses at s = 1/2 while joint 1 keeps moving."""
    return ProfilePath(name, np.zeros(2), [(np.array([forward, 0.0]), [1.0, 0.0]),
                                           (np.array([0.0, reverse]), [-4.0, 4.0, 0.0])])


def trapezoid_time(distance: float, v: float, a: float) -> float:
    """Minimum time to move `distance` from rest to rest at speed <= v and |acceleration| <= a:
    the trapezoid when it reaches v, the triangle when it does not."""
    if distance >= v * v / a:
        return distance / v + v / a
    return 2.0 * float(np.sqrt(distance / a))


def line_limits(dq, vmax, amax) -> tuple[float, float]:
    """The path-space limits (V, A) of a straight joint-space line 0 -> dq, r(s) = s."""
    dq = np.abs(np.atleast_1d(np.asarray(dq, float)))
    moving = dq > 0
    return (float(np.min(np.broadcast_to(vmax, dq.shape)[moving] / dq[moving])),
            float(np.min(np.broadcast_to(amax, dq.shape)[moving] / dq[moving])))


def double_s_time(distance: float, v: float, a: float, j: float, v0: float = 0.0,
                  v1: float = 0.0) -> float:
    """Minimum time to move `distance` > 0 from speed v0 to v1 (accelerations 0 at both ends)
    under |speed| <= v, |acceleration| <= a, |jerk| <= j: the double-S of Biagiotti & Melchiorri
    (2008) sec. 3.4, in its closed-form cases -- v reached, or v not reached with a reached in both
    phases, or (from rest to rest) neither reached; B&M iterate on a reduced a for the rest, and
    those cases raise ValueError."""
    def ramp(dv):  # the time of the fastest speed change by dv >= 0
        return 2 * np.sqrt(dv / j) if dv * j < a * a else a / j + dv / a
    Ta, Td = ramp(v - v0), ramp(v - v1)
    Tv = distance / v - Ta / 2 * (1 + v0 / v) - Td / 2 * (1 + v1 / v)
    if Tv >= 0:
        return Ta + Tv + Td
    Tj = a / j
    delta = a**4 / j**2 + 2 * (v0**2 + v1**2) + a * (4 * distance - 2 * a / j * (v0 + v1))
    Ta = (a * a / j - 2 * v0 + np.sqrt(delta)) / (2 * a)
    Td = (a * a / j - 2 * v1 + np.sqrt(delta)) / (2 * a)
    if Ta >= 2 * Tj and Td >= 2 * Tj:
        return float(Ta + Td)
    if v0 == 0 and v1 == 0:  # neither v nor a reached: four jerk pulses of T / 4
        return float(4 * (distance / (2 * j)) ** (1 / 3))
    raise ValueError("the double-S reaches neither v nor a: B&M iterate, no closed form")
