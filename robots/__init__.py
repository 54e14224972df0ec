"""Robot models.  Register a new robot in ROBOTS; solvers only use the `Robot` interface."""

from functools import partial

from robots.base import PathDynamics, Robot, UnreachableError
from robots.delta import Delta, DeltaParams
from robots.kinematic import Kinematic
from robots.serial import ARMS, SerialArm

ROBOTS = {"delta": Delta, "kinematic": Kinematic, **{a: partial(SerialArm, a) for a in ARMS}}


def get_robot(name: str = "delta", n_joints: int | None = None) -> Robot:
    """A robot by name; `n_joints` sizes the kinematic one (default 7)."""
    try:
        cls = ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; valid: {', '.join(ROBOTS)}") from None
    return cls(n_joints) if (cls is Kinematic and n_joints is not None) else cls()


__all__ = ["ROBOTS", "Delta", "DeltaParams", "Kinematic", "PathDynamics", "Robot", "SerialArm",
           "UnreachableError", "get_robot"]
