"""Another machine's rounding, simulated: the perturbation test of issue 8."""

import numpy as np


class PerturbedRobot:
    """A robot whose path dynamics (m, c, g, q', q'') carry a seeded random relative error `rel`:
    a stand-in for another machine's rounding.  Deterministic per call (seeded by the s values)."""

    def __init__(self, base, rel: float = 1e-9, seed: int = 0):
        self.base, self.rel, self.seed = base, rel, seed
        self.name, self.n_joints = f"{base.name}~{rel:g}", base.n_joints
        self.default_tau_max, self.default_vmax = base.default_tau_max, base.default_vmax
        self.space, self.has_dynamics = base.space, base.has_dynamics

    def singularity_margins(self, p):
        return self.base.singularity_margins(p)

    def inverse_kinematics(self, p):
        return self.base.inverse_kinematics(p)

    def path_dynamics(self, p, dp, ddp, s=None):
        import dataclasses
        import zlib

        d = self.base.path_dynamics(p, dp, ddp, s=s)
        rng = np.random.default_rng([self.seed, zlib.crc32(np.asarray(d.s).tobytes())])
        return dataclasses.replace(d, **{k: getattr(d, k) * (1 + self.rel * rng.uniform(
            -1, 1, getattr(d, k).shape)) for k in ("dq", "ddq", "m", "c", "g")})


def perturbed_problem(problem, rel_dynamics=1e-9, rel_limits=1e-12, seed=0):
    """The same problem on another machine: dynamics off by 1e-9, limits by 1e-12 (relative)."""
    from solvers.problem import Problem

    rng = np.random.default_rng(seed)
    n = problem.robot.n_joints
    return Problem.make(PerturbedRobot(problem.robot, rel_dynamics, seed), problem.path,
                        tau_max=problem.tau_max * (1 + rel_limits * rng.uniform(-1, 1, n)),
                        vmax=problem.vmax * (1 + rel_limits * rng.uniform(-1, 1, n)),
                        kappa=problem.kappa, tf=problem.tf)


def assert_same_outcome(row, again, rel=1e-6):
    """No status may change and no verified cost may move by more than `rel` (issue 8)."""
    assert again["status"] == row["status"], (row["solver"], row["status"], again["status"],
                                              again["message"])
    assert again["feasible"] == row["feasible"], (row["solver"], again["message"])
    if row["cost"] is not None:
        assert abs(again["cost"] - row["cost"]) <= rel * abs(row["cost"]), (row["solver"],
                                                                             row["cost"], again["cost"])
