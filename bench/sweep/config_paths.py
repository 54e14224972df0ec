"""A sweep's [[paths]] entries: named problems beside the fixtures, each a user's CSV path (or a
built-in fixture) with, optionally, its own limits, solvers and reference grids.

    [[paths]]
    name = "my-path"                  # the fixture name of its rows, keys and reports
    csv = "joint_path.csv"            # relative to the config file's folder
    robot = "ur5"                     # as `solve --robot` (default delta)
    interp = "quintic"                # cubic (default) | quintic (C4: jerk limits)
    smooth = 1e-4                     # optional, as `solve --smooth`
    [paths.limits]                    # added to the sweep's [limits], an entry's key winning
    jmax = 5000.0
    [paths.solvers.socp3-clarabel]    # in place of the sweep's [solvers.NAME] tables
    grids = [100]

The CSV's text travels with each row's task (a worker, local or on a cluster, rebuilds the path
from it, never from a file that may have changed since), and its SHA-256 is part of what the rows
mean (Config.meaning: a resume after an edit is refused) and of the path's name in the reference
key (`my-path@<sha256[:16]>.<interp>`: a reference made for one CSV is never reused for another).
"""

from __future__ import annotations

import hashlib
import math
import re
import tempfile
from pathlib import Path

from bench.sweep.config_base import (
    ConfigError,
    _is_number,
    _unknown,
    check_limits,
    limits_table,
    reference_table,
    solver_tables,
)
from paths import ALL_FIXTURES, PathError, fixture_robot, get_fixture, load_path
from paths.csv_path import INTERPS
from paths.textfile import InputFileError, read_bytes
from robots import ROBOTS, get_robot

ENTRY_KEYS = {"name", "csv", "fixture", "robot", "interp", "smooth", "allow_near_singular",
              "limits", "solvers", "reference"}
CSV_ONLY = ("robot", "interp", "smooth", "allow_near_singular")
# a name is a fixture name: in row keys (solver|fixture|...) and in the report's file names
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
RESERVED = ("robust:", "copp-spline")  # generated fixtures' names (robustness cases, suites)


def parse_paths(path: Path, raw, sweep_limits: dict) -> list[dict]:
    """The [[paths]] entries of config file `path`, each checked (its CSV read, its path checked on
    its robot, its limits on its problem) and refused in one line naming the file and key."""
    if raw is None:
        return []
    if not isinstance(raw, list) or not all(isinstance(e, dict) for e in raw):
        raise ConfigError(f"{path}: paths must be [[paths]] tables (an array of tables)")
    out, names = [], set()
    for i, e in enumerate(raw, start=1):
        name = e.get("name")
        if not isinstance(name, str) or not NAME.fullmatch(name):
            raise ConfigError(f"{path}: paths[{i}].name must be a name of letters, digits, '.', "
                              f"'_' or '-' (at most 64), got {name!r}")
        where = f"paths.{name}"
        if name in ALL_FIXTURES or name.startswith(RESERVED):
            raise ConfigError(f"{path}: {where}.name: {name!r} is a built-in fixture's name; "
                              "choose another")
        if name in names:
            raise ConfigError(f"{path}: {where}.name: {name!r} is listed twice")
        names.add(name)
        _unknown(path, e, ENTRY_KEYS, f"{where}.")
        out.append(_entry(path, e, name, where, sweep_limits))
    return out


def _entry(path: Path, e: dict, name: str, where: str, sweep_limits: dict) -> dict:
    if ("csv" in e) == ("fixture" in e):
        raise ConfigError(f"{path}: {where}: give exactly one of csv (a CSV file) or fixture "
                          "(a built-in fixture's name)")
    if "fixture" in e:
        spec = _fixture_spec(path, e, name, where)
    else:
        spec = _csv_spec(path, e, name, where)
    robot, geometry = build_path(spec, where=f"{path}: {where}.csv: ")
    lim = {**sweep_limits, **limits_table(path, e.get("limits", {}), f"{where}.limits")}
    if "jmax" in lim and not getattr(geometry, "c3", False) and "csv" in e:
        raise ConfigError(f"{path}: {where}.limits.jmax needs a C3 path: the spline through "
                          f"{e['csv']} is {spec['interp']} (C2, its third derivative jumps at "
                          'every row); add interp = "quintic"')
    check_limits(path, lim, name, robot, geometry,
                 where=f"{where}.limits" if "limits" in e else "limits")
    solvers, tols = (solver_tables(path, e["solvers"], f"{where}.solvers") if "solvers" in e
                     else (None, {}))
    ref = reference_table(path, e["reference"], f"{where}.reference") if "reference" in e else None
    return {"name": name, "path": spec, "limits": lim, "solvers": solvers, "tols": tols,
            "reference": ref, "joints": robot.n_joints}


def _fixture_spec(path: Path, e: dict, name: str, where: str) -> dict:
    fx = e["fixture"]
    if not isinstance(fx, str) or fx not in ALL_FIXTURES:
        raise ConfigError(f"{path}: {where}.fixture: unknown fixture {fx!r}; valid: "
                          f"{', '.join(ALL_FIXTURES)}")
    for key in CSV_ONLY:
        if key in e:
            raise ConfigError(f"{path}: {where}.{key} applies to a csv path, not to fixture {fx!r}")
    return {"name": name, "fixture": fx}


def _csv_spec(path: Path, e: dict, name: str, where: str) -> dict:
    csv, robot = e["csv"], e.get("robot", "delta")
    if not isinstance(csv, str) or not csv:
        raise ConfigError(f"{path}: {where}.csv must be a file name, got {csv!r}")
    if robot not in ROBOTS:
        raise ConfigError(f"{path}: {where}.robot: unknown robot {robot!r}; valid: {', '.join(ROBOTS)}")
    interp = e.get("interp", "cubic")
    if interp not in INTERPS:
        raise ConfigError(f"{path}: {where}.interp must be one of {', '.join(INTERPS)}, got {interp!r}")
    smooth = e.get("smooth")
    if smooth is not None and not (_is_number(smooth) and math.isfinite(smooth) and smooth > 0):
        raise ConfigError(f"{path}: {where}.smooth must be a positive number (the rows' unit), "
                          f"got {smooth!r}")
    near = e.get("allow_near_singular", False)
    if not isinstance(near, bool):
        raise ConfigError(f"{path}: {where}.allow_near_singular must be true or false, got {near!r}")
    file = Path(csv) if Path(csv).is_absolute() else path.parent / csv  # the config's folder
    try:
        data = read_bytes(file)
        text = data.decode("utf-8-sig")
    except InputFileError as e:
        raise ConfigError(f"{path}: {where}.csv: {e}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: {where}.csv: {file}: not UTF-8 text ({e.reason} at byte "
                          f"{e.start})") from None
    return {"name": name, "csv": csv, "file": str(file), "text": text,
            "sha256": hashlib.sha256(data).hexdigest(), "robot": robot, "interp": interp,
            "smooth": None if smooth is None else float(smooth), "allow_near_singular": near}


def entry_meaning(entry) -> dict:
    """An entry as Config.meaning holds it: its spec without the CSV's text and location."""
    if isinstance(entry, dict) and isinstance(entry.get("path"), dict):
        return {**entry, "path": meaning(entry["path"])}
    return entry


def meaning(spec: dict) -> dict:
    """What a path entry's rows depend on: its source and content hash, not where the file lies."""
    return {k: v for k, v in spec.items() if k not in ("text", "file")}


def build_path(spec: dict, where: str = ""):
    """(robot, geometric path) of a path entry's spec, from its CSV text or its fixture; the CSV is
    read and checked exactly as `solve --path-csv` reads it (paths.load_path)."""
    if "fixture" in spec:
        return get_robot(fixture_robot(spec["fixture"])), get_fixture(spec["fixture"])
    try:
        with tempfile.TemporaryDirectory() as tmp:  # read_path_csv reads a file: the same text
            f = Path(tmp) / Path(spec["file"]).name
            f.write_text(spec["text"], encoding="utf-8")
            robot, geometry = _load(spec, f)
    except (PathError, ValueError) as e:
        raise ConfigError(f"{where}{str(e).replace(str(f), spec['file'])}") from None
    geometry.source = spec["file"]
    # the path's identity in the reference key: a reference made for one CSV (or interpolant) is
    # never found for another, even where their sampled geometry would agree
    geometry.name = f"{spec['name']}@{spec['sha256'][:16]}.{spec['interp']}"
    return robot, geometry


def _load(spec: dict, f: Path):
    kw = {"smooth": spec["smooth"], "interp": spec["interp"]}
    if spec["robot"] == "kinematic":  # sized by the path: one joint per q column
        geometry = load_path(csv=str(f), **kw)
        if geometry.space != "joint":
            raise ValueError(f"{spec['file']}: robot kinematic needs a joint-space path (header "
                             "q1,...,qn)")
        robot = get_robot("kinematic", n_joints=geometry.points.shape[1])
    else:
        robot = get_robot(spec["robot"])
    geometry = load_path(csv=str(f), robot=robot, allow_near_singular=spec["allow_near_singular"],
                         **kw)
    return robot, geometry
