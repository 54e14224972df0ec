"""Robot models.  Register a new robot in ROBOTS; solvers only use the `Robot` interface."""

from robots.base import PathDynamics, Robot, UnreachableError
from robots.delta import Delta, DeltaParams

ROBOTS = {"delta": Delta}


def get_robot(name: str = "delta") -> Robot:
    try:
        return ROBOTS[name]()
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; valid: {', '.join(ROBOTS)}") from None


__all__ = ["ROBOTS", "Delta", "DeltaParams", "PathDynamics", "Robot", "UnreachableError",
           "get_robot"]
