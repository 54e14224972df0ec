"""The Bobrow phase-plane family through the `toppra` package (TOPP-RA, Pham & Pham 2018).

The robot's path dynamics become a toppra `LinearConstraint` (a u + b x + c in F v <= h with
u = s'', x = s'^2: a = m, b = c, c = g, |tau| <= tau_max), joint velocities a
`JointVelocityConstraint` on the exact q'(s).  Time-optimal only.  Only toppra's `seidel` backend
works from a plain pip install (REFERENCE.md section 3), so that is the one used.
"""

from __future__ import annotations

import logging
from functools import cache

import numpy as np

from robots.base import PathDynamics
from solvers.base import Solver, Supports
from solvers.problem import Problem, Solution
from solvers.status_map import map_status

logging.getLogger("toppra").setLevel(logging.ERROR)  # its per-call INFO chatter, not its errors

# every toppra ParameterizationReturnCode member -> the suite's status (unknown ones: `failed`)
TOPPRA_STATUS = {"Ok": "optimal", "FailUncontrollable": "infeasible", "ErrUnknown": "failed",
                 "ErrShortPath": "failed", "ErrForwardPassFail": "failed"}


@cache
def _toppra():
    """toppra's modules and our two classes on its bases, built on first use (toppra is this
    solver's backend: a machine without it still runs every other solver)."""
    import toppra.algorithm as talgo
    import toppra.constraint as tc
    from toppra.interpolator import AbstractGeometricPath

    class _ExactJointPath(AbstractGeometricPath):
        """q(s), q'(s), q''(s) straight from the robot model (no re-interpolation)."""

        def __init__(self, problem: Problem, dyn: PathDynamics):
            self.problem, self.dyn = problem, dyn

        def __call__(self, ss, order=0):
            ss = np.atleast_1d(np.asarray(ss, float))
            d = self.dyn if (len(ss) == len(self.dyn.s) and np.array_equal(ss, self.dyn.s)) \
                else self.problem.dynamics(ss)
            return (d.q, d.dq, d.ddq)[order]

        @property
        def dof(self):
            return self.problem.robot.n_joints

        @property
        def path_interval(self):
            return np.array([0.0, 1.0])


    class _PathLimitConstraint(tc.LinearConstraint):
        """Every limit row |a(s) s'' + b(s) s'^2 + c(s)| <= h (torques, joint accelerations) with the
        exact path dynamics at the gridpoints: toppra's canonical linear form, F (a u + b x + c) <= g."""

        def __init__(self, problem: Problem, dyn: PathDynamics, discretization):
            super().__init__()
            self.problem, self.dyn = problem, dyn
            h = problem.limit_rows(dyn).h
            r = len(h)
            self.F = np.vstack([np.eye(r), -np.eye(r)])
            self.h = np.concatenate([h, h])
            self.identical = True
            self.set_discretization_type(discretization)

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            d = path.dyn if np.array_equal(gridpoints, path.dyn.s) else self.problem.dynamics(gridpoints)
            rows = self.problem.limit_rows(d)
            a, b, c = rows.a, rows.b, rows.c
            if self.discretization_type == tc.DiscretizationType.Interpolation:
                return tc.canlinear_colloc_to_interpolate(a, b, c, self.F, self.h, None, None,
                                                          gridpoints, identical=True)
            return a, b, c, self.F, self.h, None, None

    return talgo, tc, _ExactJointPath, _PathLimitConstraint


def _why(problem: Problem, K) -> str:
    """toppra's own reason, read off its controllable sets K (s'^2 intervals from which sd_end can
    be reached): none at all, or a start speed outside the one at s = 0."""
    K = None if K is None else np.asarray(K, float)
    if K is None or np.isnan(K).any():
        return f"no profile reaches the end speed sd_end = {problem.sd_end:.6g} (empty controllable set)"
    if K[0, 0] <= problem.sd_start**2 <= K[0, 1]:
        return "its forward pass failed inside the controllable sets (numerical)"
    lo, hi = np.sqrt(np.maximum(K[0], 0.0))
    return (f"the start speed sd_start = {problem.sd_start:.6g} is outside the speeds from which "
            f"the end speed can be reached, s' in [{lo:.6g}, {hi:.6g}] at s = 0")


class Toppra(Solver):
    name = "toppra"
    backends = ("toppra",)
    family = "phase-plane"
    description = "TOPP-RA (toppra 0.6, seidel backend), exact path dynamics as constraints"
    supports = Supports(mixed_cost=False, final_time=False, boundary_speeds=True)
    params = {"grid": 400, "discretization": "interpolation"}
    bytes_per_node = 1.5e3

    def _solve(self, problem: Problem, dyn: PathDynamics, grid, discretization) -> Solution:
        talgo, tc, _ExactJointPath, _PathLimitConstraint = _toppra()
        kinds = {"collocation": tc.DiscretizationType.Collocation,
                 "interpolation": tc.DiscretizationType.Interpolation}
        if discretization not in kinds:
            raise ValueError(f"discretization must be one of {sorted(kinds)}")
        kind = kinds[discretization]
        path = _ExactJointPath(problem, dyn)
        vel = tc.JointVelocityConstraint(np.stack([problem.v_lo, problem.v_hi], axis=1))
        vel.set_discretization_type(kind)
        rows = _PathLimitConstraint(problem, dyn, kind)
        constraints = [vel, rows] if len(rows.h) else [vel]  # a kinematic problem may have none
        algo = talgo.TOPPRA(constraints, path, gridpoints=dyn.s, solver_wrapper="seidel",
                            parametrizer="ParametrizeConstAccel")
        # toppra takes the boundary path speeds s' themselves (it squares them)
        sdd, sd, _, K = algo.compute_parameterization(problem.sd_start, problem.sd_end,
                                                      return_data=True)
        code = getattr(algo.problem_data, "return_code", None)
        kind = map_status(TOPPRA_STATUS, getattr(code, "name", code))
        if kind != "optimal" or sd is None or np.any(~np.isfinite(sd)):
            return Solution(self.name, kind if kind != "optimal" else "failed",
                            message=f"toppra: {code}; {_why(problem, K)}")
        sd = np.maximum(sd, 0.0)
        T = float(np.sum(2 * np.diff(dyn.s) / np.maximum(sd[:-1] + sd[1:], 1e-300)))
        if not np.isfinite(T):  # a profile that never arrives is no answer
            return Solution(self.name, "failed", message=f"toppra: travel time {T} from {code}")
        return Solution(self.name, "optimal", s=dyn.s, sd=sd, claimed_cost=T,
                        info={"discretization": discretization})
