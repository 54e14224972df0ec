"""The robustness suite: named problems from the failure reports users keep filing against time-law
solvers, each with the outcome a correct solver must give.

A case is one problem (robot, path, limits; kappa = 1, rest to rest unless it says otherwise), the
grid it is solved on, and its expected outcome:

- `time`: a closed-form minimum time (paths.stress), proven, so a verified cost below it is wrong;
- `reference`: the fine-grid reference optimum (bench.judge.optimum), computed and cached as the
  sweep's references are;
- `infeasible`: no motion exists, and the reason is a proof (solvers.feasibility).

The public reports each case stands for are cited in docs/robustness.md.  `outcome` (bench.judge
.outcome) turns a judged row and its case into correct or one of the failure marks.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from paths import get_fixture
from paths.base import FunctionPath
from paths.csv_path import SplinePath, read_path_csv, write_path_csv
from paths.fixtures import PiecewisePath
from paths.robust_paths import cusp_path, turning_point_path
from paths.stress import (
    ProfilePath,
    double_s_time,
    line_limits,
    out_and_back,
    straight,
    trapezoid_time,
    turning_point,
)
from robots import Kinematic, get_robot
from solvers import REGISTRY
from solvers.problem import Problem

NAME = "robustness"
PREFIX = "robust:"  # a case's fixture name in results.csv: robust:<case>
JOINTS = 3  # the most joints of any case (the memory check)
# the exact DPs' work grows with stations x levels^2: 20 000 stations is past any row time limit
EXACT_DPS = ("singh", "singh-modified", "singh-all", "shin")


@dataclass(frozen=True)
class Case:
    name: str
    build: object  # () -> Problem
    expect: str  # "time", "reference" or "infeasible"
    # how far (relative) the verified cost may exceed the expected one: a start and a stop at rest
    # cost up to 2/N of the travel time on N segments (s' grows from zero across the first and
    # last segment), so 5 % at N = 100 (room for a DP's levels), 20 % at N = 10, 1 % at 20 000; a
    # sharp feature inside a segment slows all of it (a loss falling as 1/N): 10 % at N = 400
    tol: float = 0.0
    grid: int | None = None  # its own segments (a DP's stations); None: the solver's grid
    time: float | None = None  # the closed form, for expect == "time"
    what: str = ""  # one line: what the case stresses
    source: str = ""  # the public reports it stands for (docs/robustness.md says what they are)
    ref_grid: int | None = None  # its reference's grid, where the sweep's is too fine to solve
    skip: tuple[str, ...] = field(default=())  # solvers it is too big for (stated in the docs)

    def problem(self) -> Problem:
        return self.build()


def _one_joint(name, dq, v=1.0, a=1.0, **kw) -> Problem:
    return Problem.make(Kinematic(len(np.atleast_1d(dq))), straight(name, dq), vmax=v, amax=a, **kw)


def _delta(path, **limits) -> Problem:
    return Problem.make(get_robot("delta"), path, **limits)


def _line_time(dq, v, a, back: bool = False) -> float:
    V, A = line_limits(dq, v, a)
    return (2 if back else 1) * trapezoid_time(1.0, V, A)


def _delta_line(name, a, b) -> FunctionPath:
    a, b = np.asarray(a, float), np.asarray(b, float)
    z = lambda s: np.zeros((len(s), 3))  # noqa: E731
    return FunctionPath(name, lambda s: a + np.outer(s, b - a), lambda s: np.tile(b - a, (len(s), 1)),
                        z, z)


def _sharp_corner() -> PiecewisePath:
    """An L in the horizontal plane, its corner blended by a 2 mm arc: the curvature jumps from 0
    to 500 1/m and back, at two joins."""
    z, R = -0.40, 0.002
    ex, ey = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    return PiecewisePath("corner", [
        ("line", np.array([-0.10, -0.05, z]), np.array([0.05 - R, -0.05, z])),
        ("arc", np.array([0.05 - R, -0.05 + R, z]), R, ex, ey, -np.pi / 2, 0.0),
        ("line", np.array([0.05, -0.05 + R, z]), np.array([0.05, 0.10, z]))])


def _gravity_bound() -> Problem:
    """The arch with every torque limit at 90 % of what the worst joint needs to hold the plate
    still at s = 0: the start at rest is impossible."""
    robot, path = get_robot("delta"), get_fixture("arch")
    p, dp, ddp = path.evaluate(np.array([0.0]))
    g = np.abs(robot.path_dynamics(p, dp, ddp).g[0])
    return _delta(path, tau_max=0.9 * float(g.max()))


_DQ3 = np.array([0.8, -0.5, 0.3])  # rad: a three-joint straight line, joint 1 binding
_V3, _A3 = np.array([1.0, 1.2, 0.9]), np.array([2.0, 3.0, 2.5])

def _cusp() -> Problem:
    return Problem.make(Kinematic(3), out_and_back("cusp", _DQ3), vmax=_V3, amax=_A3)


def _turning() -> Problem:
    return Problem.make(Kinematic(2), turning_point("turn", 1.0, 0.6), vmax=1.0, amax=2.0)


def _arch(**limits) -> Problem:
    return _delta(get_fixture("arch"), **limits)


_REACH = ("reach", [0, 0, -0.40], [0, 0, -0.521])
CASES = {c.name: c for c in [
    Case("tiny-path", lambda: _one_joint("tiny", 1e-5, a=1e6), "time", 0.05,
         time=trapezoid_time(1e-5, 1.0, 1e6), source="toppra #104",
         what="a path 1e-5 rad long: s' reaches 1e5 and s'' 1e11"),
    Case("long-path", lambda: _one_joint("long", 1e3), "time", 0.05,
         time=trapezoid_time(1e3, 1.0, 1.0), source="toppra #104 (scale, the other way)",
         what="a path 1e3 rad long, 1e3 times the fixtures'"),
    Case("velocity-only", lambda: _one_joint("vel", _DQ3, _V3, 100 * _A3), "time", 0.05,
         time=_line_time(_DQ3, _V3, 100 * _A3), source="moveit2 #2600",
         what="acceleration limits 100x: only velocity binds, s'' jumps at both ends"),
    Case("cusp", _cusp, "time", 0.05, time=_line_time(_DQ3, _V3, _A3, back=True),
         source="toppra #44, Drake PR #15964",
         what="every joint reverses at once at s = 1/2, where q' = 0"),
    Case("turning-point", _turning, "reference", 0.05, source="toppra #44",
         what="joint 2 reverses at s = 1/2 while joint 1 moves on"),
    Case("delta-turning-point", lambda: _delta(turning_point_path()), "reference", 0.10, grid=400,
         source="toppra #44", what="DELTA: joint 1 reverses at s = 0.50137 while joints 2 and 3 "
         "move on; q'' peaks over 1e-4 of s"),
    Case("delta-cusp", lambda: _delta(cusp_path()), "reference", 0.10, grid=400, ref_grid=800,
         source="toppra #44, Drake PR #15964",
         what="DELTA: all three joints reverse at s = 0.50137 at once"),
    Case("sparse-10", _arch, "reference", 0.20, grid=10, source="toppra #51, #16, #198",
         what="the arch on 10 segments: limits must hold between far-apart nodes"),
    Case("sparse-20", _arch, "reference", 0.10, grid=20, source="toppra #51, #16, #150",
         what="the arch on 20 segments"),
    Case("sharp-corner", lambda: _delta(_sharp_corner()), "reference", 0.10, grid=400,
         source="toppra #56, moveit2 #3565, #3778",
         what="an L blended by a 2 mm arc: the curvature jumps to 500 1/m"),
    Case("near-singular", lambda: _delta(_delta_line(*_REACH)), "reference", 0.05,
         source="Drake PR #15964", what="a line down to |det S| = 0.21 (the floor is 0.20)"),
    Case("torque-only", lambda: _arch(vmax=1e3), "reference", 0.05, source="toppra #198, #150",
         what="velocity limits 50x the default: only torque binds"),
    Case("gravity-over-limit", _gravity_bound, "infeasible", source="toppra #226, #80, #113",
         what="torque limits at 90 % of the torque that holds the start pose still"),
    Case("start-speed-over-limit", lambda: _one_joint("fast-start", 1.0, sd_start=1.5),
         "infeasible", source="toppra #226, #33, #166",
         what="s'(0) = 1.5 moves the joint at 1.5 rad/s against a 1 rad/s limit"),
    Case("stations-20000", _arch, "reference", 0.01, grid=20000, skip=EXACT_DPS,
         source="Drake #20619", what="the arch on 20 000 segments"),
    Case("tiny-velocity-limit", lambda: _arch(vmax=1e-4), "reference", 0.05, source="toppra #104",
         what="velocity limits 2e5 times below the default (a motion of hours)"),
]}


# --- the planners robots run (TOTG, numerical integration, Drake's TOPPRA): their users' reports
def _inflection() -> Problem:
    """Joint 2 on q2 = 0.2 (2s - 1)^3 + 0.3 s: its q2'' changes sign at s = 1/2 (an inflection of
    the joint-space path) while q2' > 0; acceleration limits 0.2 rad/s^2, as in the report."""
    path = ProfilePath("inflection", np.zeros(2), [
        (np.array([1.0, 0.0]), [1.0, 0.0]),
        (np.array([0.0, 0.2]), [8.0, -12.0, 6.0, -1.0]), (np.array([0.0, 0.3]), [1.0, 0.0])])
    return Problem.make(Kinematic(2), path, vmax=1.0, amax=0.2)


def _near_repeat() -> Problem:
    """A joint-space CSV of 12 rows, two of them 2.5e-3 of the median step apart (just above
    read_path_csv's refusal at 1e-3): the spline through them turns sharply there."""
    u = np.linspace(0.0, 1.0, 11)
    pts = np.stack([0.8 * u, 0.5 * np.sin(np.pi * u), 0.3 * u**2], axis=1)
    step = np.linalg.norm(pts[6] - pts[5])
    extra = pts[5] + 2.5e-3 * step * np.array([0.6, 0.8, 0.0])
    pts = np.insert(pts, 6, extra, axis=0)
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "near-repeat.csv"
        write_path_csv(f, pts, space="joint")
        path = read_path_csv(f)
    return Problem.make(Kinematic(3), path, vmax=1.0, amax=2.0)


_DQ_SLOW = np.array([1.0, 0.5])


def _slow_joint() -> Problem:
    """The smallest acceleration limit a problem takes (1e-6 rad/s^2; zero is refused as bad
    input): a motion of about 1400 s, 1.4 million steps of MoveIt's 1e-3 s."""
    return Problem.make(Kinematic(2), straight("slow-joint", _DQ_SLOW), vmax=1.0, amax=[1.0, 1e-6])


def _knots(n: int = 5000) -> Problem:
    """A smooth three-joint path through n waypoints (a spline with n - 2 interior knots)."""
    u = np.linspace(0.0, 1.0, n)
    pts = np.stack([0.6 * np.sin(2 * np.pi * u), 0.4 * np.cos(3 * np.pi * u) - 0.4, 0.5 * u],
                   axis=1)
    return Problem.make(Kinematic(3), SplinePath(f"knots-{n}", pts, space="joint"), vmax=1.0,
                        amax=2.0)


CASES |= {c.name: c for c in [
    Case("inflection-point", _inflection, "reference", 0.05, source="moveit2 #2600",
         what="joint 2's q'' changes sign at s = 1/2 (an inflection), limits 0.2 rad/s^2"),
    Case("near-repeated-waypoints", _near_repeat, "reference", 0.10, grid=400,
         source="moveit2 #3565, moveit #1665",
         what="a joint-space CSV with two rows 2.5e-3 of the median step apart"),
    Case("slow-joint", _slow_joint, "time", 0.05, time=_line_time(_DQ_SLOW, 1.0, [1.0, 1e-6]),
         source="moveit2 #2066, moveit #3450",
         what="an acceleration limit of 1e-6 rad/s^2 (zero is refused): every solver answers "
              "or says why, none hangs"),
    Case("dynamic-singularity", lambda: _delta(get_fixture("spring")), "reference", 0.05,
         source="Pham 2014 (dynamic singularities)",
         what="DELTA spring: torque rows' s'' coefficient changes sign inside the path"),
    Case("knots-5000", _knots, "reference", 0.05, grid=4999, skip=EXACT_DPS,
         source="Drake #20619", what="a path through 5000 waypoints, on 5000 grid points"),
]}


# --- third order: jerk limits.  Only the jerk-limited solvers run these, and only these (a second-
# order solver answers `unsupported` to each; a third-order one on a second-order case repeats its
# second-order seed).  A path that is not C3 cannot carry jerk limits at all: Problem.make refuses
# it in one line before any solver runs (tests/test_robustness_third.py), so it is no case here.
JERK_SOLVERS = tuple(n for n, cls in REGISTRY.items() if cls.supports.jerk_limits)
SECOND_ORDER = tuple(n for n in REGISTRY if n not in JERK_SOLVERS)
_J3 = 2000.0  # rad/s^3 on the DELTA: binds on the arch (its unlimited optimum reaches ~1.5e6)


def _jerk_line(name, L, v, a, *, j, v0=0.0, v1=0.0) -> Problem:
    return Problem.make(Kinematic(1), straight(name, L), vmax=v, amax=a, jmax=j, sd_start=v0 / L,
                        sd_end=v1 / L)


def _jerk_cusp() -> Problem:
    return Problem.make(Kinematic(3), out_and_back("cusp", _DQ3), vmax=_V3, amax=_A3, jmax=8.0)


# the rest segments carry the jerk from rest, s'' ~ s^(1/3): a rest-to-rest double-S on 60
# segments comes within 2 % (tests/test_third_order.py), so 5 % on 100; 20 segments of the arch
# that far from its reference: 15 %
THIRD_CASES = [
    Case("jerk-tiny-path", lambda: _jerk_line("tiny3", 1e-5, 1.0, 10.0, j=1e3), "time", 0.05,
         time=double_s_time(1e-5, 1.0, 10.0, 1e3), skip=SECOND_ORDER, source="as tiny-path: toppra #104",
         what="jerk limits on a path 1e-5 rad long: s' ~ 1e2, s''' ~ 1e8"),
    Case("jerk-bound", lambda: _jerk_line("jerk-bound", 1.0, 1.0, 2.0, j=0.05), "time", 0.05,
         time=double_s_time(1.0, 1.0, 2.0, 0.05), skip=SECOND_ORDER,
         source="no report: the jerk-bound extreme of the double-S (B&M sec. 3.4)",
         what="jmax 0.05: neither v nor a is reached, the jerk binds throughout (four pulses)"),
    Case("jerk-sparse-20", lambda: _arch(jmax=_J3), "reference", 0.15, grid=20, ref_grid=400,
         skip=SECOND_ORDER, source="as sparse-20: toppra #51, #16, #150",
         what="the arch with jmax 2000 rad/s^3 on 20 segments: jerk held between far-apart nodes"),
    Case("jerk-boundary-speeds", lambda: _jerk_line("moving3", 1.5, 1.0, 2.0, j=5.0, v0=0.4, v1=0.2),
         "time", 0.02, time=double_s_time(1.5, 1.0, 2.0, 5.0, 0.4, 0.2), skip=SECOND_ORDER,
         source="as start-speed-over-limit: toppra #226, #33, #166",
         what="the double-S from 0.4 to 0.2 rad/s (s'' = 0 at both moving ends)"),
    Case("jerk-cusp", _jerk_cusp, "reference", 0.05, ref_grid=400, skip=SECOND_ORDER,
         source="as cusp: toppra #44, Drake PR #15964",
         what="the cusp with jmax 8: every joint reverses at s = 1/2, where q' = 0"),
]
CASES = {**{name: replace(c, skip=c.skip + JERK_SOLVERS) for name, c in CASES.items()},
         **{c.name: c for c in THIRD_CASES}}


def case_of(fixture: str) -> Case | None:
    """The case a results row's fixture names (robust:<case>), or None."""
    if isinstance(fixture, str) and fixture.startswith(PREFIX):
        return CASES.get(fixture[len(PREFIX):])
    return None
