"""Sweep configuration (TOML), validated before anything runs.

A sweep names fixtures (or a generated suite), kappas, solvers with their grids, and optionally the
limits of every problem (`[limits]`: the same keys as the command line's limit options), and
problems of their own (`[[paths]]`: a user's CSV path or a fixture, bench.sweep.config_paths).  Any
unknown key, wrong type, repeated entry, limit the robots refuse, or grid too large for this machine
is refused with one line naming it.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from bench.judge.row import check_memory
from bench.sweep import config_paths, robustness
from bench.sweep.config_base import (  # noqa: F401 (ConfigError, is_dp: this module's API too)
    LIMIT_KEYS,
    ConfigError,
    _is_int,
    _is_number,
    _list_of,
    _no_repeats,
    _unknown,
    check_limits,
    is_dp,
    limits_table,
    memory,
    narrow,
    reference_table,
    solver_tables,
)
from paths import ALL_FIXTURES, FIXTURES, copp_spline, fixture_robot, fixture_robots, get_fixture
from paths.arm_fixtures import JERK
from paths.textfile import InputFileError, read_text
from robots import get_robot
from solvers import REGISTRY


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
    limits: dict = field(default_factory=dict)  # Problem.make keywords: tau_max, vmax, ...
    cases: list[str] = field(default_factory=list)  # the robustness suite's cases to run
    paths: list[dict] = field(default_factory=list)  # [[paths]] entries (bench.sweep.config_paths)

    def meaning(self) -> dict:
        """What the rows of a run depend on (not how it is run: repeat, jobs, timeout), as JSON
        values: a resumed run must have the same, or its old and new rows would mix."""
        return json.loads(json.dumps({
            "fixtures": self.fixtures, "kappas": [float(k) for k in self.kappas],
            "solvers": self.solvers, "tols": self.tols, "reference_grid": self.reference_grid,
            "second_grid": self.second_grid, "limits": self.limits, "suite": self.suite,
            "instances": self.instances, "seed": self.seed, "cases": self.cases,
            "paths": [config_paths.entry_meaning(e) for e in self.paths]}, sort_keys=True))

    def meaning_hash(self) -> str:
        return hashlib.sha256(json.dumps(self.meaning(), sort_keys=True).encode()).hexdigest()

    def _variants(self, entry: dict | None = None):
        """(solver, grid, nv, tol) per row of one problem: every grid, and every tol if listed
        (a [[paths]] entry's own solver tables in place of the sweep's when it has them)."""
        own = entry is not None and entry["solvers"] is not None
        solvers, tols = (entry["solvers"], entry["tols"]) if own else (self.solvers, self.tols)
        for name, grids in solvers.items():
            for g in grids:
                grid, nv = (g[0], g[1]) if isinstance(g, list) else (g, None)
                for tol in tols.get(name, [None]):
                    yield name, grid, nv, tol

    def problems(self) -> list[tuple[str, dict, dict | None, int, int]]:
        """(fixture name, limits, [[paths]] spec or None, reference grid, second grid) per problem
        of a fixture sweep, each solved at every kappa; one without rows (its solvers narrowed
        away by --solvers or --grids) has no reference to compute either."""
        out = [(fx, self.limits, None, self.reference_grid, self.second_grid)
               for fx in self.fixtures if self.solvers]
        for e in self.paths:
            if not any(self._variants(e)):
                continue
            ref, second = e["reference"] or (self.reference_grid, self.second_grid)
            out.append((e["name"], e["limits"], e["path"], ref, second))
        return out

    def tasks(self) -> list[dict]:
        out = []
        if self.suite == robustness.NAME:
            return self._case_tasks()
        if self.suite:
            for i in range(self.instances):
                for name, grid, nv, tol in self._variants():
                    fixture = copp_spline.fixture_name(self.seed, i,
                                                       jerk=self.suite == copp_spline.NAME3)
                    out.append({"solver": name, "fixture": fixture,
                                "kappa": 1.0, "grid": grid, "nv": nv, "suite": self.suite,
                                "instance": i, "seed": self.seed, "tol": tol})
            return out
        for fx in self.fixtures:
            for kappa in self.kappas:
                for name, grid, nv, tol in self._variants():
                    out.append({"solver": name, "fixture": fx, "kappa": kappa, "grid": grid,
                                "nv": nv, "tol": tol, "limits": self.limits})
        for e in self.paths:  # the path's spec travels with the row: a worker rebuilds it
            for kappa in self.kappas:
                for name, grid, nv, tol in self._variants(e):
                    out.append({"solver": name, "fixture": e["name"], "kappa": kappa, "grid": grid,
                                "nv": nv, "tol": tol, "limits": e["limits"], "path": e["path"]})
        return out

    def _case_tasks(self) -> list[dict]:
        """A row per case and solver: the case's own stations where it states them (a DP keeps
        its levels per station), the solver's grid otherwise."""
        out = []
        for name in self.cases:
            case = robustness.CASES[name]
            for solver, grid, nv, tol in self._variants():
                if solver in case.skip:
                    continue
                out.append({"solver": solver, "fixture": robustness.PREFIX + name, "kappa": 1.0,
                            "grid": case.grid or grid, "nv": nv, "tol": tol,
                            "suite": self.suite, "case": name})
        return out


TOP_KEYS = {"fixtures", "kappas", "repeat", "timeout_s", "jobs", "reference", "solvers", "robot",
            "limits", "paths"}
SUITE_KEYS = {"suite", "instances", "seed", "repeat", "timeout_s", "jobs", "solvers"}
CASE_KEYS = {"suite", "cases", "repeat", "timeout_s", "jobs", "solvers", "reference"}
SUITES = {copp_spline.NAME: copp_spline.JOINTS, copp_spline.NAME3: copp_spline.JOINTS,  # -> joints
          robustness.NAME: robustness.JOINTS}
MAX_TIMEOUT_S = 86400.0  # one day per row: beyond it a clock's arithmetic overflows, and no row needs it


def timeout_value(v, where: str) -> float:
    """A per-row limit in seconds: a number in (0, MAX_TIMEOUT_S]."""
    if not _is_number(v) or not math.isfinite(v) or not 0 < v <= MAX_TIMEOUT_S:
        raise ConfigError(f"{where} must be a number of seconds in (0, {MAX_TIMEOUT_S:g}] "
                          f"(one day), got {v!r}")
    return float(v)


class _Source:
    """Where a value came from: a command-line override or the file, for the error message."""

    def __init__(self, path: Path, raw: dict, overrides: dict):
        self.path, self.raw, self.overrides = path, raw, overrides

    def get(self, key, default=None):
        return self.overrides.get(key, self.raw.get(key, default))

    def name(self, key: str, option: str | None = None) -> str:
        if key in self.overrides:
            return option or f"--{key.removesuffix('_s')}"
        return f"{self.path}: {key}"


def load_config(path: str | Path, overrides: dict | None = None) -> Config:
    """The sweep of a TOML file, with command-line overrides (None values are not given)."""
    path = Path(path)
    try:
        raw = tomllib.loads(read_text(path))
    except InputFileError as e:
        raise ConfigError(str(e)) from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: {e}") from None
    src = _Source(path, raw, {k: v for k, v in (overrides or {}).items() if v is not None})
    suite = src.get("suite")
    _unknown(path, raw, TOP_KEYS if suite is None else CASE_KEYS if suite == robustness.NAME
             else SUITE_KEYS)
    solvers, tols = _solvers(src) if suite is not None else ({}, {})  # a fixture sweep's: below
    common = {"repeat": _count(src, "repeat", 1 if suite else 3, 1), "jobs": _count(src, "jobs", 1, 1),
              "timeout_s": timeout_value(src.get("timeout_s", 60), src.name("timeout_s", "--timeout")),
              "source": str(path), "raw": raw}
    if suite == robustness.NAME:
        return _case_config(src, solvers, tols, common)
    if "cases" in src.overrides:
        raise ConfigError("--cases applies to the robustness suite only (--suite robustness)")
    if suite is not None:
        joints = _suite_joints(src, suite)
        _memory(path, solvers, joints)
        return Config(fixtures=[], kappas=[1.0], solvers=solvers, suite=suite,
                      instances=_count(src, "instances", 100, 1), seed=_count(src, "seed", 0, 0),
                      tols=tols, **common)
    for key in ("instances", "seed"):
        if key in src.overrides:
            raise ConfigError(f"--{key} applies to a suite only (--suite)")
    lim = limits_table(path, raw.get("limits", {}))
    entries = _entries(src, config_paths.parse_paths(path, raw.get("paths"), lim))
    solvers, tols = _solvers(src, entries)
    fixtures = _fixtures(src, entries)
    if fixtures and "solvers" not in src.raw:
        raise ConfigError(f"{path}: no [solvers.NAME] tables for fixtures {', '.join(fixtures)}")
    shared = [e["joints"] for e in entries if e["solvers"] is None]
    _memory(path, solvers, max([get_robot(fixture_robot(f)).n_joints for f in fixtures] + shared,
                               default=1))
    for e in entries:
        if e["solvers"] is not None:
            memory(path, e["solvers"], e["joints"], where=f"paths.{e['name']}.solvers")
    where = src.name("kappas")
    kappas = _list_of(where, src.get("kappas", [1.0]), lambda k: _is_number(k) and 0 <= k <= 1,
                      "a number in [0, 1]")
    _no_repeats(where, kappas, float)
    ref_grid, second = reference_table(path, raw.get("reference", {}))
    for f in fixtures:  # every fixture's problem built with the limits: a wrong one names its key
        robot = get_robot(fixture_robot(f))
        check_limits(path, lim, f, robot, get_fixture(f))
    return Config(fixtures=fixtures, kappas=[float(k) for k in kappas], solvers=solvers,
                  reference_grid=ref_grid, second_grid=second, tols=tols, limits=lim,
                  paths=entries, **common)


def _entries(src: _Source, entries: list[dict]) -> list[dict]:
    """The [[paths]] entries kept: those --fixtures names (all without it), of the `robot` the
    file states (another is refused) or --robot names (another is left out)."""
    if "fixtures" in src.overrides:
        entries = [e for e in entries if e["name"] in src.overrides["fixtures"]]
    robot = src.get("robot")
    keep = []
    for e in entries:
        mine = e["path"].get("robot") or fixture_robot(e["path"]["fixture"])
        if robot is not None and mine != robot:
            if "robot" not in src.overrides:
                raise ConfigError(f"{src.path}: paths.{e['name']} is for {mine}, not robot {robot}")
            continue
        keep.append(e)
    return keep


# the most of each count: beyond them a run would fork without end (jobs) or build its task list
# for longer than any sweep runs (instances, repeat); the seed is what numpy's generators take
COUNT_MAX = {"jobs": 256, "instances": 100_000, "repeat": 1000, "seed": 2**63 - 1}


def _count(src: _Source, key: str, default: int, low: int) -> int:
    v = src.get(key, default)
    high = COUNT_MAX.get(key)
    if not _is_int(v) or v < low or high is not None and v > high:
        span = f">= {low}" if high is None else f"in {low}..{high}"
        raise ConfigError(f"{src.name(key)} must be a whole number {span}, got {v!r}")
    return v


def _solvers(src: _Source, entries: list[dict] = ()) -> tuple[dict, dict]:
    """{name: grids} and {name: tols} of the [solvers.NAME] tables, narrowed by --solvers and
    --grids; the [[paths]] entries' own tables (`entries`) are narrowed in place alike."""
    path = src.path
    own = [e for e in entries if e["solvers"] is not None]
    if "solvers" not in src.raw and entries and len(own) == len(entries) \
            and "fixtures" not in src.raw:  # every problem has its own: none needed beside them
        solvers, tols = {}, {}
    else:
        solvers, tols = solver_tables(path, src.raw.get("solvers", {}))
    known = set(solvers).union(*(e["solvers"] for e in own))
    if "solvers" in src.overrides:
        wanted = src.overrides["solvers"]
        unknown = [s for s in wanted if s not in REGISTRY]
        if unknown:
            raise ConfigError(f"--solvers: unknown solver(s) {unknown}; valid: {', '.join(REGISTRY)}")
        missing = [s for s in wanted if s not in known]
        if missing:
            raise ConfigError(f"--solvers: {missing} have no grids in {path}")
        _no_repeats("--solvers", wanted)
    solvers, tols = narrow(solvers, tols, src.overrides)
    for e in own:
        e["solvers"], e["tols"] = narrow(e["solvers"], e["tols"], src.overrides)
    if "grids" in src.overrides and not solvers and not any(e["solvers"] for e in own):
        raise ConfigError(f"--grids: no solver in {path} has grid(s) {src.overrides['grids']}")
    return solvers, tols


def _memory(path: Path, solvers: dict, joints: int) -> None:
    memory(path, solvers, joints)


def _case_config(src: _Source, solvers: dict, tols: dict, common: dict) -> Config:
    """The robustness suite: its cases (all unless `cases` / --cases names some), each case's
    own stations checked against this machine's memory."""
    _suite_joints(src, robustness.NAME)
    for key in ("instances", "seed"):
        if key in src.overrides:
            raise ConfigError(f"--{key} does not apply to the robustness suite (it has named cases)")
    where = src.name("cases")
    cases = _list_of(where, src.get("cases", list(robustness.CASES)), lambda c: isinstance(c, str),
                     "a case name")
    for c in cases:
        if c not in robustness.CASES:
            raise ConfigError(f"{where}: unknown case {c!r}; valid: {', '.join(robustness.CASES)}")
    _no_repeats(where, cases)
    for name, grids in solvers.items():
        for c in cases:
            case = robustness.CASES[c]
            for g in grids if name not in case.skip else ():
                nv = g[1] if is_dp(name) else None
                check_memory(name, case.grid or (g[0] if is_dp(name) else g), nv,
                             robustness.JOINTS, where=f"{src.path}: case {c}, solvers.{name}: ")
    ref_grid, second = reference_table(src.path, src.raw.get("reference", {}))
    return Config(fixtures=[], kappas=[1.0], solvers=solvers, suite=robustness.NAME, cases=cases,
                  reference_grid=ref_grid, second_grid=second, tols=tols, **common)


def _suite_joints(src: _Source, suite) -> int:
    if suite not in SUITES:
        raise ConfigError(f"{src.name('suite')}: unknown suite {suite!r}; valid: {', '.join(SUITES)}")
    for key in ("fixtures", "kappas", "robot"):
        if key in src.overrides:
            raise ConfigError(f"--{key} does not apply to a suite (its instances are generated, "
                              "kappa = 1)")
    return SUITES[suite]


def _fixtures(src: _Source, entries: list[dict]) -> list[str]:
    """The fixtures to run: the config's list (default: the DELTA's; none in a file with
    [[paths]] entries), or with `robot` that robot's fixtures among them (all it has when the
    list names none of them).  --fixtures may name the entries kept (`entries`) too."""
    if "fixtures" in src.overrides and entries:
        named = {e["name"] for e in entries}
        src = _Source(src.path, src.raw, {**src.overrides, "fixtures": [
            f for f in src.overrides["fixtures"] if f not in named]})
        if not src.overrides["fixtures"]:
            return []
    elif "fixtures" not in src.raw and src.raw.get("paths") and "fixtures" not in src.overrides:
        return []
    robot = src.get("robot")
    rsrc = src.name("robot")
    if robot is not None and robot not in fixture_robots():
        raise ConfigError(f"{rsrc}: {robot!r} has no fixtures; valid: {', '.join(fixture_robots())}")
    where = src.name("fixtures")
    if robot is None:
        listed = src.get("fixtures", list(FIXTURES))
    else:
        # a robot's jerk variants (quintic paths for jerk limits) only when listed by name
        mine = [f for f in ALL_FIXTURES if fixture_robot(f) == robot and f not in JERK]
        listed = src.get("fixtures", mine)
        if "robot" in src.overrides and "fixtures" not in src.overrides and "fixtures" in src.raw:
            listed = [f for f in listed if f in mine] or mine if isinstance(listed, list) else listed
    fixtures = _list_of(where, listed, lambda f: isinstance(f, str), "a fixture name")
    for f in fixtures:
        if f not in ALL_FIXTURES:
            raise ConfigError(f"{where}: unknown fixture {f!r}; valid: {', '.join(ALL_FIXTURES)}")
        if robot is not None and fixture_robot(f) != robot:
            raise ConfigError(f"{where}: fixture {f!r} is for {fixture_robot(f)}, not {rsrc} {robot}")
    _no_repeats(where, fixtures)
    return list(fixtures)


