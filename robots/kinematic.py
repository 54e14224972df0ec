"""A robot of n joints with no dynamics: the path is given in joint space and only kinematic limits
(joint velocity and acceleration) apply.  This is what copp's random-spline benchmark is."""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics, Robot, UnreachableError


class Kinematic(Robot):
    name = "kinematic"
    space = "joint"
    has_dynamics = False
    default_tau_max = None
    default_vmax = 1.0  # rad/s, a placeholder: a kinematic problem names its own limits

    def __init__(self, n_joints: int = 7):
        if not (isinstance(n_joints, int | np.integer) and n_joints >= 1):
            raise ValueError(f"a kinematic robot needs at least 1 joint, got {n_joints!r}")
        self.n_joints = int(n_joints)

    def inverse_kinematics(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, float)
        if p.ndim != 2 or p.shape[1] != self.n_joints:
            raise ValueError(f"{self.name}: expected joint vectors of {self.n_joints}, got shape {p.shape}")
        bad = np.flatnonzero(~np.isfinite(p).all(axis=1))
        if bad.size:
            raise UnreachableError("joint values are not finite", int(bad[0]), p[bad[0]])
        return p

    def path_dynamics(self, p, dp, ddp, s=None, dddp=None) -> PathDynamics:
        q = self.inverse_kinematics(p)
        zero = np.zeros_like(q)
        return PathDynamics(s=np.asarray(s if s is not None else np.arange(len(q)), float), q=q,
                            dq=np.asarray(dp, float), ddq=np.asarray(ddp, float), m=zero, c=zero,
                            g=zero, dddq=None if dddp is None else np.asarray(dddp, float))

    def describe(self) -> str:
        return f"kinematic: {self.n_joints} joints, no dynamics (joint-space paths; velocity and " \
               "acceleration limits)"
