"""DELTA paths with sharp joint-space features, for the robustness suite and the DP's interior check.

Each is designed in joint space, q(s) in closed form with q' and q'', and handed to the DELTA as the
plate path p(s) = FK(q(s)) (`JointDesignPath`): p' = J q' exactly (J = dp/dq, the robot's own
Jacobian), p'' = J q'' + (dJ/ds) q', the last term a central difference of J along q' (truncation
~1e-10 of it, far below any tolerance here).  The robot's inverse kinematics of p gives back q.

The sharp feature is a rounded reversal r(s) = sqrt((s - s0)^2 + eps^2): r' changes sign at s0 and
r'' = eps^2 / ((s - s0)^2 + eps^2)^1.5 peaks at 1 / eps over a width ~eps -- with the default eps
far narrower than a segment of a 400-segment grid, so a check at a few fixed points per segment can
miss the peak of the joint accelerations (and of every torque row's s'^2 coefficient) there.
s0 is put off the grids' nodes and off the DP's own interior fractions on purpose.
"""

from __future__ import annotations

import numpy as np

from paths.base import GeometricPath
from robots.delta import Delta

S0 = 0.50137  # between nodes 200 and 201 of a 400-segment grid, off their fixed interior points
EPS = 1e-4  # the reversal's rounding: a 25th of a 400-segment grid's segment
Q_MID = np.array([0.2477, 0.2477, 0.2477])  # DELTA joints (rad) at the plate (0, 0, -0.38) m


class JointDesignPath(GeometricPath):
    """The DELTA plate path p(s) = FK(q(s)) of a joint-space design q(s), q'(s), q''(s)."""

    space = "cartesian"

    def __init__(self, name: str, q, dq, ddq, robot: Delta | None = None):
        self.name, self._q, self._dq, self._ddq = name, q, dq, ddq
        self.robot = robot or Delta()

    def joints(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The design's q, q', q'' (N, 3) at s."""
        s = np.asarray(s, float)
        return self._q(s), self._dq(s), self._ddq(s)

    def evaluate(self, s):
        q, dq, ddq = self.joints(np.clip(np.asarray(s, float), 0.0, 1.0))
        J = self.robot.jacobian(q)
        speed = np.linalg.norm(dq, axis=1, keepdims=True)
        h = 1e-5 / np.maximum(speed, 1e-300)  # a step of 1e-5 rad along q'
        dJ = (self.robot.jacobian(q + h * dq) - self.robot.jacobian(q - h * dq)) / (2 * h[:, :, None])
        p = self.robot.forward_kinematics(q)
        return (p, np.einsum("nij,nj->ni", J, dq),
                np.einsum("nij,nj->ni", J, ddq) + np.einsum("nij,nj->ni", dJ, dq))


def _reversal(s, s0: float, eps: float):
    """r, r', r'' of r(s) = sqrt((s - s0)^2 + eps^2) - sqrt(s0^2 + eps^2) (r(0) = 0)."""
    x = s - s0
    rho = np.sqrt(x**2 + eps**2)
    return rho - np.hypot(s0, eps), x / rho, eps**2 / rho**3


def turning_point_path(s0: float = S0, eps: float = EPS) -> JointDesignPath:
    """Joint 1 reverses at s = s0 (q1' changes sign there, from -0.3 to +0.3 rad per unit s, its
    q1'' peaks at 0.3 / eps) while joints 2 and 3 move on at constant rates (+0.5 and -0.4 rad per
    unit s): the turning point of one joint among moving ones.  Rest to rest like every path."""
    v = np.array([0.0, 0.5, -0.4])
    D = np.array([0.3, 0.0, 0.0])

    def parts(s):
        r, dr, ddr = _reversal(np.asarray(s, float), s0, eps)
        return r[:, None], dr[:, None], ddr[:, None]

    def q(s):
        r = parts(s)[0]
        return Q_MID + np.outer(np.asarray(s, float) - s0, v) + r * D

    return JointDesignPath("turning-point", q, lambda s: v + parts(s)[1] * D,
                           lambda s: parts(s)[2] * D)


def cusp_path(s0: float = S0, eps: float = EPS) -> JointDesignPath:
    """Every joint reverses at s = s0 at once (q' = 0 there for all three: a cusp of the plate
    path, which runs back almost along the way it came): q = Q_MID + D r(s) + E (s - s0)^2 with
    D = (0.3, -0.2, 0.25) rad and a small E that makes the way out differ from the way in.  Each
    q_i'' peaks at |D_i| / eps at s0."""
    D = np.array([0.3, -0.2, 0.25])
    E = np.array([0.05, 0.1, -0.08])

    def q(s):
        s = np.asarray(s, float)
        return Q_MID + _reversal(s, s0, eps)[0][:, None] * D + np.outer((s - s0) ** 2, E)

    def dq(s):
        s = np.asarray(s, float)
        return _reversal(s, s0, eps)[1][:, None] * D + np.outer(2 * (s - s0), E)

    def ddq(s):
        s = np.asarray(s, float)
        return _reversal(s, s0, eps)[2][:, None] * D + 2 * E

    return JointDesignPath("cusp", q, dq, ddq)
