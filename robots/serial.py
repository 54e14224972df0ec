"""Serial arms from URDF through Pinocchio: the UR5 and the Panda of example-robot-data.

The model is built with `pin.buildModelFromUrdf` from the files the `example-robot-data` wheel
ships (under cmeel.prefix/share/example-robot-data/robots/); the Panda's two finger joints are
locked at their neutral position with `pin.buildReducedModel`.  Torque and velocity limits are the
URDF's (`model.effortLimit`, `model.velocityLimit`); the URDFs state no acceleration limits and none
are added.  Paths are given in joint space.

Path dynamics per node from three RNEA calls -- RNEA is affine in the acceleration and its velocity
part is quadratic, so with q_dot = q' s', q_ddot = q' s'' + q'' s'^2 exactly
    tau = m s'' + c s'^2 + g,  g = rnea(q, 0, 0),  m = rnea(q, 0, q') - g,  c = rnea(q, q', q'') - g.
Pinocchio's Python RNEA takes one configuration per call (about 2 us), so the grid is a loop; the
result `data.tau` is overwritten by the next call and copied each time.
"""

from __future__ import annotations

from functools import cached_property
from importlib import metadata
from pathlib import Path

import numpy as np

from robots.base import PathDynamics, Robot, UnreachableError

# name -> (URDF under the robots folder, joints locked at neutral)
ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2")),
}


def urdf_root() -> Path:
    """The example-robot-data wheel's robots folder."""
    return Path(metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"))


class SerialArm(Robot):
    space = "joint"
    has_dynamics = True

    def __init__(self, name: str):
        import pinocchio as pin

        if name not in ARMS:
            raise ValueError(f"unknown arm {name!r}; valid: {', '.join(ARMS)}")
        rel, locked = ARMS[name]
        model = pin.buildModelFromUrdf(str(urdf_root() / rel))
        if locked:
            model = pin.buildReducedModel(model, [model.getJointId(j) for j in locked],
                                          pin.neutral(model))
        if model.nq != model.nv:
            raise ValueError(f"{name}: only revolute and prismatic joints (nq = nv) are supported")
        self._pin, self.model, self.data = pin, model, model.createData()
        self.name, self.n_joints, self.urdf = name, model.nq, rel
        self.joint_names = [model.names[i] for i in range(1, model.njoints)]
        self.default_tau_max = np.array(model.effortLimit, float)
        self.default_vmax = np.array(model.velocityLimit, float)
        self.q_lo = np.array(model.lowerPositionLimit, float)
        self.q_hi = np.array(model.upperPositionLimit, float)

    def describe(self) -> str:
        return f"{self.name}: {self.n_joints} joints from {self.urdf} (Pinocchio RNEA)"

    @cached_property
    def params(self) -> str:  # what cached references depend on: the URDF's own text
        import hashlib

        return hashlib.sha1((urdf_root() / self.urdf).read_bytes()).hexdigest()[:12]

    def inverse_kinematics(self, p: np.ndarray) -> np.ndarray:
        """Joint-space paths: q itself, refused where it leaves a joint's position limits."""
        q = np.asarray(p, float)
        if q.ndim != 2 or q.shape[1] != self.n_joints:
            raise ValueError(f"{self.name}: expected joint vectors of {self.n_joints}, got {q.shape}")
        out = (q < self.q_lo - 1e-12) | (q > self.q_hi + 1e-12) | ~np.isfinite(q)
        if out.any():
            k, j = np.argwhere(out)[0]
            raise UnreachableError(
                f"joint {j + 1} ({self.joint_names[j]}) = {q[k, j]:.4f} rad leaves its limits "
                f"[{self.q_lo[j]:.4f}, {self.q_hi[j]:.4f}]", int(k), q[k])
        return q

    def rnea(self, q, v, a) -> np.ndarray:
        return self._pin.rnea(self.model, self.data, q, v, a).copy()  # data.tau is reused

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        return np.array([self.rnea(*x) for x in zip(q, dq, ddq, strict=True)])

    def path_dynamics(self, p, dp, ddp, s=None, dddp=None) -> PathDynamics:
        q = self.inverse_kinematics(p)
        dq, ddq = np.asarray(dp, float), np.asarray(ddp, float)
        zero = np.zeros(self.n_joints)
        g, m, c = (np.empty_like(q) for _ in range(3))
        for k in range(len(q)):
            g[k] = self.rnea(q[k], zero, zero)
            m[k] = self.rnea(q[k], zero, dq[k]) - g[k]
            c[k] = self.rnea(q[k], dq[k], ddq[k]) - g[k]
        return PathDynamics(s=np.asarray(s if s is not None else np.arange(len(q)), float), q=q,
                            dq=dq, ddq=ddq, m=m, c=c, g=g,
                            dddq=None if dddp is None else np.asarray(dddp, float))

    def energies(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Kinetic and potential energy at each (q, v) (for the power balance)."""
        pin = self._pin
        ke = np.array([pin.computeKineticEnergy(self.model, self.data, a, b) for a, b in zip(
            q, v, strict=True)])
        pe = np.array([pin.computePotentialEnergy(self.model, self.data, a) for a in q])
        return ke, pe
