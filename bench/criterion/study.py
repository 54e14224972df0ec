"""Does the joint selection criterion hold?  The study of issue 5 on a random path corpus.

For each path (and each kappa and DP grid): `singh-all` (the modified Singh DP with every joint as
reference, each answer judged by the referee), `singh-modified` with Criterion 1's joint (timed
against singh-all: the compute the criterion saves), a fine-grid reference optimum, and the pick of
every selection rule.  Rules use only the path geometry, as Criterion 1 does:

- `criterion-1`: the paper's eq. (18), lowest sum among the comparable joints;
- `largest-sum`: the joint that moves most;
- `farthest-from-zero`: the joint whose min_s |q'_i(s)| is largest (never turns back);
- `random`: a joint drawn from the path's own seeded generator;
- `coverage` (this suite's rule): the joint with the largest mean over s of
  |q'_i(s)| / max_j |q'_j(s)| -- the share of its velocity levels that stays below the
  velocity-limit curve, i.e. how finely its grid resolves the path speed.

One task per path; results are appended per path and resumable; executors: a local process pool or
a dask.distributed cluster (results identical, timing columns aside).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
from pathlib import Path

import numpy as np

from bench.judge.row import solve_and_judge
from bench.store.table import (
    ResultsError,
    Table,
    check_kappa,
    exclusive,
    need,
    read_table,
    repair_table,
    warn,
    write_table,
)
from bench.sweep.executors import dask_client
from bench.sweep.lifeline import die_with_parent
from bench.sweep.runner import Progress, forkserver_context
from paths.random_paths import corpus_path
from paths.textfile import InputFileError, read_text
from robots import get_robot
from solvers.problem import Problem
from solvers.singh import abs_diff_sums, criterion_pick, level_share

# rules that pick one joint from the geometry; "random" is one seeded draw per path, and the
# summary adds "random (exact)", the expectation over a uniform pick among the usable joints
RULES = ["criterion-1", "criterion-1-strict", "largest-sum", "farthest-from-zero", "share", "random"]
RANKINGS = ("verified", "claimed")
EXACT_RANDOM = "random (exact)"  # best joint by the referee's cost, or by the DP's own
TIMING_COLUMNS = {"time_pick_s", "time_all_s"}
COLUMNS = ["path", "kappa", "grid", "nv", "abs_diff_sums_deg", "joint_costs", "joint_costs_claimed",
           "reference_cost", "best_joint", "best_joint_claimed", *[f"pick_{r}" for r in RULES],
           "repaired", "shares", "time_pick_s", "time_all_s", "length_m", "waypoints"]
STUDY_FORMAT = 2  # bumped when the table's meaning changes: a resumed study must match


def rule_picks(problem: Problem, dyn, nv: int, rng: np.random.Generator,
               shares: dict[int, float] | None = None) -> dict[str, int]:
    """Every rule's reference joint (1-based) from the path geometry (and, for `share`, the
    velocity-limit curve the DP's levels are checked against):

    - criterion-1: eq. 18, the lowest sum among the comparable joints (sum >= 1/3 of the largest);
    - criterion-1-strict: eq. 18 read strictly, the lowest sum among all joints that move;
    - largest-sum: the joint that moves most;  farthest-from-zero: the largest min_s |q'_i|;
    - share: the joint with the largest share of its velocity levels at or below the
      velocity-limit curve, counted exactly on this grid (the levels the modified DP can use);
    - random: one draw from the path's own seeded generator.

    `shares`: `joint_shares` already counted (levels on [0, vmax] when not given)."""
    sums = abs_diff_sums(dyn.q)
    aq = np.abs(dyn.dq)
    shares = shares if shares is not None else joint_shares(problem, dyn, nv)
    return {"criterion-1": criterion_pick(sums) + 1,
            "criterion-1-strict": criterion_pick(sums, fraction=0.0) + 1,
            "largest-sum": int(np.argmax(sums)) + 1,
            "farthest-from-zero": int(np.argmax(aq.min(axis=0))) + 1,
            "share": max(shares, key=shares.get),
            "random": int(rng.integers(0, dyn.q.shape[1])) + 1}


def joint_shares(problem: Problem, dyn, nv: int, level_top=None) -> dict[int, float]:
    """Each moving joint's (1-based) share of levels at or below the velocity-limit curve."""
    sums = abs_diff_sums(dyn.q)
    return {int(i) + 1: level_share(problem, dyn, int(i), nv, level_top=level_top)
            for i in np.flatnonzero(sums > 1e-9)}


def reachable_top(problem: Problem, grid: int) -> tuple[float, ...]:
    """Per joint, the largest |q'_i| s' on the time-optimal profile (copp-ra on this grid): no
    feasible profile moves the joint faster, so levels above it are never usable."""
    from dataclasses import replace

    fastest = replace(problem, kappa=1.0, tf=None)
    row, sol = solve_and_judge(fastest, "copp-ra", problem.name, grid=grid, warmup=False)
    if not sol.has_profile:
        raise RuntimeError(f"{problem.name}: no time-optimal profile for the reachable top "
                           f"({row['status']})")
    dq = fastest.node_dynamics(sol.s).dq
    return tuple(float(v) for v in (np.abs(dq) * sol.sd[:, None]).max(axis=0))


def _cheapest(costs: dict) -> int | None:
    finite = {j: c for j, c in costs.items() if c is not None}
    return min(finite, key=finite.get) if finite else None


def _reference(problem: Problem, name: str, ref_grid: int) -> float | None:
    solver = "copp-ra" if problem.kappa == 1 else "socp-casadi"
    row, _ = solve_and_judge(problem, solver, name, grid=ref_grid, warmup=False)
    return row["cost"] if row["status"] == "optimal" else None


def study_path(seed: int, index: int, grids: list[tuple[int, int]], kappas: list[float],
               ref_grid: int = 1600, robot: str = "delta", segment_time: str = "path",
               vmax: float | None = None, level_range: str = "vmax") -> list[dict]:
    """All rows of one path: picklable arguments only, so any executor can run it.

    vmax: the joint velocity limit (None: the robot's); level_range "vmax": the DP's levels span
    [0, vmax], "reachable": [0, the reachable top] (`reachable_top`)."""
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


# --- executors ---------------------------------------------------------------------------------
def _local_map(fn, args_list, jobs):
    if jobs <= 1:
        for a in args_list:
            yield a, fn(*a)
        return
    import concurrent.futures as cf

    # the runner's forkserver context: one server per process, so every user must preload alike
    ex = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=forkserver_context(),
                                initializer=die_with_parent)
    try:
        futs = {ex.submit(fn, *a): a for a in args_list}
        for f in cf.as_completed(futs):
            yield futs[f], f.result()
    except BaseException:  # Ctrl-C or a failed path: no worker is left computing
        for proc in list((ex._processes or {}).values()):
            proc.kill()
        raise
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def _dask_map(fn, args_list, client):
    from dask.distributed import as_completed

    futs = {client.submit(fn, *a, pure=False): a for a in args_list}
    for f in as_completed(list(futs)):
        yield futs[f], f.result()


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


def _resume(out_dir: Path, study: dict) -> set[int]:
    """The paths already done in out_dir: its table repaired, a path counted only with all its
    (kappa, grid) rows; a study with other parameters is refused, not mixed in."""
    csv_file, study_file = out_dir / "criterion.csv", out_dir / "study.json"
    if csv_file.exists() and study_file.exists():
        try:
            old = json.loads(read_text(study_file))
            if not isinstance(old, dict):
                raise ValueError("not a JSON object")
        except (InputFileError, ValueError) as e:
            raise ResultsError(f"{study_file}: unreadable ({e}); remove {out_dir} or choose "
                               "another --out") from None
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
    partial = sorted(p for p, s in have.items() if s != want)
    if partial:
        warn(f"{csv_file}: path(s) {', '.join(map(str, partial))} lack some of their rows; "
             "recomputed")
        write_table(csv_file, CRITERION, [r for r in rows if int(r["path"]) not in partial])
    return set(have) - set(partial)


def run_study(n_paths: int, seed: int, grids, kappas, out_dir: str | Path, executor: str = "local",
              scheduler: str | None = None, jobs: int = 1, ref_grid: int = 1600,
              progress: bool = True, robot: str = "delta", segment_time: str = "path",
              vmax: float | None = None, level_range: str = "vmax") -> Path:
    """Study n_paths paths into out_dir (held locked), resuming what it holds; the table's path."""
    if executor not in ("local", "dask"):
        raise ValueError(f"unknown executor {executor!r}; valid: local, dask")
    out_dir = Path(out_dir)
    csv_file = out_dir / "criterion.csv"
    study = {"paths": n_paths, "seed": seed, "grids": [list(g) for g in grids],
             "kappas": list(kappas), "executor": executor, "scheduler": scheduler, "jobs": jobs,
             "reference_grid": ref_grid, "robot": robot, "segment_time": segment_time,
             "vmax": vmax, "level_range": level_range, "format": STUDY_FORMAT}
    with contextlib.ExitStack() as stack:
        # the cluster first: a scheduler that cannot be reached must leave no file behind
        client = stack.enter_context(dask_client(scheduler, jobs)) if executor == "dask" else None
        stack.enter_context(exclusive(out_dir))
        done = _resume(out_dir, study)
        (out_dir / "study.json").write_text(json.dumps(study, indent=1))
        todo = [(seed, i, [tuple(g) for g in grids], list(kappas), ref_grid, robot, segment_time,
                 vmax, level_range)
                for i in range(n_paths) if i not in done]
        results = (_dask_map(study_path, todo, client) if client is not None
                   else _local_map(study_path, todo, jobs))
        new = not csv_file.exists()
        bar = Progress(n_paths, n_paths - len(todo), enabled=progress, unit="path")
        try:
            with open(csv_file, "a", newline="", encoding="utf-8") as f:
                w = csv.DictWriter(f, fieldnames=COLUMNS)
                if new:
                    w.writeheader()
                for args, rows in results:
                    w.writerows(rows)
                    f.flush()
                    os.fsync(f.fileno())
                    bar.done += 1
                    bar.show(f"path {args[1]}")
        finally:
            results.close()
            bar.close()
    return csv_file


# --- sensitivity ---------------------------------------------------------------------------------
# one-at-a-time variations of the study's base case (the DELTA corpus, its vmax of 20 rad/s, levels
# on [0, vmax], grid 80 x 80, kappa = 1): the vmax, level-range and corpus variants are studies of
# their own (out_dir/variants/NAME), the grid and kappa ones are read from the main study
VARIANTS = {"vmax 5 rad/s": ("vmax5", {"vmax": 5.0}), "vmax 8 rad/s": ("vmax8", {"vmax": 8.0}),
            "levels on [0, reachable top]": ("reachable", {"level_range": "reachable"}),
            "UR5 corpus (6 joints)": ("ur5", {"robot": "ur5"})}  # name -> (folder, study options)
SENSITIVITY_RULES = ["criterion-1", "criterion-1-strict", "largest-sum", "share", EXACT_RANDOM]
BASE_GRID = (80, 80)


def run_sensitivity(n_paths: int, seed: int, out_dir: str | Path, ref_grid: int = 800,
                    executor: str = "local", scheduler: str | None = None, jobs: int = 1,
                    progress: bool = True, segment_time: str = "path") -> dict[str, Path]:
    """The variant studies (resumable, each in its own locked directory): name -> its table."""
    out = {}
    for name, (folder, kw) in VARIANTS.items():
        sub = Path(out_dir) / "variants" / folder
        out[name] = run_study(n_paths, seed, [BASE_GRID], [1.0], sub, executor=executor,
                              scheduler=scheduler, jobs=jobs, ref_grid=ref_grid, progress=progress,
                              segment_time=segment_time, **kw)
    return out


def sensitivity_table(main_rows: list[dict], variants: dict[str, Path]) -> list[dict]:
    """Rows (variant, n, repaired share, {rule: (hit, lo, hi)}) on the verified ranking."""
    def line(name, rows, kappa=1.0, grid=BASE_GRID[0]):
        summ = {s["rule"]: s for s in summarise(rows) if s["kappa"] == kappa and s["grid"] == grid
                and s["ranking"] == "verified"}
        sub = [r for r in rows if r["kappa"] == kappa and int(r["grid"]) == grid]
        prof = sum(len(r["joint_costs"]) for r in sub)
        return {"variant": name, "n": len(sub),
                "repaired": sum(int(r["repaired"]) for r in sub) / max(prof, 1),
                **{rule: (summ[rule]["hit_rate"], summ[rule]["ci_lo"], summ[rule]["ci_hi"])
                   for rule in SENSITIVITY_RULES if rule in summ}}

    grids = sorted({int(r["grid"]) for r in main_rows})
    kappas = sorted({r["kappa"] for r in main_rows}, reverse=True)
    base_grid = BASE_GRID[0] if BASE_GRID[0] in grids else grids[len(grids) // 2]
    out = [line("base: DELTA, vmax 20 rad/s, levels on [0, vmax], 80 x 80, kappa 1", main_rows,
                grid=base_grid)]
    out += [line(f"grid {g}", main_rows, grid=g) for g in grids if g != base_grid]
    out += [line(f"kappa {k:g}", main_rows, kappa=k, grid=base_grid) for k in kappas if k != 1.0]
    out += [line(name, load_rows(f)) for name, f in variants.items()]
    return out


def mechanism_plot(rows: list[dict], file: Path) -> float | None:
    """Per path and joint, the share of its levels under the velocity-limit curve against its
    regret (kappa = 1 at 80 x 80, or the study's middle grid); returns how often the largest-share
    joint is the best one (None when the study has no kappa = 1 rows)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grids = sorted({int(r["grid"]) for r in rows if r["kappa"] == 1.0})
    if not grids:
        return None
    grid = BASE_GRID[0] if BASE_GRID[0] in grids else grids[len(grids) // 2]
    sub = [r for r in rows if r["kappa"] == 1.0 and int(r["grid"]) == grid and r["best_joint"]]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    xs, ys, best = [], [], []
    wins = 0
    for r in sub:
        shares = {int(k): v for k, v in json.loads(r["shares"]).items()}
        costs, b = r["joint_costs"], r["best_joint"]
        for j, c in costs.items():
            if c is not None and j in shares:
                xs.append(shares[j])
                ys.append(max((c - costs[b]) / costs[b], 1e-5) * 100)
                best.append(j == b)
        wins += max(shares, key=shares.get) == b
    xs, ys, best = np.array(xs), np.array(ys), np.array(best, bool)
    ax.scatter(xs[~best], ys[~best], s=9, alpha=0.5, label="other joints")
    ax.scatter(xs[best], ys[best], s=9, alpha=0.7, color="C3", label="best joint (plotted at 1e-3 %)")
    ax.set_yscale("log")
    ax.set_xlabel("share of the joint's velocity levels at or below the velocity-limit curve")
    ax.set_ylabel("regret of the joint as reference (%)")
    rate = wins / len(sub) if sub else math.nan
    ax.set_title(f"the mechanism ({grid}x{grid}): largest share best on {rate:.0%} of {len(sub)} paths")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(file, dpi=110)
    plt.close(fig)
    return rate


# The source paper's two examples (Tables 2-3, 80 x 80 and 50 x 50, time-optimal): per joint as
# i*, (sum of absolute angle differences in degrees, modified Singh cost in s)
PAPER_EXAMPLES = {1: {1: (15.2207, 0.2580), 2: (28.8829, 0.3997), 3: (19.0677, 0.2971)},
                  2: {1: (11.7408, 0.4300), 2: (11.0382, 0.3996), 3: (11.9253, 0.4367)}}


def paper_beside_us(rows: list[dict], summary: list[dict]) -> list[str]:
    """The report's section "What the source paper shows and what we find"."""
    md = ["## What the source paper shows and what we find", ""]
    for ex, joints in PAPER_EXAMPLES.items():
        low = min(joints, key=lambda j: joints[j][0])
        best = min(joints, key=lambda j: joints[j][1])
        costs = [c for _, c in joints.values()]
        md.append(f"- Paper, Example {ex}: Criterion 1's joint (lowest sum: joint {low}) is "
                  f"{'the best' if low == best else 'not the best'} reference joint; the joints' "
                  f"costs spread by {max(costs) / min(costs) - 1:.0%}.")
    spreads = []
    for r in rows:
        c = [v for v in r["joint_costs"].values() if v is not None]
        if len(c) > 1:
            spreads.append(max(c) / min(c) - 1)
    if spreads:
        md.append(f"- Here, over {len(rows)} (path, kappa, grid) rows: the joints' verified costs "
                  f"spread by a median {np.median(spreads):.1%} (p90 {np.percentile(spreads, 90):.1%}"
                  f", max {max(spreads):.1%}).")
    for s in summary:
        if s["rule"] in ("criterion-1", "criterion-1-strict", "largest-sum", EXACT_RANDOM) \
                and s["ranking"] == "verified":
            md.append(f"- kappa {s['kappa']:g}, {s['grid']}x{s['nv']}: {s['rule']} hits "
                      f"{s['hit_rate']:.1%} ({s['ci_lo']:.1%}–{s['ci_hi']:.1%}).")
    md += ["- Why no convention reproduces the paper, from what it states: it gives neither its "
           "paths' coordinates nor its velocity limits, and its example tables are two paths; its "
           "eq. 16 makes the other joints' velocities depend on the whole future and its eq. 9 "
           "lacks the 1/dt, so its DP is not fully defined; its Example 1 claims a time (0.2580 s) "
           "below its own phase-plane optimum (0.2655 s), which a DP checked only at its nodes can "
           "do and a referee that checks between nodes does not allow.", ""]
    return md


# --- analysis ----------------------------------------------------------------------------------
def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval for a proportion k / n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def load_rows(csv_file: str | Path) -> list[dict]:
    """The study's valid rows, parsed; a bad row is named on stderr and left out."""
    if not Path(csv_file).is_file():
        raise ResultsError(f"{csv_file}: no such study table")
    rows = read_table(csv_file, CRITERION)
    for r in rows:
        for col in ("joint_costs", "joint_costs_claimed"):
            r[col] = {int(k): v for k, v in json.loads(r[col]).items()}
        r["kappa"] = float(r["kappa"])
        for col in ("best_joint", "best_joint_claimed"):
            r[col] = int(r[col]) if r[col] else None
    return rows


def summarise(rows: list[dict]) -> list[dict]:
    """Per (kappa, grid, ranking, rule): hit rate + CI, regret quantiles, gap of the pick.

    ranking "verified": the best joint and the regrets by the referee's costs; "claimed": by the
    DP's own.  EXACT_RANDOM is the expectation of a uniform pick among the joints singh-all tried
    (those that move): hit 1/k where the best is among them, regret the mean over them."""
    out = []
    groups = sorted({(r["kappa"], int(r["grid"]), int(r["nv"])) for r in rows}, key=lambda g: (-g[0], g[1]))
    for kappa, grid, nv in groups:
        for ranking in RANKINGS:
            ckey, bkey = ("joint_costs", "best_joint") if ranking == "verified" else \
                ("joint_costs_claimed", "best_joint_claimed")
            sub = [r for r in rows if r["kappa"] == kappa and int(r["grid"]) == grid and r[bkey]]
            for rule in [*RULES, EXACT_RANDOM]:
                hits, regrets, gaps = 0.0, [], []
                for r in sub:
                    costs, best_j = r[ckey], r[bkey]
                    best = costs[best_j]
                    picks = list(costs) if rule == EXACT_RANDOM else [int(r[f"pick_{rule}"])]
                    ref = float(r["reference_cost"]) if r["reference_cost"] else None
                    hits += sum(j == best_j for j in picks) / len(picks)
                    reg = [math.inf if costs.get(j) is None else (costs[j] - best) / best for j in picks]
                    regrets.append(float(np.mean(reg)))
                    if ref:
                        g = [(costs[j] - ref) / ref for j in picks if costs.get(j) is not None]
                        if g:
                            gaps.append(float(np.mean(g)))
                n = len(sub)
                lo, hi = wilson(hits, n)
                reg = np.array(regrets)
                fin = reg[np.isfinite(reg)]
                out.append({"kappa": kappa, "grid": grid, "nv": nv, "ranking": ranking, "rule": rule,
                            "n": n, "hit_rate": hits / n if n else math.nan, "ci_lo": lo, "ci_hi": hi,
                            "regret_median": float(np.median(fin)) if len(fin) else math.nan,
                            "regret_p90": float(np.percentile(fin, 90)) if len(fin) else math.nan,
                            "regret_max": float(fin.max()) if len(fin) else math.nan,
                            "no_profile": int((~np.isfinite(reg)).sum()),
                            "gap_median": float(np.median(gaps)) if gaps else math.nan,
                            "regrets": fin.tolist()})
    return out


def write_criterion_report(csv_file: str | Path, report_dir: str | Path,
                           variants: dict[str, Path] | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = load_rows(csv_file)
    summary = summarise(rows)
    report_dir = Path(report_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    npaths = len({r["path"] for r in rows})
    study_file = Path(csv_file).parent / "study.json"
    study = json.loads(study_file.read_text()) if study_file.exists() else {}
    robot = study.get("robot", "delta")
    joints = len(json.loads(rows[0]["abs_diff_sums_deg"])) if rows else 0
    md = [f"# Joint selection study: {npaths} random paths, {robot} ({joints} joints)", "",
          "Hit = the rule's joint is the best reference joint (lowest verified cost of the modified "
          "Singh DP); regret = (cost of pick - cost of best joint) / cost of best joint; 95 % Wilson "
          "intervals.", "",
          "| kappa | grid | ranking | rule | n | hit rate | 95 % CI | median regret | p90 regret | "
          "max regret | median gap to optimum |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    head = [s for s in summary if s["kappa"] == max(x["kappa"] for x in summary)
            and s["ranking"] == "verified"]
    if head:
        g = min({s["grid"] for s in head}, key=lambda x: abs(x - 80))
        by = {s["rule"]: s for s in head if s["grid"] == g}
        c1, ls = by.get("criterion-1"), by.get("largest-sum")
        if c1 and ls:
            md[2:2] = [f"**Headline** ({robot}, {joints} candidate reference joints, grid {g}x"
                       f"{c1['nv']}, kappa = {c1['kappa']:g}, {c1['n']} paths): Criterion 1 picks the "
                       f"best joint on {c1['hit_rate']:.1%} ({c1['ci_lo']:.1%}–{c1['ci_hi']:.1%}) of "
                       f"the paths, the largest-sum rule on {ls['hit_rate']:.1%} ({ls['ci_lo']:.1%}–"
                       f"{ls['ci_hi']:.1%}); a uniform random pick would hit 1/{joints} = "
                       f"{1 / joints:.1%} where every joint is usable.", ""]
    for s in summary:
        md.append(f"| {s['kappa']:g} | {s['grid']}x{s['nv']} | {s['ranking']} | {s['rule']} | {s['n']} | "
                  f"{s['hit_rate']:.1%} | {s['ci_lo']:.1%}–{s['ci_hi']:.1%} | "
                  f"{s['regret_median']:.2%} | {s['regret_p90']:.2%} | {s['regret_max']:.2%} | "
                  f"{s['gap_median']:.2%} |")
    profiles = sum(len(r["joint_costs"]) for r in rows)
    repaired = sum(int(r["repaired"]) for r in rows)
    md += ["", f"DP profiles the referee had to repair (limits broken between nodes): {repaired} of "
           f"{profiles} ({repaired / max(profiles, 1):.1%}); segment time: "
           f"{study.get('segment_time', 'eq15')} form (`path`: 2 ds / (s'_k + s'_k+1), what the "
           "referee judges; `eq15`: the paper's joint form).  Ranking `verified`: by the referee's "
           "costs; `claimed`: by the DP's own.", ""]
    if variants:
        md += ["## Sensitivity (verified ranking, hit rates with 95 % Wilson intervals)", "",
               "| variant | paths | DP profiles repaired | " + " | ".join(SENSITIVITY_RULES) + " |",
               "|---|---|---|" + "---|" * len(SENSITIVITY_RULES)]
        for v in sensitivity_table(rows, variants):
            cells = [f"{v[r][0]:.1%} ({v[r][1]:.0%}–{v[r][2]:.0%})" if r in v else ""
                     for r in SENSITIVITY_RULES]
            md.append(f"| {v['variant']} | {v['n']} | {v['repaired']:.1%} | " + " | ".join(cells) + " |")
        md.append("")
    rate = mechanism_plot(rows, report_dir / "mechanism.png")
    if rate is not None:
        md += [f"The mechanism (base case): the joint with the largest share of levels under the "
               f"velocity-limit curve is the best reference joint on {rate:.1%} of the paths.", "",
               "![mechanism](mechanism.png)", ""]
    md += paper_beside_us(rows, summary)
    # compute saved by solving one joint instead of all
    tp = np.array([float(r["time_pick_s"]) for r in rows])
    ta = np.array([float(r["time_all_s"]) for r in rows])
    md += ["", f"Compute: solving only Criterion 1's joint takes a median {np.median(tp) * 1e3:.2f} ms "
           f"per (path, kappa, grid) against {np.median(ta) * 1e3:.2f} ms for every joint: "
           f"ratio {np.median(tp / ta):.2f} (saves {1 - np.median(tp / ta):.0%}).", ""]
    # plots: regret distributions and hit rate vs grid
    kappas = sorted({s["kappa"] for s in summary}, reverse=True)
    grids = sorted({s["grid"] for s in summary})
    fig, axes = plt.subplots(1, len(kappas), figsize=(6 * len(kappas), 4), squeeze=False)
    for ax, kappa in zip(axes[0], kappas, strict=True):
        g = 80 if 80 in grids else grids[-1]
        for s in summary:
            if s["kappa"] == kappa and s["grid"] == g and s["regrets"] and s["ranking"] == "verified":
                x = np.sort(np.maximum(s["regrets"], 1e-6)) * 100
                ax.step(x, np.arange(1, len(x) + 1) / len(x), where="post", label=s["rule"])
        ax.set_xscale("log")
        ax.set_xlabel("regret (%, log; 0 plotted at 1e-4 %)")
        ax.set_ylabel("fraction of paths")
        ax.set_title(f"regret CDF, kappa = {kappa:g}, grid {g}")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(report_dir / "regret_cdf.png", dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, len(kappas), figsize=(6 * len(kappas), 4), squeeze=False)
    for ax, kappa in zip(axes[0], kappas, strict=True):
        for rule in [*RULES, EXACT_RANDOM]:
            ss = [s for s in summary if s["kappa"] == kappa and s["rule"] == rule
                  and s["ranking"] == "verified"]
            ax.errorbar([s["grid"] for s in ss], [s["hit_rate"] * 100 for s in ss],
                        yerr=[[max(0.0, 100 * (s["hit_rate"] - s["ci_lo"])) for s in ss],
                              [max(0.0, 100 * (s["ci_hi"] - s["hit_rate"])) for s in ss]],
                        marker="o", capsize=3, label=rule)
        ax.set_xscale("log")
        ax.set_xlabel("Np (grid Np x Nv)")
        ax.set_ylabel("hit rate (%)")
        ax.set_ylim(0, 100)
        ax.set_title(f"hit rate vs grid, kappa = {kappa:g}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(report_dir / "hit_rate_vs_grid.png", dpi=110)
    plt.close(fig)
    md += ["![regret](regret_cdf.png)", "", "![hit rate](hit_rate_vs_grid.png)", ""]
    (report_dir / "criterion.md").write_text("\n".join(md) + "\n")
    (report_dir / "criterion_summary.json").write_text(json.dumps(
        [{k: v for k, v in s.items() if k != "regrets"} for s in summary], indent=1))
    return report_dir / "criterion.md"
