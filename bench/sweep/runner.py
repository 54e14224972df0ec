"""The sweep: every solver x fixture x grid x kappa, each row judged and compared with the reference.

Each row runs in its own child process (forkserver, modules preloaded) so a solver that hangs past
the per-run limit is killed and recorded as `timeout`, and one that crashes as `failed`; the sweep
goes on.  Rows are appended to results.csv and flushed as they finish, under an exclusive lock on
the directory; `resume` validates the table (bench.store.table) and skips the rows it holds.  Timing: a
warm-up call, then `repeat` timed calls in the child, median reported; the problem set-up (path
dynamics) is timed apart from the solve.
"""

from __future__ import annotations

import contextlib
import csv
import datetime as dt
import hashlib
import json
import multiprocessing as mp
import multiprocessing.connection as mp_connection
import os
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from bench.judge.optimum import get_reference
from bench.store.table import (
    ResultsError,
    Table,
    check_kappa,
    check_status,
    exclusive,
    need,
    read_table,
    repair_table,
    warn,
)
from bench.sweep.config import Config, task_key
from bench.sweep.executors import dask_client
from bench.sweep.lifeline import die_with_parent
from paths import copp_spline, fixture_robot, get_fixture
from paths.textfile import InputFileError, read_text
from robots import Kinematic, get_robot
from solvers.problem import Problem

COLUMNS = ["key", "solver", "fixture", "grid", "nv", "kappa", "status", "message", "claimed_cost",
           "cost", "reference_cost", "gap", "travel_time", "feasible", "max_torque_ratio",
           "max_velocity_ratio", "max_accel_ratio", "repair_scale", "compute_s", "setup_s",
           "repeats", "parallel", "ref_joint", "criterion_joint", "best_joint", "abs_diff_sums_deg",
           "joint_costs_verified", "suite", "instance", "seed", "tol"]
JSON_COLUMNS = {"abs_diff_sums_deg", "joint_costs_verified"}
from bench import ROOT  # noqa: E402


def profile_file(results_dir: Path, key: str) -> Path:
    """Where a row's (s, s') profile is kept, for the plots."""
    return Path(results_dir) / "profiles" / (key.replace("|", "_") + ".npz")


def make_problem(fixture: str, kappa: float) -> Problem:
    """A named fixture on its robot (the DELTA's, a serial arm's), or an instance of a generated
    suite by its fixture name."""
    inst = copp_spline.parse_fixture(fixture)
    if inst is not None:
        path, limits = copp_spline.instance(*inst)
        return Problem.make(Kinematic(copp_spline.JOINTS), path, kappa=kappa, **limits)
    return Problem.make(get_robot(fixture_robot(fixture)), get_fixture(fixture), kappa=kappa)


def row_task(task: dict, repeat: int):
    """One row: (row dict, s, sd or None).  Runs in a child process or on a dask worker."""
    from bench.judge.row import solve_and_judge

    problem = make_problem(task["fixture"], task["kappa"])
    params = {"grid": task["grid"]}
    if task.get("nv"):
        params["nv"] = task["nv"]
    if task.get("tol") not in (None, ""):
        params["tol"] = float(task["tol"])
    row, sol = solve_and_judge(problem, task["solver"], task["fixture"], repeat=repeat, **params)
    return row, (sol.s if sol.has_profile else None), (sol.sd if sol.has_profile else None)


def _child(conn, task: dict, repeat: int, work=None) -> None:  # pragma: no cover -- in the child
    """Send (result, the monotonic clock when it was ready): the parent enforces the limit on it."""
    die_with_parent()
    try:
        res = (work or row_task)(task, repeat)
    except BaseException as e:  # noqa: BLE001 -- reported as a failed row by the parent
        res = ({"status": "failed", "message": f"{type(e).__name__}: {e}"}, None, None)
    try:
        conn.send((res, time.monotonic()))
    finally:
        conn.close()


def forkserver_context():
    """The forkserver context with the preload.  A process has one forkserver, started by its
    first user with that user's preload list, so every user in the suite goes through here."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["bench.sweep.preload"])
    return ctx


def _check_row(row: dict) -> str | None:
    why = check_status(row) or check_kappa(row)
    if why is None and not (row["solver"] and row["fixture"]):
        why = "solver or fixture is empty"
    need(row, "grid", int)
    need(row, "nv", int, optional=True)
    for col in FLOAT_COLUMNS:
        need(row, col, float, optional=True)
    for col in INT_COLUMNS:
        need(row, col, int, optional=True)
    for col in ("feasible", "parallel"):
        need(row, col, bool, optional=True)
    for col in JSON_COLUMNS:
        need(row, col, json, optional=True)
    return why


FLOAT_COLUMNS = ["claimed_cost", "cost", "reference_cost", "gap", "travel_time", "max_torque_ratio",
                 "max_velocity_ratio", "max_accel_ratio", "repair_scale", "compute_s", "setup_s", "tol"]
INT_COLUMNS = ["repeats", "ref_joint", "criterion_joint", "best_joint", "instance", "seed"]
RESULTS = Table(COLUMNS, task_key, _check_row)


def read_rows(csv_file: Path) -> list[dict]:
    """The valid rows of a results table; a bad row is named on stderr and left out."""
    return read_table(csv_file, RESULTS)


class Progress:
    """Rows done / left, rate and ETA, and the current row: a tqdm bar on stderr."""

    def __init__(self, total: int, done: int, stream=sys.stderr, enabled: bool = True,
                 unit: str = "row"):
        from tqdm import tqdm

        self._bar = tqdm(total=total, initial=done, file=stream, disable=not enabled,
                         unit=unit, dynamic_ncols=True, smoothing=0.1)

    @property
    def done(self) -> int:
        return self._bar.n

    @done.setter
    def done(self, value: int) -> None:
        self._bar.update(value - self._bar.n)

    def show(self, current: str) -> None:
        self._bar.set_postfix_str(current, refresh=True)

    def close(self) -> None:
        self._bar.close()


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for pkg in ("numpy", "scipy", "toppra", "cvxpy", "clarabel", "casadi", "copp-py", "numba", "pandas"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def _git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


SIMD_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl",
              "avx512_vnni", "amx_tile", "asimd", "sve")  # what BLAS and the solvers dispatch on


def machine() -> dict:
    cpu, flags = "", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = (x.strip() for x in line.partition(":"))
            if key == "model name" and not cpu:
                cpu = value
            elif key in ("flags", "Features") and not flags:
                flags = set(value.split())
    except OSError:
        pass
    return {"cpu": cpu or platform.processor(), "cores": os.cpu_count(), "system": platform.platform(),
            "simd": [f for f in SIMD_FLAGS if f in flags]}


def lock_hash() -> str | None:
    """sha256 of the lock file the environment was installed from (None outside a checkout)."""
    f = ROOT / "requirements.lock"
    return hashlib.sha256(f.read_bytes()).hexdigest() if f.exists() else None


def references(cfg: Config, cache_dir: Path, quiet: bool = False) -> dict:
    """The reference optimum per (fixture, kappa); none for a suite, whose gaps are to the best
    verified answer per instance (bench.report.suite)."""
    refs = {}
    if cfg.suite:
        return refs
    for fx in cfg.fixtures:
        for kappa in cfg.kappas:
            if not quiet:
                print(f"reference: {fx} kappa={kappa:g} ...", file=sys.stderr, flush=True)
            refs[(fx, kappa)] = get_reference(make_problem(fx, kappa), fx, cfg.reference_grid,
                                              cfg.second_grid, cache_dir)
    return refs


def run_sweep(cfg: Config, out_dir: Path, resume: bool = False, quiet: bool = False,
              cache_dir: Path | None = None, save_profiles: bool = True, executor: str = "local",
              scheduler: str | None = None) -> Path:
    """Run (or resume) the sweep into out_dir, which it holds locked; returns out_dir."""
    out_dir = Path(out_dir)
    if (out_dir / "results.csv").exists() and not resume:
        raise ResultsError(f"{out_dir} already holds results; pass --resume to continue it")
    # the cluster first: a scheduler that cannot be reached must leave no file behind
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(dask_client(scheduler, cfg.jobs)) if executor == "dask" else None
        stack.enter_context(exclusive(out_dir))
        if (out_dir / "results.csv").exists() and not resume:  # written while we waited
            raise ResultsError(f"{out_dir} already holds results; pass --resume to continue it")
        _sweep(cfg, out_dir, resume, quiet, cache_dir, save_profiles, executor, scheduler, client)
    return out_dir


def _sweep(cfg, out_dir, resume, quiet, cache_dir, save_profiles, executor, scheduler, client):
    (out_dir / "profiles").mkdir(exist_ok=True)
    cache_dir = Path(cache_dir) if cache_dir else ROOT / "results" / ".cache" / "reference"
    meta_file = out_dir / "meta.json"
    meta = _read_meta(meta_file) if resume else None
    meta = meta or {
        "git_commit": _git_commit(), "lock_sha256": lock_hash(), "versions": _versions(),
        "machine": machine(),
        "config_file": cfg.source, "config": cfg.raw, "jobs": cfg.jobs,
        "timings_parallel": cfg.jobs > 1 or executor == "dask", "executor": executor,
        "scheduler": scheduler, "start": dt.datetime.now().isoformat(timespec="seconds")}
    meta.setdefault("resumed", [])
    if resume:
        meta["resumed"].append(dt.datetime.now().isoformat(timespec="seconds"))
    meta_file.write_text(json.dumps(meta, indent=1))

    refs = references(cfg, cache_dir, quiet)
    (out_dir / "references.json").write_text(json.dumps(
        [{**v, "fixture": k[0], "kappa": k[1]} for k, v in refs.items()], indent=1))

    csv_file = out_dir / "results.csv"
    done = {r["key"] for r in repair_table(csv_file, RESULTS)}
    tasks = [t for t in cfg.tasks() if task_key(t) not in done]
    progress = Progress(len(cfg.tasks()), len(cfg.tasks()) - len(tasks), enabled=not quiet)
    new_file = not csv_file.exists()
    runs = _dask_rows(cfg, tasks, client) if client is not None else _local_rows(cfg, tasks)
    try:
        with open(csv_file, "a", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
            if new_file:
                writer.writeheader()
                f.flush()
            for t, (row, s, sd) in runs:
                if t is None:  # a row started: show it
                    progress.show(_label(row))
                    continue
                if save_profiles and s is not None:
                    np.savez(profile_file(out_dir, task_key(t)), s=s, sd=sd)
                writer.writerow(_finish(row, t, refs, cfg))
                f.flush()
                os.fsync(f.fileno())
                progress.done += 1
                progress.show(_label(t))
    finally:
        runs.close()  # on Ctrl-C too: the running children are killed, not left behind
        progress.close()
    meta["end"] = dt.datetime.now().isoformat(timespec="seconds")
    meta_file.write_text(json.dumps(meta, indent=1))


def _read_meta(meta_file: Path) -> dict | None:
    if not meta_file.exists():
        return None
    try:
        meta = json.loads(read_text(meta_file))
        if not isinstance(meta, dict):
            raise ValueError("not a JSON object")
        return meta
    except (InputFileError, ValueError) as e:
        warn(f"{meta_file}: unreadable ({e}); written anew")
        return None


def _failed(message: str, status: str = "failed"):
    return {"status": status, "message": message}, None, None


def _local_rows(cfg: Config, tasks: list[dict], work=None):
    """Yield (task, result) as rows finish; (None, (task, ..)) when a row starts.

    A row's limit runs from its start; the parent sleeps until the next answer or the nearest
    limit, whichever comes first, and an answer the child finished after its limit is a timeout
    as well, so the limit holds to the scheduler's latency, not to a polling period."""
    ctx = forkserver_context()
    running, queue = {}, list(tasks)  # pipe -> (task, process, start)
    try:
        while queue or running:
            while queue and len(running) < cfg.jobs:
                t = queue.pop(0)
                rx, tx = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_child, args=(tx, t, cfg.repeat, work), daemon=True)
                p.start()
                t0 = time.monotonic()
                tx.close()
                running[rx] = (t, p, t0)
                yield None, (t, None, None)
            nearest = min(t0 for _, _, t0 in running.values()) + cfg.timeout_s
            ready = mp_connection.wait(list(running) + [p.sentinel for _, p, _ in running.values()],
                                       timeout=max(0.0, nearest - time.monotonic()))
            now = time.monotonic()
            for rx, (t, p, t0) in list(running.items()):
                res = None
                if rx in ready or p.sentinel in ready:
                    try:
                        res, at = rx.recv()
                        if at - t0 > cfg.timeout_s:
                            res = _failed(f"answered after {at - t0:.3g} s, over the "
                                          f"{cfg.timeout_s:g} s limit", "timeout")
                    except (EOFError, OSError):
                        res = _failed(f"worker died (exit {p.exitcode})")
                elif now - t0 >= cfg.timeout_s:
                    p.kill()
                    res = _failed(f"no answer within {cfg.timeout_s:g} s", "timeout")
                if res is not None:
                    p.join(timeout=5)
                    rx.close()
                    del running[rx]
                    yield t, res
    finally:
        for rx, (_, p, _) in running.items():
            p.kill()
            p.join(timeout=5)
            rx.close()


def _dask_rows(cfg: Config, tasks: list[dict], client):
    """The same on a dask.distributed cluster (a local one when no address is given).

    A row past the limit is cancelled and recorded as `timeout`; dask cannot kill a running task,
    so a truly hung solver keeps that worker busy -- the local executor can, and is the default.
    """
    from dask.distributed import wait

    running, queue = {}, list(tasks)
    try:
        while queue or running:
            while queue and len(running) < cfg.jobs:
                t = queue.pop(0)
                running[client.submit(row_task, t, cfg.repeat, pure=False)] = (t, time.monotonic())
                yield None, (t, None, None)
            try:
                wait(list(running), timeout=0.5, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished in this half second: check the limits
                pass
            for fut, (t, t0) in list(running.items()):
                if fut.done():
                    try:
                        res = fut.result()
                    except Exception as e:  # noqa: BLE001 -- recorded, the sweep goes on
                        res = _failed(f"{type(e).__name__}: {e}")
                elif time.monotonic() - t0 > cfg.timeout_s:
                    fut.cancel()
                    res = _failed(f"no answer within {cfg.timeout_s:g} s", "timeout")
                else:
                    continue
                del running[fut]
                yield t, res
    finally:
        for fut in running:
            fut.cancel()


def _label(t: dict) -> str:
    g = f"{t['grid']}x{t['nv']}" if t.get("nv") else f"N={t['grid']}"
    tol = f" tol={t['tol']:g}" if t.get("tol") is not None else ""
    return f"{t['solver']} {t['fixture']} kappa={t['kappa']:g} {g}{tol}"


def _finish(row: dict, task: dict, refs: dict, cfg: Config) -> dict:
    row = {**task, **{k: v for k, v in row.items() if v is not None or k not in task}}
    row["key"] = task_key(task)
    ref = refs.get((task["fixture"], task["kappa"]), {})
    rc = ref.get("cost")
    row["reference_cost"] = rc
    cost = row.get("cost")
    row["gap"] = (cost - rc) / rc if (cost is not None and rc) else None
    row["parallel"] = cfg.jobs > 1
    if row.get("message"):  # one line per row: a traceback's newlines would split it
        row["message"] = " ".join(str(row["message"]).split())
    for k in JSON_COLUMNS:
        if k in row and row[k] is not None:
            row[k] = json.dumps(row[k])
    return row
