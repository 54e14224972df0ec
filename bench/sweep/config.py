"""Sweep configuration (TOML), validated before anything runs."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from bench.judge.row import check_memory
from paths import ALL_FIXTURES, FIXTURES, copp_spline, fixture_robot, fixture_robots
from paths.textfile import InputFileError, read_text
from robots import get_robot
from solvers import REGISTRY


class ConfigError(ValueError):
    pass


@dataclass
class Config:
    fixtures: list[str]
    kappas: list[float]
    solvers: dict[str, list]  # name -> grids ([Np, Nv] for DPs, N otherwise)
    repeat: int = 3
    timeout_s: float = 60.0
    jobs: int = 1
    reference_grid: int = 1600
    second_grid: int = 3200
    source: str = ""
    raw: dict = field(default_factory=dict)
    suite: str | None = None  # a generated benchmark (copp-spline) in place of the fixtures
    instances: int = 0
    seed: int = 0
    tols: dict[str, list] = field(default_factory=dict)  # name -> stopping tolerances (a row each)

    def _variants(self):
        """(solver, grid, nv, tol) per row of one problem: every grid, and every tol if listed."""
        for name, grids in self.solvers.items():
            for g in grids:
                grid, nv = (g[0], g[1]) if isinstance(g, list) else (g, None)
                for tol in self.tols.get(name, [None]):
                    yield name, grid, nv, tol

    def tasks(self) -> list[dict]:
        out = []
        if self.suite:
            for i in range(self.instances):
                for name, grid, nv, tol in self._variants():
                    out.append({"solver": name, "fixture": copp_spline.fixture_name(self.seed, i),
                                "kappa": 1.0, "grid": grid, "nv": nv, "suite": self.suite,
                                "instance": i, "seed": self.seed, "tol": tol})
            return out
        for fx in self.fixtures:
            for kappa in self.kappas:
                for name, grid, nv, tol in self._variants():
                    out.append({"solver": name, "fixture": fx, "kappa": kappa,
                                "grid": grid, "nv": nv, "tol": tol})
        return out


def task_key(t: dict) -> str:
    """solver|fixture|kappa|grid|nv, and |tol=... for a row run at a listed stopping tolerance."""
    nv = "" if t.get("nv") in (None, "") else int(float(t["nv"]))
    key = f"{t['solver']}|{t['fixture']}|{float(t['kappa']):g}|{int(float(t['grid']))}|{nv}"
    return key if t.get("tol") in (None, "") else f"{key}|tol={float(t['tol']):g}"


TOP_KEYS = {"fixtures", "kappas", "repeat", "timeout_s", "jobs", "reference", "solvers", "robot"}
SUITE_KEYS = {"suite", "instances", "seed", "repeat", "timeout_s", "jobs", "solvers"}
SUITES = {copp_spline.NAME: copp_spline.JOINTS}  # name -> joints
REFERENCE_KEYS = {"grid", "second_grid"}
SOLVER_KEYS = {"grids", "tols"}


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _unknown(path, keys, allowed, where="") -> None:
    extra = sorted(set(keys) - allowed)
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


def timeout_value(v, where: str) -> float:
    """A per-row limit in seconds: a finite positive number."""
    if not _is_number(v) or not math.isfinite(v) or v <= 0:
        raise ConfigError(f"{where} must be a finite number of seconds > 0, got {v!r}")
    return float(v)


def load_config(path: str | Path, overrides: dict | None = None) -> Config:
    """The sweep of a TOML file, with command-line overrides; any unknown key, wrong type,
    repeated entry or grid too large for this machine is refused, naming it."""
    path = Path(path)
    try:
        raw = tomllib.loads(read_text(path))
    except InputFileError as e:
        raise ConfigError(str(e)) from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: {e}") from None
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    suite = overrides.get("suite", raw.get("suite"))
    _unknown(path, raw, SUITE_KEYS if suite is not None else TOP_KEYS)
    joints = 3  # the DELTA's
    if suite is not None:
        if suite not in SUITES:
            src = "--suite" if "suite" in overrides else f"{path}: suite"
            raise ConfigError(f"{src}: unknown suite {suite!r}; valid: {', '.join(SUITES)}")
        joints = SUITES[suite]
        for key in ("fixtures", "kappas", "robot"):
            if key in overrides:
                raise ConfigError(f"--{key} does not apply to a suite (its instances are generated, "
                                  "kappa = 1)")
    solvers_raw = raw.get("solvers", {})
    if not isinstance(solvers_raw, dict) or not solvers_raw:
        raise ConfigError(f"{path}: no [solvers.NAME] tables")
    solvers, tols = {}, {}
    for name, tbl in solvers_raw.items():
        if name not in REGISTRY:
            raise ConfigError(f"{path}: unknown solver {name!r}; valid: {', '.join(REGISTRY)}")
        if not isinstance(tbl, dict):
            raise ConfigError(f"{path}: solvers.{name} must be a table with 'grids'")
        _unknown(path, tbl, SOLVER_KEYS, f"solvers.{name}.")
        dp = "nv" in REGISTRY[name].params
        want = "[Np, Nv] with integers >= 2" if dp else "an integer >= 2"
        grids = _list_of(f"{path}: solvers.{name}.grids", tbl.get("grids"),
                         _dp_grid if dp else _grid, want)
        _no_repeats(f"{path}: solvers.{name}.grids", grids, lambda g: str(g))
        for g in grids:
            grid, nv = (g[0], g[1]) if dp else (g, None)
            check_memory(name, grid, nv, joints, where=f"{path}: solvers.{name}.grids: ")
        solvers[name] = grids
        if "tols" in tbl:  # a row per stopping tolerance: the Pareto plot's line per tol
            if "tol" not in REGISTRY[name].params:
                raise ConfigError(f"{path}: solvers.{name}.tols: {name} has no stopping tolerance")
            tols[name] = _list_of(f"{path}: solvers.{name}.tols", tbl["tols"],
                                  lambda v: _is_number(v) and 0 <= v < 1, "a number in [0, 1)")
            _no_repeats(f"{path}: solvers.{name}.tols", tols[name], float)
    if "solvers" in overrides:
        unknown = [s for s in overrides["solvers"] if s not in REGISTRY]
        if unknown:
            raise ConfigError(f"--solvers: unknown solver(s) {unknown}; valid: {', '.join(REGISTRY)}")
        missing = [s for s in overrides["solvers"] if s not in solvers]
        if missing:
            raise ConfigError(f"--solvers: {missing} have no grids in {path}")
        _no_repeats("--solvers", overrides["solvers"])
        solvers = {s: solvers[s] for s in overrides["solvers"]}
    if "grids" in overrides:
        solvers = {s: [g for g in gs if (g[0] if isinstance(g, list) else g) in overrides["grids"]]
                   for s, gs in solvers.items()}
        solvers = {s: gs for s, gs in solvers.items() if gs}
        if not solvers:
            raise ConfigError(f"--grids: no solver in {path} has grid(s) {overrides['grids']}")
    if suite is not None:
        counts = {}
        for key, default, low in (("instances", 100, 1), ("seed", 0, 0), ("repeat", 1, 1), ("jobs", 1, 1)):
            v = overrides.get(key, raw.get(key, default))
            if not _is_int(v) or v < low:
                src = f"--{key}" if key in overrides else f"{path}: {key}"
                raise ConfigError(f"{src} must be a whole number >= {low}, got {v!r}")
            counts[key] = v
        timeout = timeout_value(overrides.get("timeout_s", raw.get("timeout_s", 60)),
                                "--timeout" if "timeout_s" in overrides else f"{path}: timeout_s")
        return Config(fixtures=[], kappas=[1.0], solvers=solvers, repeat=counts["repeat"],
                      timeout_s=timeout, jobs=counts["jobs"], source=str(path), raw=raw,
                      suite=suite, instances=counts["instances"], seed=counts["seed"],
                      tols={s: v for s, v in tols.items() if s in solvers})
    for key in ("instances", "seed"):
        if key in overrides:
            raise ConfigError(f"--{key} applies to a suite only (--suite)")
    robot = overrides.get("robot", raw.get("robot"))
    rsrc = "--robot" if "robot" in overrides else f"{path}: robot"
    robots = fixture_robots()
    if robot is not None and robot not in robots:
        raise ConfigError(f"{rsrc}: {robot!r} has no fixtures; valid: {', '.join(robots)}")
    where = "--fixtures" if "fixtures" in overrides else f"{path}: fixtures"
    if robot is None:
        listed = overrides.get("fixtures", raw.get("fixtures", list(FIXTURES)))
    else:  # a robot picks its own fixtures, from the config's list or all it has
        mine = [f for f in ALL_FIXTURES if fixture_robot(f) == robot]
        listed = overrides.get("fixtures", raw.get("fixtures", mine))
        if "robot" in overrides and "fixtures" not in overrides and "fixtures" in raw:
            listed = [f for f in listed if f in mine] or mine if isinstance(listed, list) else listed
    fixtures = _list_of(where, listed, lambda f: isinstance(f, str), "a fixture name")
    for f in fixtures:
        if f not in ALL_FIXTURES:
            raise ConfigError(f"{where}: unknown fixture {f!r}; valid: {', '.join(ALL_FIXTURES)}")
        if robot is not None and fixture_robot(f) != robot:
            raise ConfigError(f"{where}: fixture {f!r} is for {fixture_robot(f)}, not {rsrc} {robot}")
    most = max(get_robot(fixture_robot(f)).n_joints for f in fixtures)
    if most > joints:  # the memory estimates scale with the joints
        for name, grids in solvers.items():
            dp = "nv" in REGISTRY[name].params
            for g in grids:
                check_memory(name, g[0] if dp else g, g[1] if dp else None, most,
                             where=f"{path}: solvers.{name}.grids: ")
    _no_repeats(where, fixtures)
    where = "--kappas" if "kappas" in overrides else f"{path}: kappas"
    kappas = _list_of(where, overrides.get("kappas", raw.get("kappas", [1.0])),
                      lambda k: _is_number(k) and 0 <= k <= 1, "a number in [0, 1]")
    _no_repeats(where, kappas, float)
    scalars = {}
    for key, default in (("repeat", 3), ("jobs", 1)):
        v = overrides.get(key, raw.get(key, default))
        if not _is_int(v) or v < 1:
            src = f"--{key}" if key in overrides else f"{path}: {key}"
            raise ConfigError(f"{src} must be a whole number >= 1, got {v!r}")
        scalars[key] = v
    timeout = timeout_value(overrides.get("timeout_s", raw.get("timeout_s", 60)),
                            "--timeout" if "timeout_s" in overrides else f"{path}: timeout_s")
    ref = raw.get("reference", {})
    if not isinstance(ref, dict):
        raise ConfigError(f"{path}: reference must be a table")
    _unknown(path, ref, REFERENCE_KEYS, "reference.")
    ref_grid, second = ref.get("grid", 1600), ref.get("second_grid", 3200)
    # the reference ladder solves grid/4, grid/2 and grid, and the second method second_grid
    if not _is_int(ref_grid) or ref_grid < 8:
        raise ConfigError(f"{path}: reference.grid must be a whole number >= 8, got {ref_grid!r}")
    if not _is_int(second) or second < 2:
        raise ConfigError(f"{path}: reference.second_grid must be a whole number >= 2, got {second!r}")
    for name, g in (("socp-clarabel", ref_grid), ("socp-casadi", ref_grid), ("toppra", second)):
        check_memory(name, g, where=f"{path}: reference: ")
    return Config(fixtures=list(fixtures), kappas=[float(k) for k in kappas], solvers=solvers,
                  repeat=scalars["repeat"], timeout_s=timeout, jobs=scalars["jobs"],
                  reference_grid=ref_grid, second_grid=second, source=str(path), raw=raw,
                  tols={s: v for s, v in tols.items() if s in solvers})
