"""What Drake's `Toppra` is handed: the problem's own path as a Drake `Trajectory`, and a
`MultibodyPlant`.

The path is a Python subclass of `pydrake.trajectories.Trajectory` (pydrake supports it: do_value,
DoEvalDerivative, do_rows, ..., and __deepcopy__ for Clone), on Drake's time axis t = s in [0, 1].
Its value and first two derivatives are q(s), q'(s), q''(s) of the robot model itself: at the grid
nodes the dynamics the solver was handed, anywhere else (CalcGridPoints' midpoints, a user's
PathParameterizedTrajectory) `Problem.dynamics` at that s.  No fit, so Drake sees our path.

The plant: for the serial arms (robots.serial) Drake's own parse of the same URDF, fingers welded
at their neutral position as Pinocchio's reduced model locks them, so `AddJointTorqueLimit` works
from Drake's dynamics.  Every other robot gets a placeholder chain of revolute joints with the
robot's joint count: Toppra needs a plant of the path's size, but its joint velocity and
acceleration limits read only the path.  Drake's Toppra keeps references to both, without keeping
them alive from Python (a temporary path segfaults): the caller holds them.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from functools import cache

import numpy as np

from robots.base import PathDynamics
from robots.serial import ARMS, urdf_root
from solvers.base import Backend
from solvers.problem import Problem

trajectories = Backend("pydrake.trajectories")
mbp = Backend("pydrake.multibody.plant")
tree = Backend("pydrake.multibody.tree")
parsing = Backend("pydrake.multibody.parsing")


@contextmanager
def drake_errors():
    """The messages Drake logs at ERROR (and above) while the block runs."""
    messages = []

    class Collect(logging.Handler):
        def emit(self, record):
            messages.append(record.getMessage())

    logger, handler = logging.getLogger("drake"), Collect(logging.ERROR)
    logger.addHandler(handler)
    was = logger.propagate
    logger.propagate = False  # ours to report, not stderr's
    try:
        yield messages
    finally:
        logger.removeHandler(handler)
        logger.propagate = was


@cache
def exact_path_class():
    """The Trajectory subclass, defined on first use (pydrake is a backend, imported lazily)."""

    class ExactPath(trajectories.Trajectory):
        """q(s) of `problem` with its exact q'(s) and q''(s); rows in the plant's joint order
        (`perm`: plant position i is the problem's joint perm[i])."""

        def __init__(self, problem: Problem, dyn: PathDynamics | None, perm):
            trajectories.Trajectory.__init__(self)
            self.problem, self.dyn, self.perm = problem, dyn, np.asarray(perm, int)
            self._node = {} if dyn is None else {float(s): k for k, s in enumerate(dyn.s)}
            self._memo = {}

        def __deepcopy__(self, memo):  # Drake's Clone(): the problem and its dynamics are immutable
            return ExactPath(self.problem, self.dyn, self.perm)

        def _derivs(self, t: float):
            t = float(t)
            if t not in self._memo:
                k = self._node.get(t)
                if k is not None:
                    d, k = self.dyn, k
                else:
                    d, k = self.problem.dynamics(np.array([min(max(t, 0.0), 1.0)])), 0
                self._memo[t] = tuple(x[k][self.perm].reshape(-1, 1) for x in (d.q, d.dq, d.ddq))
            return self._memo[t]

        def do_value(self, t):
            return self._derivs(t)[0]

        def do_has_derivative(self):
            return True

        def DoEvalDerivative(self, t, derivative_order):
            if derivative_order > 2:
                raise ValueError("the exact path has derivatives up to q'' only")
            return self._derivs(t)[derivative_order]

        def do_rows(self):
            return self.problem.robot.n_joints

        def do_cols(self):
            return 1

        def do_start_time(self):
            return 0.0

        def do_end_time(self):
            return 1.0

    return ExactPath


def _locked_urdf(text: str, locked: tuple[str, ...]) -> tuple[str, str]:
    """(the URDF with the `locked` joints made fixed at their origin -- Pinocchio's reduced model at
    neutral, q = 0 -- their mimic tags dropped, the root link: the one that is no joint's child)."""
    root = ET.fromstring(text)
    joints = root.findall("joint")  # top level only (a <transmission> names joints too)
    for j in joints:
        if j.get("name") in locked:
            j.set("type", "fixed")
            for tag in ("mimic", "limit", "axis", "dynamics"):
                for e in j.findall(tag):
                    j.remove(e)
    children = {j.find("child").get("link") for j in joints}
    base = next(x.get("name") for x in root.findall("link") if x.get("name") not in children)
    return ET.tostring(root, encoding="unicode"), base


@cache
def arm_plant(name: str, joint_names: tuple[str, ...]):
    """(plant, perm) for a serial arm: Drake's MultibodyPlant from the same URDF with the joints
    Pinocchio locks fixed, and perm[i] = our joint at plant position i."""
    rel, locked = ARMS[name]
    text, base = _locked_urdf((urdf_root() / rel).read_text(), locked)
    plant = mbp.MultibodyPlant(0.0)
    parser = parsing.Parser(plant)
    parser.package_map().Add("example-robot-data", str(urdf_root().parent))
    with drake_errors():  # its warnings on URDF tags it ignores (safety_controller) are noise here
        model = parser.AddModelsFromString(text, "urdf")[0]
    if base != "world":  # Pinocchio fixes the URDF's root; Drake would float it
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base, model))
    plant.Finalize()
    starts = {plant.GetJointByName(j, model).position_start(): i for i, j in enumerate(joint_names)}
    if sorted(starts) != list(range(plant.num_positions())):
        raise ValueError(f"{name}: Drake's plant has {plant.num_positions()} positions, the model "
                         f"{len(joint_names)} joints")
    return plant, [starts[i] for i in range(plant.num_positions())]


@cache
def placeholder_plant(n_joints: int):
    """A chain of n revolute joints, for robots without a Drake model (kinematic limits only)."""
    plant = mbp.MultibodyPlant(0.0)
    inertia = tree.SpatialInertia(1.0, np.zeros(3), tree.UnitInertia(1.0, 1.0, 1.0))
    parent = plant.world_body()
    for i in range(n_joints):
        body = plant.AddRigidBody(f"link{i}", inertia)
        plant.AddJoint(tree.RevoluteJoint(f"joint{i}", parent.body_frame(), body.body_frame(),
                                          [0.0, 0.0, 1.0]))
        parent = body
    plant.Finalize()
    return plant, list(range(n_joints))


def has_plant(problem: Problem) -> bool:
    """Whether the problem's robot has a Drake model (a URDF that Drake parses)."""
    return problem.robot.name in ARMS and hasattr(problem.robot, "joint_names")


def plant_for(problem: Problem):
    """(plant, perm): the arm's own plant, or for any other robot a placeholder chain."""
    if has_plant(problem):
        return arm_plant(problem.robot.name, tuple(problem.robot.joint_names))
    return placeholder_plant(problem.robot.n_joints)
