"""The criterion study on a random path corpus: does the joint selection criterion hold?

For each path (and each kappa and DP grid): `singh-all` (the modified Singh DP with every joint as
reference, each answer judged by the referee), `singh-modified` with Criterion 1's joint (timed
against singh-all: the compute the criterion saves), a fine-grid reference optimum, and the pick of
every rule of bench.criterion.rules.

One task per path; its rows are appended as it finishes and the study resumes from what it holds;
it runs on either executor of bench.sweep.executors (results identical, timing columns aside).
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np

from bench.criterion.rules import RULES, joint_shares, reachable_top, rule_picks
from bench.judge.row import check_memory, solve_and_judge
from bench.store.provenance import read_json
from bench.store.table import (
    ResultsError,
    Table,
    appender,
    check_kappa,
    exclusive,
    has_rows,
    need,
    repair_table,
    warn,
    write_table,
)
from bench.sweep import executors
from bench.sweep.executors import Done, Failed
from bench.sweep.progress import Progress
from paths.random_paths import corpus_path
from robots import get_robot
from solvers.problem import Problem

TIMING_COLUMNS = {"time_pick_s", "time_all_s"}


COLUMNS = ["path", "kappa", "grid", "nv", "abs_diff_sums_deg", "joint_costs", "joint_costs_claimed",
           "reference_cost", "best_joint", "best_joint_claimed", *[f"pick_{r}" for r in RULES],
           "repaired", "shares", "time_pick_s", "time_all_s", "length_m", "waypoints"]


STUDY_FORMAT = 2  # bumped when the table's meaning changes: a resumed study must match


def _cheapest(costs: dict) -> int | None:
    finite = {j: c for j, c in costs.items() if c is not None}
    return min(finite, key=finite.get) if finite else None


def _reference(problem: Problem, name: str, ref_grid: int) -> float | None:
    solver = "copp-ra" if problem.kappa == 1 else "socp-casadi"
    row, _ = solve_and_judge(problem, solver, name, grid=ref_grid, warmup=False)
    return row["cost"] if row["status"] == "optimal" else None


def study_path(seed: int, index: int, spec: dict) -> list[dict]:
    """All rows of one path: picklable arguments only, so any executor can run it.  spec: grids,
    kappas, ref_grid, robot, segment_time, vmax, level_range (run_study's, by name)."""
    return _study_path(seed, index, **spec)


def _study_path(seed: int, index: int, *, grids: list[tuple[int, int]], kappas: list[float],
                ref_grid: int = 1600, robot: str = "delta", segment_time: str = "path",
                vmax: float | None = None, level_range: str = "vmax") -> list[dict]:
    """vmax: the joint velocity limit (None: the robot's); level_range "vmax": the DP's levels
    span [0, vmax], "reachable": [0, the reachable top] (`reachable_top`)."""
    if level_range not in ("vmax", "reachable"):
        raise ValueError(f"level_range must be vmax or reachable, got {level_range!r}")
    robot = get_robot(robot)
    path = corpus_path(seed, index, robot)
    rows = []
    for kappa in kappas:
        problem = Problem.make(robot, path, kappa=kappa, vmax=vmax)
        ref = _reference(problem, path.name, ref_grid)
        for grid, nv in grids:
            dyn = problem.grid_dynamics(grid)
            top = reachable_top(problem, grid) if level_range == "reachable" else None
            shares = joint_shares(problem, dyn, nv, top)
            picks = rule_picks(problem, dyn, nv, np.random.default_rng([seed, index, 7]), shares)
            # every joint as reference in one call (its verified per-joint costs), then the
            # criterion's joint alone: the two timings are what the criterion saves
            kw = {"grid": grid, "nv": nv, "segment_time": segment_time, "level_top": top}
            every, _ = solve_and_judge(problem, "singh-all", path.name, **kw)
            pick, _ = solve_and_judge(problem, "singh-modified", path.name, **kw)
            if not picks["criterion-1"] == every["criterion_joint"] == pick["ref_joint"]:
                raise RuntimeError(f"path {index}: the study's Criterion 1 disagrees with the solvers'")
            costs = every["joint_costs_verified"]
            claimed = {j: (c if np.isfinite(c) else None) for j, c in every["joint_costs"].items()}
            best = _cheapest(costs)
            rows.append({
                "path": index, "kappa": kappa, "grid": grid, "nv": nv,
                "abs_diff_sums_deg": json.dumps(every["abs_diff_sums_deg"]),
                "joint_costs": json.dumps(costs), "joint_costs_claimed": json.dumps(claimed),
                "reference_cost": ref, "best_joint": best, "best_joint_claimed": _cheapest(claimed),
                "repaired": every["joint_profiles_repaired"], "shares": json.dumps(shares),
                **{f"pick_{r}": picks[r] for r in RULES},
                "time_pick_s": pick["compute_s"], "time_all_s": every["compute_s"],
                "length_m": round(path.length(), 6), "waypoints": len(path.points),
            })
    return rows


def _check_row(row: dict) -> str | None:
    for col in ("path", "grid", "nv", "waypoints", *[f"pick_{r}" for r in RULES]):
        need(row, col, int)
    need(row, "best_joint", int, optional=True)
    need(row, "best_joint_claimed", int, optional=True)
    need(row, "repaired", int)
    if not isinstance(need(row, "shares", json), dict):
        return "column shares is not a JSON object"
    if not isinstance(need(row, "joint_costs_claimed", json), dict):
        return "column joint_costs_claimed is not a JSON object"
    for col in ("time_pick_s", "time_all_s", "length_m"):
        need(row, col, float)
    need(row, "reference_cost", float, optional=True)
    if not isinstance(need(row, "joint_costs", json), dict):
        return "column joint_costs is not a JSON object"
    if not isinstance(need(row, "abs_diff_sums_deg", json), list):
        return "column abs_diff_sums_deg is not a JSON list"
    return check_kappa(row)


def _row_key(row: dict) -> str:
    return f"{int(row['path'])}|{float(row['kappa']):g}|{int(row['grid'])}|{int(row['nv'])}"


CRITERION = Table(COLUMNS, _row_key, _check_row)


# what a resumed study must share
STUDY_KEYS = ("format", "seed", "grids", "kappas", "reference_grid", "robot", "segment_time", "vmax",
              "level_range")


def check_study_memory(grids, kappas, ref_grid: int, robot: str = "delta") -> None:
    """The sweep's memory guard (bench.judge.row.check_memory) for every solve of a study, before
    any file is made: the DPs at each (grid, nv), the reference at ref_grid."""
    joints = get_robot(robot).n_joints
    for grid, nv in grids:
        for name in ("singh-all", "singh-modified"):
            check_memory(name, grid, nv, joints, where=f"--grid {grid} --nv {nv}: ")
    for kappa in kappas:
        name = "copp-ra" if kappa == 1 else "socp-casadi"
        check_memory(name, ref_grid, None, joints, where=f"--ref-grid {ref_grid}: ")


def _resume(out_dir: Path, study: dict) -> set[int]:
    """The paths already done in out_dir: its table repaired, a path counted only with all its
    (kappa, grid) rows; a study with other parameters is refused, not mixed in, and so is a table
    without its study.json (nothing says which corpus, seed or reference its rows are of)."""
    csv_file, study_file = out_dir / "criterion.csv", out_dir / "study.json"
    if has_rows(csv_file) and not study_file.exists():
        raise ResultsError(f"{csv_file}: holds rows but {study_file.name} is missing, so their seed, "
                           "corpus and reference are unknown; restore it, remove the table, or "
                           "choose another --out")
    if csv_file.exists() and study_file.exists():
        try:
            old = read_json(study_file, dict)
        except ValueError as e:
            raise ResultsError(f"{e}; remove {out_dir} or choose another --out") from None
        old.setdefault("robot", "delta")  # studies from before the serial arms
        old.setdefault("format", 1)
        old.setdefault("vmax", None)
        old.setdefault("level_range", "vmax")
        diff = [k for k in STUDY_KEYS if json.loads(json.dumps(old.get(k))) !=
                json.loads(json.dumps(study[k]))]
        if diff:
            raise ResultsError(f"{out_dir}: holds a study with another {diff[0]} "
                               f"({old.get(diff[0])!r}); choose another --out")
    rows = repair_table(csv_file, CRITERION)
    want = {(float(k), int(g), int(nv)) for k in study["kappas"] for g, nv in study["grids"]}
    have: dict[int, set] = {}
    for r in rows:
        have.setdefault(int(r["path"]), set()).add((float(r["kappa"]), int(r["grid"]), int(r["nv"])))
    beyond = sorted(p for p in have if p >= study["paths"])
    if beyond:  # study.json would say fewer paths than the table holds
        raise ResultsError(f"{csv_file}: holds path {beyond[-1]}, beyond --paths {study['paths']}; "
                           f"pass --paths {beyond[-1] + 1} or more, or choose another --out")
    partial = sorted(p for p, s in have.items() if s != want)
    if partial:
        warn(f"{csv_file}: path(s) {', '.join(map(str, partial))} lack some of their rows; "
             "recomputed")
        write_table(csv_file, CRITERION, [r for r in rows if int(r["path"]) not in partial])
    return set(have) - set(partial)


def run_study(n_paths: int, seed: int, *, grids, kappas, out_dir: str | Path, executor: str = "local",
              scheduler: str | None = None, jobs: int = 1, ref_grid: int = 1600,
              progress: bool = True, robot: str = "delta", segment_time: str = "path",
              vmax: float | None = None, level_range: str = "vmax") -> Path:
    """Study n_paths paths into out_dir (held locked), resuming what it holds; the table's path."""
    out_dir = Path(out_dir)
    csv_file = out_dir / "criterion.csv"
    check_study_memory(grids, kappas, ref_grid, robot)
    study = {"paths": n_paths, "seed": seed, "grids": [list(g) for g in grids],
             "kappas": list(kappas), "executor": executor, "scheduler": scheduler, "jobs": jobs,
             "reference_grid": ref_grid, "robot": robot, "segment_time": segment_time,
             "vmax": vmax, "level_range": level_range, "format": STUDY_FORMAT}
    with contextlib.ExitStack() as stack:
        run = stack.enter_context(executors.executor(executor, scheduler, jobs))
        stack.enter_context(exclusive(out_dir))
        done = _resume(out_dir, study)
        (out_dir / "study.json").write_text(json.dumps(study, indent=1))
        spec = {"grids": [tuple(g) for g in grids], "kappas": list(kappas), "ref_grid": ref_grid,
                "robot": robot, "segment_time": segment_time, "vmax": vmax,
                "level_range": level_range}
        todo = [(i, (seed, i, spec)) for i in range(n_paths) if i not in done]
        events = run(study_path, todo)
        bar = Progress(n_paths, n_paths - len(todo), enabled=progress, unit="path")
        try:
            with appender(csv_file, CRITERION) as add:
                for ev in events:
                    if isinstance(ev, Failed):  # a path the study cannot do stops the study
                        raise RuntimeError(f"path {ev.key}: {ev.status}: {ev.message}")
                    if isinstance(ev, Done):
                        add(ev.value)
                        bar.record(None)
                    bar.show(f"path {ev.key}")
        finally:
            events.close()
            bar.close()
    return csv_file


SENSITIVITY_GRID = (80, 80)  # the base case's DP grid


# one-at-a-time variations of the study's base case (the DELTA corpus, its vmax of 20 rad/s, levels
# on [0, vmax], grid 80 x 80, kappa = 1): the vmax, level-range and corpus variants are studies of
# their own (out_dir/variants/NAME), the grid and kappa ones are read from the main study
VARIANTS = {"vmax 5 rad/s": ("vmax5", {"vmax": 5.0}), "vmax 8 rad/s": ("vmax8", {"vmax": 8.0}),
            "levels on [0, reachable top]": ("reachable", {"level_range": "reachable"}),
            "UR5 corpus (6 joints)": ("ur5", {"robot": "ur5"})}  # name -> (folder, study options)


def run_sensitivity(n_paths: int, seed: int, out_dir: str | Path, *, ref_grid: int = 800,
                    executor: str = "local", scheduler: str | None = None, jobs: int = 1,
                    progress: bool = True, segment_time: str = "path") -> dict[str, Path]:
    """The variant studies (resumable, each in its own locked directory): name -> its table."""
    out = {}
    for name, (folder, kw) in VARIANTS.items():
        sub = Path(out_dir) / "variants" / folder
        out[name] = run_study(n_paths, seed, grids=[SENSITIVITY_GRID], kappas=[1.0], out_dir=sub,
                              executor=executor,
                              scheduler=scheduler, jobs=jobs, ref_grid=ref_grid, progress=progress,
                              segment_time=segment_time, **kw)
    return out

