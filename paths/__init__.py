"""Geometric paths: the named fixtures, user CSV paths, and a reachability check."""

from __future__ import annotations

import numpy as np

from paths.base import FunctionPath, Path
from paths.csv_path import PathFileError, SplinePath, read_path_csv, write_path_csv
from paths.fixtures import FIXTURES
from robots.base import Robot, UnreachableError


class PathError(ValueError):
    """Bad path input: the message names the fixture or file and the offending point."""


def check_reachable(path: Path, robot: Robot, n: int = 1001) -> None:
    """Raise PathError naming the first unreachable point (CSV row, or s value) of `path`."""
    lines = getattr(path, "source_lines", None)
    if lines is not None:  # user file: check each given row first, naming its line
        try:
            robot.inverse_kinematics(path.points)
        except UnreachableError as e:
            x, y, z = e.point
            raise PathError(f"{path.source}: line {lines[e.index]}: point ({x:.4f}, {y:.4f}, "
                            f"{z:.4f}) m is unreachable for {robot.name}") from None
    s = np.linspace(0, 1, n)
    try:
        robot.inverse_kinematics(path(s))
    except UnreachableError as e:
        x, y, z = e.point
        where = getattr(path, "source", None) or f"fixture {path.name!r}"
        raise PathError(f"{where}: point at s = {s[e.index]:.4f}, ({x:.4f}, {y:.4f}, {z:.4f}) m, "
                        f"is unreachable for {robot.name}") from None


def get_fixture(name: str) -> Path:
    try:
        return FIXTURES[name]()
    except KeyError:
        raise PathError(f"unknown fixture {name!r}; valid: {', '.join(FIXTURES)}") from None


def load_path(fixture: str | None = None, csv: str | None = None,
              robot: Robot | None = None) -> Path:
    """A fixture by name or a CSV file, checked for reachability when a robot is given."""
    if (fixture is None) == (csv is None):
        raise PathError("give exactly one of a fixture name or a CSV file")
    try:
        path = get_fixture(fixture) if fixture else read_path_csv(csv)
    except PathFileError as e:
        raise PathError(str(e)) from None
    if robot is not None:
        check_reachable(path, robot)
    return path


__all__ = ["FIXTURES", "FunctionPath", "Path", "PathError", "SplinePath", "check_reachable",
           "get_fixture", "load_path", "read_path_csv", "write_path_csv"]
