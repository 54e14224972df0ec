"""The checks a sweep configuration's parts share: its error, the value tests, the [solvers.NAME]
tables, the limits tables and the [reference] table.  bench.sweep.config reads a whole file with
them, bench.sweep.config_paths its [[paths]] entries, which carry tables of the same shapes."""

from __future__ import annotations

import math
from pathlib import Path

from bench.judge.row import check_memory
from solvers import REGISTRY
from solvers.problem import Problem, lone_lower


class ConfigError(ValueError):
    pass


SOLVER_KEYS = {"grids", "tols"}
REFERENCE_KEYS = {"grid", "second_grid"}
# Problem.make's keywords: the limits, and the boundary path speeds (s' at s = 0 and s = 1)
LIMIT_KEYS = ("tau_max", "tau_min", "vmax", "vmin", "amax", "amin", "jmax", "jmin", "sd_start",
              "sd_end")


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _unknown(path, keys, allowed, where="") -> None:
    extra = sorted(set(keys) - set(allowed))
    if extra:
        raise ConfigError(f"{path}: unknown key {where + extra[0]!r}; valid: {', '.join(sorted(allowed))}")


def _no_repeats(label: str, values: list, norm=lambda v: v) -> None:
    seen = set()
    for v in values:
        if norm(v) in seen:
            raise ConfigError(f"{label}: {v!r} is listed twice")
        seen.add(norm(v))


def _list_of(label: str, value, ok, want: str) -> list:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{label} must be a non-empty list of {want}, got {value!r}")
    for v in value:
        if not ok(v):
            raise ConfigError(f"{label}: {v!r} is not {want}")
    return value


def _grid(g) -> bool:
    return _is_int(g) and g >= 2


def _dp_grid(g) -> bool:
    return isinstance(g, list) and len(g) == 2 and all(_grid(x) for x in g)


def is_dp(name: str) -> bool:
    """A DP's grid is [Np, Nv]: path segments x speed levels."""
    return REGISTRY[name].family == "dp"


def solver_tables(path: Path, solvers_raw, where: str = "solvers") -> tuple[dict, dict]:
    """{name: grids} and {name: tols} of the tables under `where` (`solvers`, or a path entry's
    `paths.NAME.solvers`), each key and value checked."""
    solvers, tols = {}, {}
    if not isinstance(solvers_raw, dict) or not solvers_raw:
        raise ConfigError(f"{path}: no [{where}.NAME] tables")
    for name, tbl in solvers_raw.items():
        if name not in REGISTRY:
            at = "" if where == "solvers" else f" {where}:"
            raise ConfigError(f"{path}:{at} unknown solver {name!r}; valid: {', '.join(REGISTRY)}")
        if not isinstance(tbl, dict):
            raise ConfigError(f"{path}: {where}.{name} must be a table with 'grids'")
        _unknown(path, tbl, SOLVER_KEYS, f"{where}.{name}.")
        want = "[Np, Nv] with integers >= 2" if is_dp(name) else "an integer >= 2"
        label = f"{path}: {where}.{name}.grids"
        solvers[name] = _list_of(label, tbl.get("grids"), _dp_grid if is_dp(name) else _grid, want)
        _no_repeats(label, solvers[name], str)
        if "tols" in tbl:  # a row per stopping tolerance: the Pareto plot's line per tol
            if "tol" not in REGISTRY[name].params:
                raise ConfigError(f"{path}: {where}.{name}.tols: {name} has no stopping tolerance")
            tols[name] = _list_of(f"{path}: {where}.{name}.tols", tbl["tols"],
                                  lambda v: _is_number(v) and 0 <= v < 1, "a number in [0, 1)")
            _no_repeats(f"{path}: {where}.{name}.tols", tols[name], float)
    return solvers, tols


def narrow(solvers: dict, tols: dict, overrides: dict) -> tuple[dict, dict]:
    """Solver tables narrowed by --solvers (names known to be in some table) and --grids."""
    if "solvers" in overrides:
        solvers = {s: solvers[s] for s in overrides["solvers"] if s in solvers}
    if "grids" in overrides:
        keep = overrides["grids"]
        solvers = {s: [g for g in gs if (g[0] if isinstance(g, list) else g) in keep]
                   for s, gs in solvers.items()}
        solvers = {s: gs for s, gs in solvers.items() if gs}
    return solvers, {s: v for s, v in tols.items() if s in solvers}


def memory(path: Path, solvers: dict, joints: int, where: str = "solvers") -> None:
    """Every grid checked against this machine's memory, for the sweep's largest robot."""
    for name, grids in solvers.items():
        for g in grids:
            grid, nv = (g[0], g[1]) if is_dp(name) else (g, None)
            check_memory(name, grid, nv, joints, where=f"{path}: {where}.{name}.grids: ")


def reference_table(path: Path, ref, where: str = "reference") -> tuple[int, int]:
    if not isinstance(ref, dict):
        raise ConfigError(f"{path}: {where} must be a table")
    _unknown(path, ref, REFERENCE_KEYS, f"{where}.")
    ref_grid, second = ref.get("grid", 1600), ref.get("second_grid", 3200)
    # the reference ladder solves grid/4, grid/2 and grid, and the second method second_grid
    if not _is_int(ref_grid) or ref_grid < 8:
        raise ConfigError(f"{path}: {where}.grid must be a whole number >= 8, got {ref_grid!r}")
    if not _is_int(second) or second < 2:
        raise ConfigError(f"{path}: {where}.second_grid must be a whole number >= 2, got {second!r}")
    for name, g in (("socp-clarabel", ref_grid), ("socp-casadi", ref_grid), ("toppra", second)):
        check_memory(name, g, where=f"{path}: {where}: ")
    return ref_grid, second


def limits_table(path: Path, lim, where: str = "limits") -> dict:
    """A limits table's keys and values: one number (every joint) or a list (one per joint)."""
    if not isinstance(lim, dict):
        raise ConfigError(f"{path}: {where} must be a table")
    _unknown(path, lim, LIMIT_KEYS, f"{where}.")
    for key, v in lim.items():
        vals = v if isinstance(v, list) else [v]
        if not vals or not all(_is_number(x) and math.isfinite(x) for x in vals):
            raise ConfigError(f"{path}: {where}.{key} must be a finite number or a list of them, "
                              f"got {v!r}")
    return dict(lim)


def check_limits(path: Path, lim: dict, name: str, robot, geometry, where: str = "limits") -> None:
    """`lim` on one problem (fixture or path entry `name`), built with them, so that a wrong
    length or sign, or a lone lower limit, names the key; `where` spells the table."""
    lone = lone_lower(robot, lim, spell=lambda k: f"{where}.{k}")  # taken, or refused here
    if lone is not None:
        raise ConfigError(f"{path}: {lone}")
    for key, v in lim.items():
        if isinstance(v, list) and len(v) != robot.n_joints:
            raise ConfigError(f"{path}: {where}.{key}: {len(v)} values for {name}'s "
                              f"{robot.n_joints} joints")
    try:
        Problem.make(robot, geometry, **lim)
    except ValueError as e:
        raise ConfigError(f"{path}: {where}: {e} (fixture {name})") from None
