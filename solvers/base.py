"""The solver interface: one small base class, one file per method (benchopt style).

An adapter declares `name`, `supports` and `params` (grid parameters with defaults) and implements
one method, `_solve(problem, dyn, **params) -> Solution`, which receives the path dynamics already
evaluated on its grid (`grid_nodes`).  `Solver.solve` refuses what the solver does not take
(`unsupported`), answers `infeasible` with the reason when `solvers.feasibility` proves it, times
the set-up (path dynamics) apart from the solve, repeats the solve for a median, and turns any
exception into a `failed` solution so a sweep never stops because one solver broke.
"""

from __future__ import annotations

import importlib
import time
import traceback
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from robots.base import PathDynamics
from solvers.feasibility import infeasible_reason
from solvers.problem import JUDGE_POINTS, Problem, Solution


# --- the rule of every solver parameter besides grid/nv, by name (the same name means the same
# thing in every solver): each returns the value normalised, or raises ValueError(what it must be)
def _whole(low: int):
    def rule(v):
        if isinstance(v, bool) or not isinstance(v, int | np.integer | str):
            raise ValueError(f"a whole number >= {low}")
        try:
            v = int(v)
        except ValueError:
            raise ValueError(f"a whole number >= {low}") from None
        if v < low:
            raise ValueError(f"a whole number >= {low}")
        return v
    return rule


def _number(low: float, high: float, low_open: bool = False, high_open: bool = False):
    span = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"

    def rule(v):
        if isinstance(v, bool):
            raise ValueError(f"a number in {span}")
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"a number in {span}") from None
        if not (v > low if low_open else v >= low) or not (v < high if high_open else v <= high):
            raise ValueError(f"a number in {span}")
        return v
    return rule


def _choice(*options: str):
    def rule(v):
        if v not in options:
            raise ValueError(f"one of {', '.join(options)}")
        return v
    return rule


def _numbers(kind, what: str):
    """A tuple (or a comma-separated text from the command line) of values of one rule."""
    def rule(v):
        items = v.split(",") if isinstance(v, str) else v
        items = list(items) if isinstance(items, list | tuple | np.ndarray) else [items]
        try:
            out = tuple(kind(x) for x in items)
        except ValueError:
            raise ValueError(what) from None
        if not out:
            raise ValueError(what)
        return out
    return rule


def _points_inside(v):
    """`interior`: how many points inside each segment the limit rows hold at (solvers.
    socp_interior); socp3-clarabel's True / False are the referee's points / none."""
    if isinstance(v, bool | np.bool_):
        return JUDGE_POINTS if v else 0
    return _whole(0)(v)


def _flag(v):
    """A yes / no parameter: a bool, or true / false (1 / 0) from the command line."""
    if isinstance(v, bool | np.bool_):
        return bool(v)
    text = str(v).strip().lower() if isinstance(v, str | int | np.integer) else None
    if text in ("true", "1", "yes"):
        return True
    if text in ("false", "0", "no"):
        return False
    raise ValueError("true or false")


def _optional(rule):
    return lambda v: None if v is None else rule(v)


PARAM_RULES = {
    "ref_joint": _optional(_whole(1)),  # 1-based; checked against the robot by check_problem_params
    "turn_floor": _number(0, 1, high_open=True),
    "check": _choice("interior", "nodes"),  # solvers.dp.core.CHECKS
    "segment_time": _choice("eq15", "path"),  # solvers.dp.singh.SEGMENT_TIMES
    "level_top": _optional(_numbers(_number(0, np.inf, low_open=True, high_open=True),
                                    "positive finite joint speeds, one per joint")),
    "discretization": _choice("collocation", "interpolation"),
    "grid_rule": _choice("fixed", "drake"),  # our grid, or Drake's Toppra.CalcGridPoints
    "passes": _whole(1),
    "shrink": _number(0, 1, low_open=True),
    "tol": _number(0, 1, high_open=True),
    "interior": _points_inside,  # limit rows at that many points inside every segment
    "lazy": _flag,  # the SOCPs' interior rows entering only where broken (solvers.socp.interior)
    "certify": _flag,  # ra-certified, socp-*: rows tightened to hold on the whole segment, or at points
    "guide": _choice("band", "ra"),  # idp's first guide: solvers.dp.idp_guide.GUIDES
    "kkt": _choice("banded", "clarabel"),  # socp3-clarabel's passes at kappa = 1: solvers.third_order
    "grid_schedule": _numbers(_whole(1), "whole divisors of the grid, descending, ending in 1"),
}


class Backend:
    """A solver's package, imported on first use: a module that names its backend this way loads
    without it, so a missing or broken package disables only the solvers that need it."""

    def __init__(self, module: str):
        self.module = module

    def __getattr__(self, attr):
        return getattr(importlib.import_module(self.module), attr)


@dataclass(frozen=True)
class Supports:
    mixed_cost: bool = True  # kappa < 1
    final_time: bool = False  # a deadline tf
    velocity_limits: bool = True  # v_lo <= q' s' <= v_hi
    torque_limits: bool = True  # rows lo <= m s'' + c s'^2 + g <= hi
    accel_limits: bool = True  # rows lo <= q' s'' + q'' s'^2 <= hi
    jerk_limits: bool = False  # third order: j_lo <= joint jerk <= j_hi (needs a C3 path)
    boundary_speeds: bool = False  # s' != 0 at s = 0 or s = 1


class Solver(ABC):
    name: str = ""
    family: str = ""
    description: str = ""
    supports: Supports = Supports()
    params: dict = {"grid": 100}  # defaults; "grid" is the number of path segments
    # peak memory of one solve, for a refusal before anything is allocated (bench.judge.row):
    # bytes per grid node, and for a DP per (node, speed level); measured on the 3-joint DELTA
    # with 25 % added, and scaled by the joint count
    bytes_per_node: float = 2e3
    bytes_per_cell: float = 0.0
    backends: tuple[str, ...] = ()  # the packages it imports (lazily, through `Backend`)

    @classmethod
    def unavailable(cls) -> str | None:
        """Why this solver cannot run here (a backend that does not import), or None."""
        for module in cls.backends:
            try:
                importlib.import_module(module)
            except Exception as e:  # noqa: BLE001 -- any import failure disables the solver
                return f"{cls.name} needs the package {module}, which does not import here " \
                       f"({type(e).__name__}: {e})"
        return None

    @classmethod
    def memory_estimate(cls, grid: int, nv: int | None = None, n_joints: int = 3) -> float:
        cells = (grid + 1) * (nv or 0)
        return (cls.bytes_per_node * (grid + 1) + cls.bytes_per_cell * cells) * max(1.0, n_joints / 3)

    @classmethod
    def work_estimate(cls, grid: int, nv: int | None = None) -> float:
        """Transitions a dynamic program examines (pairs of levels on adjacent nodes): grid nv^2
        for a DP over speed levels (bytes_per_cell > 0), 0 for the others (their work grows
        like their memory, which is checked)."""
        return float(grid) * (nv or 0) ** 2 if cls.bytes_per_cell else 0.0

    def grid_nodes(self, problem: Problem, grid: int, **_) -> np.ndarray:
        return problem.grid(grid)

    def check_param(self, key: str, value):
        """One parameter's value, checked by its rule (PARAM_RULES) and normalised (a text from
        the command line to its type); a ValueError names the solver and the parameter."""
        rule = PARAM_RULES.get(key)
        if rule is None or value is None and self.params.get(key) is None:
            return value
        try:
            return rule(value)
        except (ValueError, TypeError) as e:
            raise ValueError(f"{self.name}: {key} must be {e}, got {value!r}") from None

    def check_params(self, params: dict) -> dict:
        unknown = set(params) - set(self.params)
        if unknown:
            raise ValueError(f"{self.name}: unknown parameter(s) {sorted(unknown)}; "
                             f"valid: {sorted(self.params)}")
        full = {**self.params, **{k: v for k, v in params.items() if v is not None}}
        for k in ("grid", "nv"):
            if k in full and (not isinstance(full[k], int | np.integer) or full[k] < 2):
                raise ValueError(f"{self.name}: {k} must be an integer >= 2, got {full[k]!r}")
        out = {k: self.check_param(k, v) for k, v in full.items()}
        if out.get("certify") and out.get("interior") == 1:  # the chord bound needs three points
            raise ValueError(f"{self.name}: certify needs interior >= 2 (or 0: the nodes only), "
                             f"got interior=1; or certify=false")
        return out

    def check_problem_params(self, problem: Problem, params: dict) -> None:
        """What a parameter must be for this problem: a reference joint of its robot, a level
        top per joint.  A ValueError (bad input, not a failed solve)."""
        n = problem.robot.n_joints
        ref = params.get("ref_joint")
        if ref is not None and not 1 <= ref <= n:
            raise ValueError(f"{self.name}: ref_joint must be 1..{n} for {problem.robot.name}, "
                             f"got {ref}")
        top = params.get("level_top")
        if top is not None and len(top) != n:
            raise ValueError(f"{self.name}: level_top needs {n} joint speeds, got {len(top)}")

    def unsupported_reason(self, problem: Problem) -> str | None:
        missing = self.unavailable()
        if missing:
            return missing
        if problem.kappa < 1 and not self.supports.mixed_cost:
            return f"{self.name} is time-optimal only (kappa = 1)"
        if problem.kappa < 1 and not problem.has_dynamics:
            return "kappa < 1 needs torques: this problem has no dynamics (kinematic limits only)"
        if problem.a_hi is not None and not self.supports.accel_limits:
            return f"{self.name} does not take joint acceleration limits"
        if problem.tf is not None and not self.supports.final_time:
            return f"{self.name} does not take a final time"
        if problem.j_hi is not None and not self.supports.jerk_limits:
            return f"{self.name} is second order: it cannot state joint jerk limits"
        if (problem.sd_start or problem.sd_end) and not self.supports.boundary_speeds:
            return f"{self.name} solves rest to rest only (no boundary path speeds)"
        return None

    @abstractmethod
    def _solve(self, problem: Problem, dyn: PathDynamics, **params) -> Solution:
        """Solve on the grid whose dynamics are `dyn`; return a Solution (without timings)."""

    def solve(self, problem: Problem, repeat: int = 1, warmup: bool = True, **params) -> Solution:
        """Validate, set up, solve (warm-up + `repeat` timed calls), never raise for the problem."""
        params = self.check_params(params)
        self.check_problem_params(problem, params)
        why = self.unsupported_reason(problem)
        if why:
            return Solution(self.name, "unsupported", message=why, info={"params": params})
        try:
            # what the limits forbid at single points of the path is proved before any solve: the
            # same one-line reason from every solver (one that cannot take the problem said so above)
            reason = infeasible_reason(problem)
            if reason:
                return Solution(self.name, "infeasible", message=reason,
                                info={"params": params, "precheck": True})
            t0 = time.perf_counter()
            s = self.grid_nodes(problem, **params)
            dyn = problem.node_dynamics(s)
            setup = time.perf_counter() - t0
            times, sol = [], None
            # the warm-up call pays for JIT loading and imports inside the peers' packages
            for _ in range(max(1, repeat) + (1 if warmup else 0)):
                t0 = time.perf_counter()
                sol = self._solve(problem, dyn, **params)
                times.append(time.perf_counter() - t0)
            if warmup:
                times = times[1:]
        except Exception as e:  # noqa: BLE001 -- recorded, the sweep goes on
            return Solution(self.name, "failed", message=f"{type(e).__name__}: {e}",
                            info={"params": params, "traceback": traceback.format_exc(limit=4)})
        sol.solver = self.name
        sol.compute_s = float(np.median(times))
        sol.setup_s = setup
        sol.info.setdefault("params", params)
        sol.info["repeats"] = len(times)
        return sol
