"""Geometric paths: the named fixtures, user CSV paths, and the checks a path meets (reachable,
away from singularities).  This module only gathers them: paths.registry, paths.checks,
paths.csv_path and paths.base hold the code."""

from __future__ import annotations

from paths.arm_fixtures import ARM_FIXTURES
from paths.base import FunctionPath, GeometricPath
from paths.checks import PathError, check_reachable, check_singularities
from paths.csv_path import SplinePath, read_path_csv, write_path_csv
from paths.fixtures import FIXTURES
from paths.registry import ALL_FIXTURES, fixture_robot, fixture_robots, get_fixture, load_path

__all__ = ["ALL_FIXTURES", "ARM_FIXTURES", "FIXTURES", "FunctionPath", "GeometricPath", "PathError",
           "SplinePath", "check_reachable", "check_singularities", "fixture_robot", "fixture_robots",
           "get_fixture", "load_path", "read_path_csv", "write_path_csv"]
