"""The named fixtures (each with its robot) and load_path: a fixture by name or a user's CSV,
checked by paths.checks."""

from __future__ import annotations

from paths.arm_fixtures import ARM_FIXTURE_ROBOT, ARM_FIXTURES, RENAMED
from paths.base import GeometricPath
from paths.checks import PathError, check_reachable, check_singularities
from paths.csv_path import PathFileError, read_path_csv
from paths.fixtures import FIXTURES, FIXTURES_ROBOT
from robots.base import Robot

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
        raise _unknown(name) from None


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
