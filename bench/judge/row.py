"""Solve one problem with one solver and put the answer through the referee: one result row."""

from __future__ import annotations

import math
import os
import resource

from bench.judge.audit import audit_fields
from bench.judge.capture import library_output
from bench.judge.referee import BYTES_PER_NODE, judge
from solvers import REGISTRY, get_solver
from solvers.problem import Problem, Solution

MEMORY_SHARE = 0.25  # a row may use at most this share of the machine's memory ...
PROCESS_SHARE = 0.8  # ... and of what its address-space limit (ulimit -v) leaves free
# The dynamic programs' work, in transitions (pairs of speed levels on adjacent nodes, each checked
# against every limit): shin and singh measured 6e6 transitions/s on the 2-core reference machine
# under load, so 1e9 is a few minutes; the defaults are below 2e6.
WORK_BUDGET = 1e9


class MemoryLimitError(ValueError):
    pass


def machine_memory() -> int:
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def process_room() -> float:
    """Bytes this process may still map under its address-space limits (RLIMIT_AS, RLIMIT_DATA),
    inf without one: a limit counts the interpreter and its libraries already mapped."""
    room = math.inf
    for lim in (resource.RLIMIT_AS, resource.RLIMIT_DATA):
        soft = resource.getrlimit(lim)[0]
        if soft != resource.RLIM_INFINITY:
            room = min(room, soft - _mapped_bytes())
    return max(room, 0.0)


def _mapped_bytes() -> int:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def check_memory(solver_name: str, grid: int | None, nv: int | None = None, n_joints: int = 3,
                 where: str = "") -> None:
    """Refuse, before anything is allocated, a solve (and its judging) whose estimated peak memory
    exceeds MEMORY_SHARE of this machine's or PROCESS_SHARE of what the process limit leaves, or
    whose dynamic program would take more than WORK_BUDGET transitions."""
    cls = REGISTRY[solver_name]
    grid = grid or cls.params.get("grid", 100)
    nv = nv or cls.params.get("nv")
    size = f"grid {grid}" + (f" x nv {nv}" if nv else "")
    need = cls.memory_estimate(grid, nv, n_joints) + BYTES_PER_NODE * (grid + 1) * max(1, n_joints / 3)
    have = machine_memory()
    if need > MEMORY_SHARE * have:
        raise MemoryLimitError(f"{where}{solver_name} at {size} needs about {need / 2**30:.1f} GB "
                               f"(estimate), over {MEMORY_SHARE:.0%} of this machine's "
                               f"{have / 2**30:.1f} GB; choose a smaller grid")
    room = process_room()
    if need > PROCESS_SHARE * room:
        raise MemoryLimitError(f"{where}{solver_name} at {size} needs about {need / 2**30:.2f} GB "
                               f"(estimate), over {PROCESS_SHARE:.0%} of the {room / 2**30:.2f} GB "
                               "this process's memory limit (ulimit -v) leaves; choose a smaller "
                               "grid")
    work = cls.work_estimate(grid, nv)
    if work > WORK_BUDGET:
        raise MemoryLimitError(f"{where}{solver_name} at {size} takes about {work:.2g} transitions "
                               f"(estimate), over the budget of {WORK_BUDGET:.0e}; choose a smaller "
                               "grid or nv")


def row_from_solution(problem: Problem, sol: Solution, fixture: str, audit: bool = False) -> dict:
    """The result row; `audit`: with the dense second opinion of bench.judge.audit (audit_* keys,
    not results.csv columns)."""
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
        if audit:
            row.update(audit_fields(problem, sol.s, sol.sd, v, sol.sdd),
                       referee_within=bool(v.feasible or v.repair_scale > 0))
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
                    warmup: bool = True, audit: bool = False, **params) -> tuple[dict, Solution]:
    solver = get_solver(solver_name)
    full = solver.check_params(params)
    check_memory(solver_name, full.get("grid"), full.get("nv"), problem.robot.n_joints)
    with library_output() as printed:  # a library's own prints go to the row, not the terminal
        sol = solver.solve(problem, repeat=repeat, warmup=warmup, **params)
    row = row_from_solution(problem, sol, fixture, audit)
    said = printed.summary()
    if said:
        row["message"] = " | ".join(x for x in (row["message"], f"{solver_name} printed: {said}") if x)
    return row, sol
