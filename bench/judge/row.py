"""Solve one problem with one solver and put the answer through the referee: one result row."""

from __future__ import annotations

import math
import os

from bench.judge.referee import BYTES_PER_NODE, judge
from solvers import REGISTRY, get_solver
from solvers.problem import Problem, Solution

MEMORY_SHARE = 0.25  # a row may use at most this share of the machine's memory


class MemoryLimitError(ValueError):
    pass


def machine_memory() -> int:
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def check_memory(solver_name: str, grid: int | None, nv: int | None = None, n_joints: int = 3,
                 where: str = "") -> None:
    """Refuse, before anything is allocated, a solve (and its judging) whose estimated peak memory
    exceeds MEMORY_SHARE of this machine's."""
    cls = REGISTRY[solver_name]
    grid = grid or cls.params.get("grid", 100)
    nv = nv or cls.params.get("nv")
    need = cls.memory_estimate(grid, nv, n_joints) + BYTES_PER_NODE * (grid + 1) * max(1, n_joints / 3)
    have = machine_memory()
    if need > MEMORY_SHARE * have:
        size = f"grid {grid}" + (f" x nv {nv}" if nv else "")
        raise MemoryLimitError(f"{where}{solver_name} at {size} needs about {need / 2**30:.1f} GB "
                               f"(estimate), over {MEMORY_SHARE:.0%} of this machine's "
                               f"{have / 2**30:.1f} GB; choose a smaller grid")


def row_from_solution(problem: Problem, sol: Solution, fixture: str) -> dict:
    params = sol.info.get("params", {})
    row = {
        "solver": sol.solver, "fixture": fixture, "grid": params.get("grid"),
        "nv": params.get("nv"), "kappa": problem.kappa, "tf": problem.tf,
        "sd_start": problem.sd_start, "sd_end": problem.sd_end,  # boundary path speeds (0: rest)
        "status": sol.status, "message": sol.message,
        "claimed_cost": _num(sol.claimed_cost), "cost": None, "travel_time": None,
        "feasible": False, "max_torque_ratio": None, "max_velocity_ratio": None,
        "max_accel_ratio": None, "max_jerk_ratio": None,
        "repair_scale": None, "compute_s": _num(sol.compute_s), "setup_s": _num(sol.setup_s),
        "repeats": sol.info.get("repeats"),
    }
    for k in ("ref_joint", "criterion_joint", "best_joint", "abs_diff_sums_deg", "joint_costs"):
        if k in sol.info:
            row[k] = sol.info[k]
    verdicts = {}  # by profile identity: singh-all's best profile is judged once, not twice
    if "joint_profiles" in sol.info:  # singh-all: the referee's cost for every reference joint
        for sd in sol.info["joint_profiles"].values():
            if sd is not None:
                verdicts[id(sd)] = judge(problem, sol.s, sd)
        row["joint_costs_verified"] = {
            j: (_num(verdicts[id(sd)].verified_cost) if sd is not None else None)
            for j, sd in sol.info["joint_profiles"].items()}
        # how many of those profiles the referee had to slow down (not a results.csv column)
        row["joint_profiles_repaired"] = sum(
            1 for sd in sol.info["joint_profiles"].values()
            if sd is not None and verdicts[id(sd)].repair_scale < 1)
    if sol.has_profile:
        v = verdicts.get(id(sol.sd)) or judge(problem, sol.s, sol.sd, sdd=sol.sdd)
        row.update(cost=_num(v.verified_cost), travel_time=_num(v.travel_time),
                   feasible=bool(v.feasible), max_torque_ratio=_num(v.max_torque_ratio),
                   max_velocity_ratio=_num(v.max_velocity_ratio),
                   max_accel_ratio=_num(v.max_accel_ratio), max_jerk_ratio=_num(v.max_jerk_ratio),
                   repair_scale=_num(v.repair_scale))
        if v.message and not row["message"]:
            row["message"] = v.message
        elif v.message:
            row["message"] += f" | referee: {v.message}"
    return row


def _num(x):
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else (x if math.isfinite(x) else None)


def solve_and_judge(problem: Problem, solver_name: str, fixture: str, repeat: int = 1,
                    warmup: bool = True, **params) -> tuple[dict, Solution]:
    solver = get_solver(solver_name)
    full = solver.check_params(params)
    check_memory(solver_name, full.get("grid"), full.get("nv"), problem.robot.n_joints)
    sol = solver.solve(problem, repeat=repeat, warmup=warmup, **params)
    return row_from_solution(problem, sol, fixture), sol
