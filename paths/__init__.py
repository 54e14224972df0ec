"""Geometric paths: the named fixtures, user CSV paths, and a reachability check."""

from __future__ import annotations

import numpy as np

from paths.arm_fixtures import ARM_FIXTURE_ROBOT, ARM_FIXTURES, RENAMED
from paths.base import FunctionPath, GeometricPath
from paths.csv_path import PathFileError, SplinePath, read_path_csv, write_path_csv
from paths.fixtures import FIXTURES, FIXTURES_ROBOT
from robots.base import Robot, UnreachableError


class PathError(ValueError):
    """Bad path input: the message names the fixture or file and the offending point."""


def _point(p: np.ndarray, space: str) -> str:
    return "(" + ", ".join(f"{v:.4f}" for v in p) + (") m" if space == "cartesian" else ") rad")


def _why(e: UnreachableError, space: str) -> str:
    """A joint-space robot says which joint leaves its limits."""
    return f": {e}" if space == "joint" else ""


def check_reachable(path: GeometricPath, robot: Robot, n: int = 1001) -> None:
    """Raise PathError naming the first unreachable point (CSV row, or s value) of `path`."""
    space = getattr(path, "space", "cartesian")
    if space != robot.space:
        raise PathError(f"{getattr(path, 'source', None) or path.name}: a {space}-space path, but "
                        f"{robot.name} takes {robot.space}-space paths")
    lines = getattr(path, "source_lines", None)
    width = path(np.zeros(1)).shape[1]
    if space == "joint" and width != robot.n_joints:
        raise PathError(f"{getattr(path, 'source', None) or path.name}: {width} joint column(s) "
                        f"(q1..q{width}), but {robot.name} has {robot.n_joints} joints")
    if lines is not None:  # user file: check each given row first, naming its line
        try:
            with np.errstate(all="ignore"):
                robot.inverse_kinematics(path.points)
        except UnreachableError as e:
            raise PathError(f"{path.source}: line {lines[e.index]}: point {_point(e.point, space)} "
                            f"is unreachable for {robot.name}{_why(e, space)}") from None
    s = np.linspace(0, 1, n)
    try:
        with np.errstate(all="ignore"):
            robot.inverse_kinematics(path(s))
    except UnreachableError as e:
        where = getattr(path, "source", None) or f"fixture {path.name!r}"
        raise PathError(f"{where}: point at s = {s[e.index]:.4f}, {_point(e.point, space)}, "
                        f"is unreachable for {robot.name}{_why(e, space)}") from None


def check_singularities(path: GeometricPath, robot: Robot, n: int = 1001) -> None:
    """Raise PathError at the first point where a singularity measure of `robot` drops below its
    floor (the same floors the random corpus keeps): near a singularity the path dynamics blow
    up, and a solver's answer there means nothing.  A user file's rows are checked first (naming
    the line), then n uniform samples and, for a spline, three points inside every interval
    between rows: a row placed between the uniform samples was missed by them."""
    where = getattr(path, "source", None) or f"fixture {path.name!r}"
    lines = getattr(path, "source_lines", None)
    if lines is not None:
        bad = _below_floor(robot, path.points)
        if bad:
            i, measure, value, floor = bad
            raise PathError(f"{where}: line {lines[i]}: point {_point(path.points[i], path.space)} "
                            f"is near a singularity of {robot.name}: {measure} = {value:.4g} < "
                            f"{floor:g} (--allow-near-singular accepts it)")
    s = np.linspace(0, 1, n)
    knots = getattr(path, "knots", None)
    if knots is not None:  # the spline between the rows, at 1/4, 1/2, 3/4 of every interval
        h = np.diff(knots)
        s = np.unique(np.concatenate([s, *(knots[:-1] + f * h for f in (0.25, 0.5, 0.75))]))
    p = path(s)
    bad = _below_floor(robot, p)
    if bad:
        i, measure, value, floor = bad
        raise PathError(f"{where}: point at s = {s[i]:.6g}, {_point(p[i], path.space)}, is "
                        f"near a singularity of {robot.name}: {measure} = {value:.4g} < "
                        f"{floor:g} (--allow-near-singular accepts it)")


def _below_floor(robot: Robot, p: np.ndarray):
    """(index, measure, value, floor) of the first point below a singularity floor, or None."""
    for measure, (values, floor) in robot.singularity_margins(p).items():
        bad = np.flatnonzero(~(values >= floor))
        if bad.size:
            return int(bad[0]), measure, float(values[bad[0]]), floor
    return None


ALL_FIXTURES = {**FIXTURES, **ARM_FIXTURES}
# every fixture names its robot: a new robot's fixtures come with their own table
FIXTURE_ROBOTS = {**dict.fromkeys(FIXTURES, FIXTURES_ROBOT), **ARM_FIXTURE_ROBOT}


def fixture_robots() -> list[str]:
    """The robots that have named fixtures."""
    return sorted(set(FIXTURE_ROBOTS.values()))


def _unknown(name: str) -> PathError:
    if name in RENAMED:
        return PathError(f"fixture {name!r} is now {RENAMED[name]!r} (the quintic through "
                         "ur5-reach's waypoints; it has no jerk limit unless one is given, e.g. --jmax)")
    return PathError(f"unknown fixture {name!r}; valid: {', '.join(ALL_FIXTURES)}")


def fixture_robot(name: str) -> str:
    """The robot a named fixture is for."""
    try:
        return FIXTURE_ROBOTS[name]
    except KeyError:
        raise _unknown(name) from None


def get_fixture(name: str) -> GeometricPath:
    if name in RENAMED:
        raise _unknown(name)
    try:
        return ALL_FIXTURES[name]()
    except KeyError:
        raise PathError(f"unknown fixture {name!r}; valid: {', '.join(ALL_FIXTURES)}") from None


def load_path(fixture: str | None = None, csv: str | None = None, robot: Robot | None = None,
              allow_near_singular: bool = False, smooth: float | None = None,
              interp: str = "cubic") -> GeometricPath:
    """A fixture by name or a CSV file, checked for reachability (and a user file for its distance
    to singularities) when a robot is given; `smooth`, `interp`: read_path_csv's smoothing
    tolerance and interpolant (cubic or quintic)."""
    if (fixture is None) == (csv is None):
        raise PathError("give exactly one of a fixture name or a CSV file")
    try:
        path = get_fixture(fixture) if fixture is not None else read_path_csv(csv, smooth, interp)
    except PathFileError as e:
        raise PathError(str(e)) from None
    if robot is not None:
        check_reachable(path, robot)
        if not allow_near_singular:
            check_singularities(path, robot)
    return path


__all__ = ["ALL_FIXTURES", "ARM_FIXTURES", "FIXTURES", "FunctionPath", "GeometricPath", "PathError",
           "SplinePath", "check_reachable", "check_singularities", "fixture_robot", "fixture_robots",
           "get_fixture", "load_path", "read_path_csv", "write_path_csv"]
