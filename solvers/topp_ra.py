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


class ToppraSolver(Solver):
    name = "toppra"
    backends = ("toppra",)
    family = "phase-plane"
    description = "TOPP-RA (toppra 0.6, seidel backend), exact path dynamics as constraints"
    supports = Supports(mixed_cost=False, final_time=False)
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
        sdd, sd, _ = algo.compute_parameterization(0.0, 0.0)
        code = getattr(algo.problem_data, "return_code", None)
        kind = map_status(TOPPRA_STATUS, getattr(code, "name", code))
        if kind != "optimal" or sd is None or np.any(~np.isfinite(sd)):
            return Solution(self.name, kind if kind != "optimal" else "failed",
                            message=f"toppra: {code}" + ("" if kind != "optimal" else
                                                         ", but no finite profile"))
        sd = np.maximum(sd, 0.0)
        T = float(np.sum(2 * np.diff(dyn.s) / np.maximum(sd[:-1] + sd[1:], 1e-300)))
        if not np.isfinite(T):  # a profile that never arrives is no answer
            return Solution(self.name, "failed", message=f"toppra: travel time {T} from {code}")
        return Solution(self.name, "optimal", s=dyn.s, sd=sd, claimed_cost=T,
                        info={"discretization": discretization})
