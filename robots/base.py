"""The robot interface that every solver sees.

A solver never talks to kinematics directly: it asks a robot for the *path dynamics* along a path,
tau(s) = m(s) s'' + c(s) s'^2 + g(s), and for q'(s) (joint velocity = q'(s) s').  A second robot only
has to implement `inverse_kinematics` and `path_dynamics`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


class UnreachableError(ValueError):
    """A Cartesian point has no inverse-kinematics solution; `index` says which one."""

    def __init__(self, message: str, index: int, point: np.ndarray):
        super().__init__(message)
        self.index = index
        self.point = np.asarray(point)


@dataclass(frozen=True)
class PathDynamics:
    """Path dynamics sampled at path parameters `s` (shape (N,)); joint arrays are (N, n)."""

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray  # q'(s)
    ddq: np.ndarray  # q''(s)
    m: np.ndarray
    c: np.ndarray
    g: np.ndarray
    # Left limits at the nodes, for paths whose curvature jumps at breakpoints (the end of a segment
    # sees the piece it lies in); None where the path is C2, then `end` is the node dynamics itself.
    left: PathDynamics | None = None
    # q'''(s), for jerk limits: given when the path dynamics were asked for with the path's p'''
    # (Problem.dynamics does so for a problem with jerk limits), None otherwise
    dddq: np.ndarray | None = None

    @property
    def end(self) -> PathDynamics:
        return self if self.left is None else self.left

    def torque(self, sdd: np.ndarray, sd2: np.ndarray) -> np.ndarray:
        """tau at each sample for path acceleration sdd and squared speed sd2 (both (N,))."""
        return self.m * sdd[:, None] + self.c * sd2[:, None] + self.g


class Robot(ABC):
    name: str
    n_joints: int
    default_tau_max: float | None
    default_vmax: float
    space: str = "cartesian"  # the paths it takes: "cartesian" (plate positions) or "joint" (q)
    has_dynamics: bool = True  # False: m, c, g are zero and no torque limit or energy applies

    @abstractmethod
    def inverse_kinematics(self, p: np.ndarray) -> np.ndarray:
        """Joint angles (N, n) for path points p (N, 3 Cartesian, or N, n for a joint-space robot);
        raises UnreachableError."""

    @abstractmethod
    def path_dynamics(self, p: np.ndarray, dp: np.ndarray, ddp: np.ndarray,
                      s: np.ndarray | None = None, dddp: np.ndarray | None = None) -> PathDynamics:
        """m, c, g and q, q', q'' from the path's p(s), p'(s), p''(s), each (N, 3) or (N, n);
        with `dddp` = p'''(s) also q''' (PathDynamics.dddq)."""

    def singularity_margins(self, p: np.ndarray) -> dict[str, tuple[np.ndarray, float]]:
        """{measure name: (its values at the points p (N, 3), the smallest value allowed)}.

        A path whose measure drops below its floor is too close to a singularity for the path
        dynamics to mean anything; a robot without singularities returns {}."""
        return {}

    def describe(self) -> str:
        return f"{self.name}: {self.n_joints} joints"
