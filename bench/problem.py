"""The problem every solver is asked to solve, and the solution it hands back."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from paths.base import Path
from robots.base import PathDynamics, Robot

BREAK_EPS = 1e-11  # one-sided evaluation offset at path breakpoints
# `inaccurate`: the solver met only its reduced tolerances; its profile is judged, never optimal
STATUSES = ("optimal", "inaccurate", "infeasible", "failed", "unsupported", "timeout")


@dataclass(frozen=True, eq=False)
class Problem:
    """robot + path + per-joint limits + cost weight kappa (+ optional final time).

    J = integral of (kappa + (1 - kappa) sum_i (tau_i / tau_max_i)^2) dt, rest to rest.
    `tf`, when given, is a deadline: the motion must end by tf (T <= tf); for kappa < 1 a deadline
    shorter than the free optimum's time is met with equality.
    """

    robot: Robot
    path: Path
    tau_max: np.ndarray
    vmax: np.ndarray
    kappa: float = 1.0
    tf: float | None = None
    name: str = field(default="")

    @classmethod
    def make(cls, robot: Robot, path: Path, tau_max=None, vmax=None, kappa: float = 1.0,
             tf: float | None = None, name: str | None = None) -> Problem:
        n = robot.n_joints
        tau = np.broadcast_to(np.asarray(robot.default_tau_max if tau_max is None else tau_max,
                                         float), (n,)).copy()
        vel = np.broadcast_to(np.asarray(robot.default_vmax if vmax is None else vmax, float),
                              (n,)).copy()
        if not np.all(np.isfinite(tau)) or np.any(tau <= 0):
            raise ValueError(f"torque limits must be positive, got {tau.tolist()}")
        if not np.all(np.isfinite(vel)) or np.any(vel <= 0):
            raise ValueError(f"velocity limits must be positive, got {vel.tolist()}")
        if not 0.0 <= float(kappa) <= 1.0:
            raise ValueError(f"kappa must lie in [0, 1], got {kappa}")
        if tf is not None and not (np.isfinite(tf) and tf > 0):
            raise ValueError(f"final time must be positive, got {tf}")
        tau.flags.writeable = vel.flags.writeable = False
        return cls(robot, path, tau, vel, float(kappa), tf, name or path.name)

    def dynamics(self, s: np.ndarray) -> PathDynamics:
        """Exact path dynamics at path parameters s (vectorised)."""
        s = np.asarray(s, float)
        return self.robot.path_dynamics(*self.path.evaluate(s), s=s)

    def grid(self, n_segments: int) -> np.ndarray:
        """n_segments + 1 nodes uniform in s, the nearest node moved onto each path breakpoint."""
        s = np.linspace(0.0, 1.0, n_segments + 1)
        for bp in self.path.breakpoints:
            k = int(np.clip(np.rint(bp * n_segments), 1, n_segments - 1))
            s[k] = bp
        return s

    def node_dynamics(self, s: np.ndarray) -> PathDynamics:
        """Dynamics at grid nodes, with left limits attached where the path has breakpoints."""
        dyn = self.dynamics(s)
        if not self.path.breakpoints:
            return dyn
        left = self.dynamics(np.maximum(np.asarray(s, float) - BREAK_EPS, 0.0))
        return PathDynamics(**{**dyn.__dict__, "left": left})

    @lru_cache(maxsize=8)  # noqa: B019 -- a problem is immutable and short-lived
    def grid_dynamics(self, n_segments: int) -> PathDynamics:
        """Node dynamics on `grid(n_segments)` (shared by solvers and the reference)."""
        return self.node_dynamics(self.grid(n_segments))

    def speed_limit(self, dyn: PathDynamics) -> np.ndarray:
        """Largest s' allowed by the joint velocity limits at each sample (inf where q' = 0)."""
        with np.errstate(divide="ignore"):
            return np.min(self.vmax / np.abs(dyn.dq), axis=1)

    def key(self) -> dict:
        """Everything a cached result depends on (besides the grid and code version)."""
        return {"robot": self.robot.name, "params": repr(getattr(self.robot, "params", None)),
                "path": self.path.name,
                "geometry": hashlib.sha1(self.path.fingerprint()).hexdigest(),
                "tau_max": self.tau_max.tolist(), "vmax": self.vmax.tolist(),
                "kappa": self.kappa, "tf": self.tf}


@dataclass
class Solution:
    """What a solver returns: path speed s'_k at its grid nodes s_k, and its own claims."""

    solver: str
    status: str
    s: np.ndarray | None = None
    sd: np.ndarray | None = None
    claimed_cost: float = float("nan")
    message: str = ""
    compute_s: float = float("nan")  # median solve time (s), excluding problem set-up
    setup_s: float = float("nan")  # path dynamics on the solver's grid etc.
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"unknown status {self.status!r}")

    @property
    def has_profile(self) -> bool:
        return self.s is not None and self.sd is not None
