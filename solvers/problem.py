"""The problem every solver is asked to solve, and the solution it hands back."""

from __future__ import annotations

import hashlib
from dataclasses import KW_ONLY, dataclass, field
from functools import lru_cache

import numpy as np

from paths.base import GeometricPath
from robots.base import PathDynamics, Robot

BREAK_EPS = 1e-11  # one-sided evaluation offset at path breakpoints
# `inaccurate`: the solver met only its reduced tolerances; its profile is judged, never optimal
STATUSES = ("optimal", "inaccurate", "infeasible", "failed", "unsupported", "timeout")
# The referee samples every segment at JUDGE_POINTS Gauss-Legendre points (in time) besides its two
# ends; a solver that imposes its limits between nodes takes the same fractions (in s), so the
# fractions live here, where both may read them (solvers never import the referee).
JUDGE_POINTS = 8


def gauss_fractions(points: int = JUDGE_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] (the referee's interior points per segment)."""
    x, w = np.polynomial.legendre.leggauss(points)
    return 0.5 * (x + 1), 0.5 * w


# A limit far from the robot's own scale makes the problem numerically meaningless (vmax = 1e-300
# gave toppra and shin "optimal" with an infinite time, shin's levels NaN): each limit's magnitude
# must lie within LIMIT_RANGE times the robot's default for it (torque, velocity), or, for limits
# without a default (acceleration, jerk), within ABSOLUTE_RANGE in SI units.
LIMIT_RANGE = (1e-6, 1e6)
ABSOLUTE_RANGE = (1e-6, 1e9)


# Problem.make's limit keywords, (upper, lower, what): every limit becomes a row between its two
# sides (`limit_rows`: centred on their midpoint, half their distance wide), so both must be finite.
# A lower limit alone takes the robot's default upper where it has one (torque, velocity); where
# none exists (acceleration, jerk) it is refused rather than dropped.
LIMIT_KEYWORDS = (("tau_max", "tau_min", "torque"), ("vmax", "vmin", "velocity"),
                  ("amax", "amin", "acceleration"), ("jmax", "jmin", "jerk"))


def lone_lower(robot: Robot, limits: dict, spell=str) -> str | None:
    """Why a lower limit of `limits` (Problem.make's keywords) cannot be taken: given without its
    upper limit where `robot` has no default upper to pair it with -- or None.  `spell` names a
    keyword as the caller's user writes it (--jmin, limits.jmin)."""
    defaults = {"tau_max": robot.default_tau_max, "vmax": robot.default_vmax}
    for hi, lo, what in LIMIT_KEYWORDS:
        if what == "torque" and not robot.has_dynamics:  # refused as torque limits at all
            continue
        if limits.get(lo) is not None and limits.get(hi) is None and defaults.get(hi) is None:
            return (f"{spell(lo)} needs {spell(hi)}: {what} limits are rows with two finite "
                    f"sides, and no default upper {what} limit exists to pair a lower one with")
    return None


def _limits(name: str, n: int, hi, lo, default_hi=None):
    """(lo, hi) per joint from one number or n numbers each; lo defaults to -hi."""
    scale = None if default_hi is None else np.broadcast_to(np.abs(np.asarray(default_hi, float)), (n,))
    hi = default_hi if hi is None else hi
    if hi is None:  # a lower limit alone is refused by Problem.make (lone_lower) before this
        return None, None
    hi = np.broadcast_to(np.asarray(hi, float), (n,)).copy()
    lo = -hi if lo is None else np.broadcast_to(np.asarray(lo, float), (n,)).copy()
    if not (np.all(np.isfinite(hi)) and np.all(np.isfinite(lo))) or np.any(hi <= 0) or np.any(lo >= 0):
        raise ValueError(f"{name} limits must be finite with lower < 0 < upper, got lower "
                         f"{lo.tolist()}, upper {hi.tolist()}")
    _check_range(name, lo, hi, scale)
    lo.flags.writeable = hi.flags.writeable = False
    return lo, hi


def _check_range(name: str, lo: np.ndarray, hi: np.ndarray, scale) -> None:
    rng = ABSOLUTE_RANGE if scale is None else LIMIT_RANGE
    base = np.ones_like(hi) if scale is None else scale
    for side, v in (("upper", hi), ("lower", lo)):
        bad = np.flatnonzero((np.abs(v) < rng[0] * base) | (np.abs(v) > rng[1] * base))
        if bad.size:
            j = bad[0]
            span = (f"{rng[0] * base[j]:.3g}..{rng[1] * base[j]:.3g} ({rng[0]:g} to {rng[1]:g} "
                    f"times the robot's default {base[j]:g})" if scale is not None
                    else f"{rng[0]:g}..{rng[1]:g} (SI units)")
            raise ValueError(f"{name} limit of joint {j + 1}: {side} {v[j]:g} is outside the "
                             f"meaningful range {span}")


def velocity_bound(dq: np.ndarray, v_lo: np.ndarray, v_hi: np.ndarray) -> np.ndarray:
    """Per sample and joint, the largest s' >= 0 with v_lo <= q' s' <= v_hi (inf where q' = 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(dq > 0, v_hi / dq, np.where(dq < 0, v_lo / dq, np.inf))


@dataclass(frozen=True, kw_only=True)
class LimitRows:
    """Limits as centred rows |a s'' + b s'^2 + c| <= h at the samples `s`: a, b, c (N, r), h (r,);
    kind[i] ("torque" or "acceleration") and joint[i] (0-based) name row i.  `left` holds the left
    limits at path breakpoints, as PathDynamics does."""

    s: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    h: np.ndarray
    kind: tuple[str, ...]
    joint: tuple[int, ...]
    left: LimitRows | None = None

    @property
    def end(self) -> LimitRows:
        return self if self.left is None else self.left

    def of(self, kind: str) -> np.ndarray:
        """Indices of the rows of one kind."""
        return np.array([i for i, k in enumerate(self.kind) if k == kind], dtype=int)


@dataclass(frozen=True, eq=False, kw_only=True)
class Problem:
    """robot + path + per-joint limits + cost weight kappa (+ optional final time).

    Limits per joint, each possibly asymmetric (lower < 0 < upper): torques (when the robot has
    dynamics), joint velocities, and optionally joint accelerations.  Every limit but the velocity
    is a row lo <= a s'' + b s'^2 + c <= hi (`limit_rows`).
    J = integral of (kappa + (1 - kappa) sum_i (tau_i / tau_max_i)^2) dt, rest to rest, with
    tau_max_i = max(|lower_i|, upper_i); kappa < 1 needs dynamics.
    `tf`, when given, is a deadline: the motion must end by tf (T <= tf); for kappa < 1 a deadline
    shorter than the free optimum's time is met with equality.
    """

    robot: Robot
    path: GeometricPath
    tau_lo: np.ndarray | None
    tau_hi: np.ndarray | None
    v_lo: np.ndarray
    v_hi: np.ndarray
    a_lo: np.ndarray | None = None
    a_hi: np.ndarray | None = None
    kappa: float = 1.0
    tf: float | None = None
    name: str = field(default="")
    # third order: joint jerk limits (None: none), and the path speeds s' at s = 0 and s = 1
    j_lo: np.ndarray | None = None
    j_hi: np.ndarray | None = None
    sd_start: float = 0.0
    sd_end: float = 0.0

    @classmethod
    def make(cls, robot: Robot, path: GeometricPath, *, tau_max=None, vmax=None, kappa: float = 1.0,
             tf: float | None = None, name: str | None = None, tau_min=None, vmin=None,
             amax=None, amin=None, jmax=None, jmin=None, sd_start: float = 0.0,
             sd_end: float = 0.0) -> Problem:
        """Limits given as one number or one per joint; a lower limit defaults to minus the upper."""
        n = robot.n_joints
        if getattr(path, "space", "cartesian") != robot.space:
            raise ValueError(f"a {getattr(path, 'space', 'cartesian')}-space path needs a robot "
                             f"that takes one; {robot.name} takes {robot.space}-space paths")
        if robot.has_dynamics:
            tau_lo, tau_hi = _limits("torque", n, tau_max, tau_min, robot.default_tau_max)
        elif tau_max is not None or tau_min is not None:
            raise ValueError(f"{robot.name} has no dynamics: torque limits do not apply")
        else:
            tau_lo = tau_hi = None
        lone = lone_lower(robot, {"amin": amin, "amax": amax, "jmin": jmin, "jmax": jmax})
        if lone is not None:
            raise ValueError(lone)
        v_lo, v_hi = _limits("velocity", n, vmax, vmin, robot.default_vmax)
        a_lo, a_hi = _limits("acceleration", n, amax, amin)  # none unless the problem states them
        j_lo, j_hi = _limits("jerk", n, jmax, jmin)
        if j_hi is not None and not getattr(path, "c3", False):
            raise ValueError(f"jerk limits need a C3 path (a continuous third derivative); "
                             f"{path.name} is not (a cubic spline's third derivative jumps at "
                             f"every knot: interpolate with a quintic spline instead)")
        for label, v in (("start", sd_start), ("end", sd_end)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"the path speed at the {label} must be finite and >= 0, got {v}")
        if not 0.0 <= float(kappa) <= 1.0:
            raise ValueError(f"kappa must lie in [0, 1], got {kappa}")
        if tf is not None and not (np.isfinite(tf) and tf > 0):
            raise ValueError(f"final time must be positive, got {tf}")
        return cls(robot=robot, path=path, tau_lo=tau_lo, tau_hi=tau_hi, v_lo=v_lo, v_hi=v_hi,
                   a_lo=a_lo, a_hi=a_hi, kappa=float(kappa), tf=tf, name=name or path.name,
                   j_lo=j_lo, j_hi=j_hi, sd_start=float(sd_start), sd_end=float(sd_end))

    @property
    def has_dynamics(self) -> bool:
        return self.tau_hi is not None

    @property
    def tau_max(self) -> np.ndarray:
        """The torque scale of the energy term (the limit itself when it is symmetric)."""
        return np.maximum(-self.tau_lo, self.tau_hi) if self.has_dynamics else None

    @property
    def vmax(self) -> np.ndarray:
        return np.maximum(-self.v_lo, self.v_hi)

    def limit_rows(self, dyn: PathDynamics) -> LimitRows:
        """Every torque and acceleration limit at the samples of `dyn` as a centred row
        |a s'' + b s'^2 + c| <= h (from lo <= A s'' + B s'^2 + C <= hi: c = C - (lo + hi) / 2,
        h = (hi - lo) / 2), the one form every solver and the referee read; the rows of a joint's
        torque come first, then those of its acceleration (a = q', b = q'', C = 0)."""
        parts = []
        if self.has_dynamics:
            parts.append(("torque", dyn.m, dyn.c, dyn.g, self.tau_lo, self.tau_hi))
        if self.a_hi is not None:
            parts.append(("acceleration", dyn.dq, dyn.ddq, np.zeros_like(dyn.dq), self.a_lo, self.a_hi))
        N = len(dyn.s)
        if not parts:
            empty = np.zeros((N, 0))
            return LimitRows(s=dyn.s, a=empty, b=empty, c=empty, h=np.zeros(0), kind=(), joint=(),
                             left=None if dyn.left is None else self.limit_rows(dyn.left))
        lo = np.concatenate([p[4] for p in parts])
        hi = np.concatenate([p[5] for p in parts])
        mid, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        return LimitRows(s=dyn.s, a=np.hstack([p[1] for p in parts]), b=np.hstack([p[2] for p in parts]),
                         c=np.hstack([p[3] for p in parts]) - mid, h=h,
                         kind=tuple(p[0] for p in parts for _ in range(len(p[4]))),
                         joint=tuple(j for p in parts for j in range(len(p[4]))),
                         left=None if dyn.left is None else self.limit_rows(dyn.left))

    def dynamics(self, s: np.ndarray) -> PathDynamics:
        """Exact path dynamics at path parameters s (vectorised); with q''' (`dddq`) when the
        problem has jerk limits."""
        s = np.asarray(s, float)
        if self.j_hi is None:  # a robot written before jerk limits need not take dddp
            return self.robot.path_dynamics(*self.path.evaluate(s), s=s)
        return self.robot.path_dynamics(*self.path.evaluate(s), s=s, dddp=self.path.third(s))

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
        """Largest s' >= 0 with v_lo <= q' s' <= v_hi at each sample (inf where q' = 0)."""
        return np.min(velocity_bound(dyn.dq, self.v_lo, self.v_hi), axis=1)

    def velocity_ratio(self, qd: np.ndarray) -> np.ndarray:
        """Joint velocities (N, n) as fractions of the limit they move towards."""
        return np.where(qd > 0, qd / self.v_hi, np.where(qd < 0, qd / self.v_lo, 0.0))

    def key(self) -> dict:
        """Everything a cached result depends on (besides the grid and code version)."""
        lim = {k: (None if v is None else v.tolist()) for k, v in (
            ("tau_lo", self.tau_lo), ("tau_hi", self.tau_hi), ("v_lo", self.v_lo),
            ("v_hi", self.v_hi), ("a_lo", self.a_lo), ("a_hi", self.a_hi))}
        if self.a_hi is None and self.has_dynamics and np.array_equal(-self.tau_lo, self.tau_hi) \
                and np.array_equal(-self.v_lo, self.v_hi):  # symmetric: the key of before
            lim = {"tau_max": self.tau_hi.tolist(), "vmax": self.v_hi.tolist()}
        return {"robot": self.robot.name, "params": repr(getattr(self.robot, "params", None)),
                "path": self.path.name,
                "geometry": hashlib.sha1(self.path.fingerprint()).hexdigest(),
                **lim, "kappa": self.kappa, "tf": self.tf, **self._third_order_key()}

    def _third_order_key(self) -> dict:
        """Jerk limits and boundary speeds, only when stated: the key of a second-order,
        rest-to-rest problem stays what it was, so its cached references stay valid."""
        out = {}
        if self.j_hi is not None:
            out |= {"j_lo": self.j_lo.tolist(), "j_hi": self.j_hi.tolist()}
        if self.sd_start or self.sd_end:
            out |= {"sd_start": self.sd_start, "sd_end": self.sd_end}
        return out


@dataclass
class Solution:
    """What a solver returns: path speed s'_k at its grid nodes s_k, and its own claims."""

    solver: str
    status: str
    _: KW_ONLY
    s: np.ndarray | None = None
    sd: np.ndarray | None = None
    claimed_cost: float = float("nan")
    message: str = ""
    compute_s: float = float("nan")  # median solve time (s), excluding problem set-up
    setup_s: float = float("nan")  # path dynamics on the solver's grid etc.
    info: dict = field(default_factory=dict)
    # third order: s'' at the nodes, the profile being s'' linear in s on each segment between
    # moving nodes (so s'^2 is its integral: sd[k+1]^2 = sd[k]^2 + (s[k+1] - s[k]) (sdd[k] +
    # sdd[k+1])), and constant path jerk in time on a segment that leaves or reaches rest
    # (sd[1]^2 = 3/2 (s[1] - s[0]) sdd[1], mirrored at the end; a linear s'' from s'' = 0 at rest
    # never leaves it): docs/third_order.md.  None: second order, s'' constant on each segment
    sdd: np.ndarray | None = None

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"unknown status {self.status!r}")

    @property
    def has_profile(self) -> bool:
        return self.s is not None and self.sd is not None
