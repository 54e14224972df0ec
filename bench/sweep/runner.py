"""The sweep: every solver x fixture x grid x kappa, each row judged and compared with the reference.

Each row runs on a long-lived worker process (bench.sweep.executors), so a solver that hangs past
the per-row limit (timed from the row's start) is killed (its worker replaced) and recorded as
`timeout`, and one that kills its worker is run again, then recorded as `failed`; the sweep goes
on.  Rows are appended to results.csv and fsynced as they finish, under an
exclusive lock on the directory; `resume` validates the table (bench.store.table) and skips the
rows it holds.  Timing: a warm-up call, then `repeat` timed calls, median
reported; the problem set-up (path dynamics) is timed apart from the solve.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import sys
from pathlib import Path

import numpy as np

from bench import ROOT
from bench.judge.audit import write_audit
from bench.judge.optimum import get_reference
from bench.judge.outcome import expected_text, outcome
from bench.judge.row import solve_and_judge
from bench.store import provenance
from bench.store.schema import (
    JSON_COLUMNS,
    RESULTS,
    profile_file,
    read_rows,
    restore_csv,
    task_key,
    write_parquet,
)
from bench.store.table import (
    ResultsError,
    appender,
    exclusive,
    has_rows,
    repair_table,
    writable_dir,
)
from bench.sweep import config_paths, executors, robustness
from bench.sweep.config import Config
from bench.sweep.executors import Done, Started
from bench.sweep.progress import Progress
from paths import copp_spline, fixture_robot, get_fixture
from robots import Kinematic, get_robot
from solvers.problem import Problem

CACHE = ROOT / "results" / ".cache" / "reference"
# what run_sweep writes in its folder: each must be a file (or absent), checked before any work
OUT_FILES = ("results.csv", "results.csv.tmp", "results.parquet", "meta.json", "references.json",
             ".lock")


def make_problem(fixture: str, kappa: float, limits: dict | None = None,
                 path: dict | None = None) -> Problem:
    """A named fixture on its robot (the DELTA's, a serial arm's) with the sweep's limits (the
    robot's defaults where none are stated), an instance of a generated suite by its name, a
    robustness case (robust:<case>), or a [[paths]] entry from its spec (`path`)."""
    if path is not None:
        robot, geometry = config_paths.build_path(path, where=f"paths.{fixture}: ")
        return Problem.make(robot, geometry, kappa=kappa, name=fixture, **(limits or {}))
    case = robustness.case_of(fixture)
    if case is not None:
        return case.problem()
    for parse, jerk in ((copp_spline.parse_fixture, False), (copp_spline.parse_fixture3, True)):
        inst = parse(fixture)
        if inst is not None:
            path, own = copp_spline.instance(*inst, jerk=jerk)
            return Problem.make(Kinematic(copp_spline.JOINTS), path, kappa=kappa, **own)
    return Problem.make(get_robot(fixture_robot(fixture)), get_fixture(fixture), kappa=kappa,
                        **(limits or {}))


_PROBLEMS: dict = {}  # per worker process: (fixture, kappa, limits) -> Problem


def _problem(fixture: str, kappa: float, limits: dict | None, path: dict | None = None) -> Problem:
    """The worker's one Problem per (fixture, kappa, limits): a Problem is immutable, and its
    feasibility pre-check (not timed, tens of ms) is cached per instance, so every row of that
    problem after the first one a worker takes skips it."""
    key = (fixture, kappa, json.dumps(limits, sort_keys=True, default=repr),
           None if path is None else json.dumps(config_paths.meaning(path), sort_keys=True))
    if key not in _PROBLEMS:
        if len(_PROBLEMS) >= 64:  # a long suite: keep a worker's memory bounded
            _PROBLEMS.clear()
        _PROBLEMS[key] = make_problem(fixture, kappa, limits, path)
    return _PROBLEMS[key]


def row_task(task: dict, repeat: int):
    """One row: (row dict, s, sd, sdd) -- the profile's arrays, None where there is none (sdd: a
    second-order profile).  Runs in a child process or on a dask worker."""
    problem = _problem(task["fixture"], task["kappa"], task.get("limits"), task.get("path"))
    params = {"grid": task["grid"]}
    if task.get("nv"):
        params["nv"] = task["nv"]
    if task.get("tol") not in (None, ""):
        params["tol"] = float(task["tol"])
    # a warm-up solve on every row, not only a worker's first of each solver, so every row is
    # timed alike whatever its worker ran before (docs/benchmarks.md: the difference was not
    # measurable above the machine's drift, and the rule is the simpler one to state)
    row, sol = solve_and_judge(problem, task["solver"], task["fixture"], repeat=repeat,
                               audit=bool(task.get("audit")), **params)
    if not sol.has_profile:
        return row, None, None, None
    return row, sol.s, sol.sd, sol.sdd


def references(cfg: Config, cache_dir: Path, quiet: bool = False) -> dict:
    """The reference optimum per (fixture, kappa); none for a suite, whose gaps are to the best
    verified answer per instance (bench.report.suite)."""
    refs = {}
    if cfg.suite == robustness.NAME:
        refs = _expected(cfg, cache_dir, quiet)
    elif not cfg.suite:
        for fx, limits, path, grid, second in cfg.problems():
            for kappa in cfg.kappas:
                refs[(fx, kappa)] = get_reference(
                    make_problem(fx, kappa, limits, path), fx, grid, second, cache_dir=cache_dir,
                    announce=_announce(f"{fx} kappa={kappa:g}", quiet))
    if refs and not quiet:  # one line when nothing happens; a computed one was announced
        print(f"trajbench: references: {_sources(refs.values())}", file=sys.stderr, flush=True)
    return refs


def _announce(what: str, quiet: bool):
    """The line said before a reference is computed (a wait of seconds to minutes)."""
    if quiet:
        return None
    return lambda: print(f"trajbench: reference {what}: not shipped or cached, computing ...",
                         file=sys.stderr, flush=True)


def _sources(refs) -> str:
    """`8 shipped, 0 computed` (and the cached ones and closed forms, when there are any)."""
    count = {}
    for r in refs:
        count[r.get("source", "closed form")] = count.get(r.get("source", "closed form"), 0) + 1
    parts = [f"{count.pop('shipped', 0)} shipped", f"{count.pop('computed', 0)} computed"]
    if "cache" in count:
        parts.append(f"{count.pop('cache')} from the cache")
    return ", ".join(parts + [f"{n} {k}" for k, n in sorted(count.items())])


def _expected(cfg: Config, cache_dir: Path, quiet: bool) -> dict:
    """Each robustness case's expected outcome, as a reference entry: its closed form, its cached
    fine-grid reference, or none (infeasible)."""
    refs = {}
    for name in cfg.cases:
        case, fx = robustness.CASES[name], robustness.PREFIX + name
        if case.expect == "reference":
            ref = get_reference(case.problem(), fx, case.ref_grid or cfg.reference_grid,
                                cfg.second_grid, cache_dir=cache_dir,
                                announce=_announce(f"case {name}", quiet))
        else:
            ref = {"cost": case.time, "method": "closed form" if case.expect == "time" else
                   "infeasible (a proof: solvers.feasibility)", "flagged": False, "flags": [],
                   "source": "closed form" if case.expect == "time" else "infeasible"}
        refs[(fx, 1.0)] = {**ref, "fixture": fx, "kappa": 1.0, "expect": case.expect,
                           "tol": case.tol}
    return refs


def run_sweep(cfg: Config, out_dir: Path, *, resume: bool = False, quiet: bool = False,
              cache_dir: Path | None = None, save_profiles: bool = True, executor: str = "local",
              scheduler: str | None = None, audit: bool = False) -> Path:
    """Run (or resume) the sweep into out_dir, which it holds locked; returns out_dir.  `audit`:
    every row also audited (bench.judge.audit), the audits written to out_dir/audit.csv."""
    out_dir = Path(out_dir)
    writable_dir(out_dir, "--out", files=OUT_FILES, dirs=("profiles",))
    cache_dir = Path(cache_dir) if cache_dir else CACHE
    writable_dir(cache_dir, "the reference cache")
    # a table with a header only (a run stopped before its first row) holds nothing to keep
    if _holds_results(out_dir) and not resume:
        raise ResultsError(f"{out_dir} already holds results; pass --resume to continue it")
    with contextlib.ExitStack() as stack:
        run = stack.enter_context(executors.executor(executor, scheduler, cfg.jobs, cfg.timeout_s))
        stack.enter_context(exclusive(out_dir))
        if _holds_results(out_dir) and not resume:  # written while we waited
            raise ResultsError(f"{out_dir} already holds results; pass --resume to continue it")
        if resume:
            restore_csv(out_dir)  # a directory that kept only the parquet resumes from it
        meta = _start_meta(cfg, out_dir, resume, executor, scheduler)
        refs = references(cfg, cache_dir, quiet)
        (out_dir / "references.json").write_text(json.dumps(
            [{**v, "fixture": k[0], "kappa": k[1]} for k, v in refs.items()], indent=1))
        _rows(cfg, out_dir, run, refs, quiet=quiet, save_profiles=save_profiles,
              parallel=meta["timings_parallel"], audit=audit)
        meta["end"] = dt.datetime.now().isoformat(timespec="seconds")
        (out_dir / "meta.json").write_text(json.dumps(meta, indent=1))
        write_parquet(read_rows(out_dir / "results.csv"), out_dir / "results.parquet")
    return out_dir


def _holds_results(out_dir: Path) -> bool:
    """A table with a header only (a run stopped before its first row) holds nothing to keep."""
    return has_rows(out_dir / "results.csv") or (out_dir / "results.parquet").exists()


# meaning keys added after runs were made with meta.json, with the value those runs had
MEANING_ADDED = {"paths": []}


def _same_config(cfg: Config, out_dir: Path, meta: dict | None) -> None:
    """A resume under another configuration would mix rows of two sweeps (gaps to two references,
    meta.json naming one of them): refused, naming the keys that differ.  A table with rows but
    no readable meta.json cannot be told apart from another sweep's, so it is refused too."""
    filled = has_rows(out_dir / "results.csv")
    old = (meta or {}).get("config_meaning")
    if not isinstance(old, dict):
        if not filled:
            return
        why = ("has no readable meta.json" if meta is None else
               "has a meta.json from before configuration hashes")
        raise ResultsError(f"{out_dir}: holds results but {why}, so its configuration cannot be "
                           "checked; resume it with the version that started it, or choose "
                           "another --out")
    old = {**MEANING_ADDED, **old}  # a key added since that run was started: its empty value
    new = cfg.meaning()
    diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    if diff:
        raise ResultsError(f"{out_dir}: was run with another configuration (differs in "
                           f"{', '.join(diff)}); resume it with the same one, or choose another "
                           "--out")


def _start_meta(cfg: Config, out_dir: Path, resume: bool, executor: str, scheduler) -> dict:
    meta_file = out_dir / "meta.json"
    meta = None
    if resume:
        try:
            meta = provenance.read_json(meta_file, dict)
        except ValueError:  # unreadable: a table with rows is refused, an empty one starts anew
            meta = None
        _same_config(cfg, out_dir, meta)
        if meta is not None and not isinstance(meta.get("config_meaning"), dict):  # no rows
            meta = None
    meta = meta or {
        "git_commit": provenance.git_commit(), "lock_sha256": provenance.lock_hash(),
        "versions": provenance.versions(), "machine": provenance.machine(),
        "config_file": cfg.source, "config": cfg.raw, "config_meaning": cfg.meaning(),
        # each problem as the report rebuilds it (its limits; a [[paths]] entry's CSV text)
        "problems": {fx: {"limits": lim, "path": path} for fx, lim, path, *_ in
                     ([] if cfg.suite else cfg.problems())},
        "config_sha256": cfg.meaning_hash(), "jobs": cfg.jobs,
        "timings_parallel": cfg.jobs > 1 or executor == "dask", "executor": executor,
        "scheduler": scheduler, "start": dt.datetime.now().isoformat(timespec="seconds")}
    meta.setdefault("resumed", [])
    if resume:
        meta["resumed"].append(dt.datetime.now().isoformat(timespec="seconds"))
    meta_file.write_text(json.dumps(meta, indent=1))
    return meta


def _rows(cfg: Config, out_dir: Path, run, refs: dict, *, quiet: bool, save_profiles: bool,
          parallel: bool, audit: bool = False) -> None:
    """Every row not yet in results.csv, appended as it finishes."""
    (out_dir / "profiles").mkdir(exist_ok=True)
    csv_file = out_dir / "results.csv"
    done = {r["key"] for r in repair_table(csv_file, RESULTS)}
    every = cfg.tasks()
    todo = [{**t, "audit": True} if audit else t for t in every if task_key(t) not in done]
    progress = Progress(len(every), len(every) - len(todo), enabled=not quiet,
                        warmup=min(cfg.jobs, len(todo)))  # each worker's first row compiles
    events = run(row_task, [(i, (t, cfg.repeat)) for i, t in enumerate(todo)])
    try:
        with appender(csv_file, RESULTS) as add:
            for ev in events:
                t = todo[ev.key]
                if isinstance(ev, Started):
                    progress.show(_label(t))
                    continue
                row, s, sd, sdd = ev.value if isinstance(ev, Done) else \
                    ({"status": ev.status, "message": ev.message,
                      "crashed": ev.status == "failed"}, None, None, None)
                if save_profiles and s is not None:  # a third-order profile keeps its s''
                    extra = {} if sdd is None else {"sdd": sdd}
                    np.savez(profile_file(out_dir, task_key(t)), s=s, sd=sd, **extra)
                done_row = _finish(row, t, refs, parallel)
                add([done_row])
                if audit:
                    write_audit(out_dir / "audit.csv", done_row)
                progress.record(row.get("status"))
                progress.show(_label(t))
    finally:
        events.close()  # on Ctrl-C too: the running children are killed, not left behind
        progress.close()


def _label(t: dict) -> str:
    g = f"{t['grid']}x{t['nv']}" if t.get("nv") else f"N={t['grid']}"
    tol = f" tol={t['tol']:g}" if t.get("tol") is not None else ""
    return f"{t['solver']} {t['fixture']} kappa={t['kappa']:g} {g}{tol}"


def _finish(row: dict, task: dict, refs: dict, parallel: bool) -> dict:
    task = {k: v for k, v in task.items() if k not in ("limits", "path")}
    crashed = bool(row.pop("crashed", False))  # raised or died, not a solver's own "failed"
    row = {**task, **{k: v for k, v in row.items() if v is not None or k not in task}}
    row["key"] = task_key(task)
    ref = refs.get((task["fixture"], task["kappa"]), {})
    rc = ref.get("cost")
    row["reference_cost"] = rc
    cost = row.get("cost")
    row["gap"] = (cost - rc) / rc if (cost is not None and rc) else None
    row["parallel"] = parallel  # timed beside other rows: jobs > 1, or on a cluster
    if "expect" in ref:  # a robustness case: did the row give its expected outcome?
        row["expected"] = expected_text(ref["expect"], rc, ref["tol"])
        row["outcome"], row["correct"] = outcome(row, ref["expect"], rc, ref["tol"], crashed)
    if row.get("message"):  # one line per row: a traceback's newlines would split it
        row["message"] = " ".join(str(row["message"]).split())
    for k in JSON_COLUMNS:
        if k in row and row[k] is not None:
            row[k] = json.dumps(row[k])
    return row
