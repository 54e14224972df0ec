"""Geometric paths: the named fixtures, user CSV paths, and a reachability check."""

from __future__ import annotations

import numpy as np

from paths.arm_fixtures import ARM_FIXTURE_ROBOT, ARM_FIXTURES
from paths.base import FunctionPath, Path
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


def check_reachable(path: Path, robot: Robot, n: int = 1001) -> None:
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


def check_singularities(path: Path, robot: Robot, n: int = 1001) -> None:
    """Raise PathError at the first of n samples where a singularity measure of `robot` drops below
    its floor (the same floors the random corpus keeps): near a singularity the path dynamics
    blow up, and a solver's answer there means nothing."""
    s = np.linspace(0, 1, n)
    p = path(s)
    for measure, (values, floor) in robot.singularity_margins(p).items():
        bad = np.flatnonzero(~(values >= floor))
        if bad.size:
            i = bad[0]
            where = getattr(path, "source", None) or f"fixture {path.name!r}"
            raise PathError(f"{where}: point at s = {s[i]:.4f}, {_point(p[i], path.space)}, is "
                            f"near a singularity of {robot.name}: {measure} = {values[i]:.4g} < "
                            f"{floor:g} (--allow-near-singular accepts it)")


ALL_FIXTURES = {**FIXTURES, **ARM_FIXTURES}
# every fixture names its robot: a new robot's fixtures come with their own table
FIXTURE_ROBOTS = {**dict.fromkeys(FIXTURES, FIXTURES_ROBOT), **ARM_FIXTURE_ROBOT}


def fixture_robots() -> list[str]:
    """The robots that have named fixtures."""
    return sorted(set(FIXTURE_ROBOTS.values()))


def fixture_robot(name: str) -> str:
    """The robot a named fixture is for."""
    try:
        return FIXTURE_ROBOTS[name]
    except KeyError:
        raise PathError(f"unknown fixture {name!r}; valid: {', '.join(ALL_FIXTURES)}") from None


def get_fixture(name: str) -> Path:
    try:
        return ALL_FIXTURES[name]()
    except KeyError:
        raise PathError(f"unknown fixture {name!r}; valid: {', '.join(ALL_FIXTURES)}") from None


def load_path(fixture: str | None = None, csv: str | None = None, robot: Robot | None = None,
              allow_near_singular: bool = False, smooth: float | None = None) -> Path:
    """A fixture by name or a CSV file, checked for reachability (and a user file for its distance
    to singularities) when a robot is given; `smooth`: read_path_csv's smoothing tolerance."""
    if (fixture is None) == (csv is None):
        raise PathError("give exactly one of a fixture name or a CSV file")
    try:
        path = get_fixture(fixture) if fixture is not None else read_path_csv(csv, smooth)
    except PathFileError as e:
        raise PathError(str(e)) from None
    if robot is not None:
        check_reachable(path, robot)
        if not allow_near_singular:
            check_singularities(path, robot)
    return path


__all__ = ["ALL_FIXTURES", "ARM_FIXTURES", "FIXTURES", "FunctionPath", "Path", "PathError",
           "SplinePath", "check_reachable", "check_singularities", "fixture_robot", "fixture_robots",
           "get_fixture", "load_path", "read_path_csv", "write_path_csv"]
