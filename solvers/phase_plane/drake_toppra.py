"""drake-toppra: Drake's `Toppra` (pydrake.multibody.optimization, Pham & Pham 2018), called as
Drake's users call it.

`Toppra(path, plant, gridpoints)`, then `AddJointVelocityLimit(lo, hi)`, `AddJointAccelerationLimit
(lo, hi, discretization)` and, on the arms, `AddJointTorqueLimit(lo, hi, discretization)` through
Drake's own MultibodyPlant of the same URDF (solvers/phase_plane/drake_model.py), then
`SolvePathParameterization(s'_start, s'_end)`.  Drake solves each knot's LP with Clp.  The path is
ours exactly (a Trajectory subclass, drake_model.py); the grid is ours (`grid_rule=fixed`) or
Drake's `CalcGridPoints` with its default options (`grid_rule=drake`, `grid` then unused).

What it returns is s(t), a PiecewisePolynomial quadratic on each segment between our grid nodes
with s' = sqrt(x*) at the nodes and s'' = u* on the segment, x*_{k+1} = x*_k + 2 ds u*_k: constant
s'' per segment, which is our segment law, so its node speeds are the whole answer and its end
time is sum 2 ds / (s'_k + s'_k+1) (tests/test_drake_toppra.py samples both).

Failure: `SolvePathParameterization` returns None (C++ std::optional) and says why in an ERROR on
the `drake` logger; that message is the row's, its kind mapped by DRAKE_FAILURES.
"""

from __future__ import annotations

import numpy as np

from robots.base import PathDynamics
from solvers.base import Backend, Solver, Supports
from solvers.phase_plane.drake_model import drake_errors, exact_path_class, has_plant, plant_for
from solvers.problem import Problem, Solution

opt = Backend("pydrake.multibody.optimization")

# Drake's failure messages (toppra.cc) -> the suite's status; an unknown one is `failed`.  The
# backward pass finds no controllable set at a knot, or the start speed outside it: the
# discretised problem has no profile.  The forward pass cannot fail on an exact controllable set,
# so its LP failing, and NaN speeds, are numerical.
DRAKE_FAILURES = (
    ("bound of controllable set", "infeasible"),
    ("initial velocity not controllable", "infeasible"),
    ("maximum path acceleration", "failed"),
    ("numerical issues", "failed"),
)
# Drake 1.51.1 aborts the whole process (DRAKE_DEMAND in PiecewiseTrajectory) on a segment time
# below 2.2e-16 s (a later release returns None instead).  A segment time is ds / s', and Drake
# caps s'^2 at 1e16, so a grid step of at least MIN_STEP keeps every segment time above 1e-14 s.
MIN_STEP = 1e-6
DISCRETIZATIONS = {"interpolation": "kInterpolation", "collocation": "kCollocation"}


def failure_status(messages: list[str]) -> str:
    text = " ".join(messages).lower()
    return next((kind for key, kind in DRAKE_FAILURES if key in text), "failed")


def node_speeds(traj, problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """(s, s') at the nodes of Drake's s(t): each segment's start value and slope (its polynomial's
    constant and linear coefficients), and at the end the end speed Drake imposed (K_N = {s'_end^2})."""
    n = traj.get_number_of_segments()
    starts = [traj.start_time(k) for k in range(n)]
    s = np.array([traj.value(t)[0, 0] for t in starts] + [traj.value(traj.end_time())[0, 0]])
    sd = np.array([traj.EvalDerivative(t, 1)[0, 0] for t in starts] + [problem.sd_end])
    return s, sd


class DrakeToppra(Solver):
    name = "drake-toppra"
    # pydrake itself (the name a hidden package is), then the module that loads Drake's Toppra
    backends = ("pydrake", "pydrake.multibody.optimization")
    family = "phase-plane"
    description = "Drake's Toppra (pydrake 1.51, Clp), our exact path as a Drake Trajectory"
    supports = Supports(mixed_cost=False, final_time=False, boundary_speeds=True)
    params = {"grid": 400, "discretization": "interpolation", "grid_rule": "fixed"}
    bytes_per_node = 2e3

    def unsupported_reason(self, problem: Problem) -> str | None:
        why = super().unsupported_reason(problem)
        if why is None and problem.has_dynamics and not has_plant(problem):
            return (f"{problem.robot.name} has no Drake MultibodyPlant (no URDF), and Drake's "
                    f"Toppra states torque limits only through one")
        return why

    def grid_nodes(self, problem: Problem, grid: int, grid_rule: str = "fixed", **_) -> np.ndarray:
        if grid_rule == "fixed":
            return problem.grid(grid)
        path = exact_path_class()(problem, None, np.arange(problem.robot.n_joints))
        s = np.asarray(opt.Toppra.CalcGridPoints(path, opt.CalcGridPointsOptions()), float)
        return s.ravel()

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, discretization, grid_rule) -> Solution:
        step = float(np.min(np.diff(dyn.s)))
        if step < MIN_STEP:
            return Solution(self.name, "failed", message=f"grid step {step:.3g} < {MIN_STEP:g}: "
                            "Drake 1.51.1 aborts the process on a sub-epsilon segment time")
        plant, perm = plant_for(problem)
        path = exact_path_class()(problem, dyn, perm)  # held here: Toppra keeps only a reference
        kind = getattr(opt.ToppraDiscretization, DISCRETIZATIONS[discretization])
        tp = opt.Toppra(path, plant, dyn.s)
        tp.AddJointVelocityLimit(problem.v_lo[perm], problem.v_hi[perm])
        if problem.a_hi is not None:
            tp.AddJointAccelerationLimit(problem.a_lo[perm], problem.a_hi[perm], kind)
        if problem.has_dynamics:
            tp.AddJointTorqueLimit(problem.tau_lo[perm], problem.tau_hi[perm], kind)
        with drake_errors() as messages:
            traj = tp.SolvePathParameterization(problem.sd_start, problem.sd_end)
        info = {"discretization": discretization, "grid_rule": grid_rule, "grid_points": len(dyn.s)}
        if traj is None:
            why = "; ".join(messages) or "SolvePathParameterization returned None without a message"
            return Solution(self.name, failure_status(messages), message=f"drake: {why}", info=info)
        s, sd = node_speeds(traj, problem)
        if not np.allclose(s, dyn.s, rtol=0, atol=1e-12) or not np.all(np.isfinite(sd)):
            return Solution(self.name, "failed", info=info,
                            message="drake: s(t) does not pass through the grid nodes")
        T = float(traj.end_time() - traj.start_time())
        return Solution(self.name, "optimal", s=dyn.s, sd=np.maximum(sd, 0.0), claimed_cost=T,
                        info=info)
