"""The checks a path meets before a problem is built: every point reachable by the robot, and (for a
user's file) far enough from its singularities; PathError names the fixture or file and the point."""

from __future__ import annotations

import numpy as np

from paths.base import GeometricPath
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
