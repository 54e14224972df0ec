"""Limits between nodes: the SOCPs with `interior=k` against `interior=0`, verified cost and time.

    PYTHONPATH=$PWD python tests/speed/interior_table.py [--paths 20] [--solvers socp-clarabel,...]
    PYTHONPATH=$PWD python tests/speed/interior_table.py --lazy [--repeat 3]

`--lazy`: on the six fixtures alone, kappa in {1, 0.5}, the solve time of interior=0, of the lazy
interior=k (the default) and of the full interior=k (`lazy=False`), in one run, as ratios to
interior=0 (median over --repeat solves each), with the lazy loop's rounds and the relative cost
difference lazy vs full.

N = 400 on the six default fixtures, the two sharp paths of paths/robust_paths.py (turning point,
cusp) and the first `--paths` paths of the random DELTA corpus (seed 0; socp-casadi on the first 5
only: it is slow), kappa in {1, 0.5}.  Every answer goes through the referee; the verified cost is the cost
after its repair (the cost itself when no repair was needed).  Prints the markdown table of
docs/robustness.md ("Limits between nodes") and writes every row to --csv.  A measurement, not a
test: times are this machine's, one solve each, no warm-up beyond the first problem.
"""

from __future__ import annotations

import argparse
import csv
import sys

import numpy as np

from bench.judge.referee import judge
from bench.sweep.runner import make_problem
from paths.random_paths import random_path
from paths.robust_paths import cusp_path, turning_point_path
from robots import get_robot
from solvers import get_solver
from solvers.problem import Problem
from solvers.socp.interior import INTERIOR_DEFAULT

FIXTURES = ("line", "arch", "spring", "adept", "ur5-reach", "panda-reach")


def problems(n_paths: int):
    for fx in FIXTURES:
        for kappa in (1.0, 0.5):
            yield "fixtures", fx, make_problem(fx, kappa)
    delta = get_robot("delta")
    for build in (turning_point_path, cusp_path):  # sharp: a q'' peak far narrower than a segment
        for kappa in (1.0, 0.5):
            path = build()
            yield "sharp", path.name, Problem.make(delta, path, kappa=kappa)
    for i in range(n_paths):
        path = random_path(0, i, delta)
        for kappa in (1.0, 0.5):
            yield "random", path.name, Problem.make(delta, path, kappa=kappa)


def measure(solvers, n_paths, ks, grid=400):
    rows = []
    get_solver(solvers[0]).solve(make_problem("line", 1.0), grid=grid)  # imports, JIT
    for group, name, pr in problems(n_paths):
        for sv in solvers:
            if group == "random" and sv == "socp-casadi" and int(name[-4:]) >= 5:
                continue
            for k in ks:
                sol = get_solver(sv).solve(pr, warmup=False, grid=grid, interior=k)
                v = judge(pr, sol.s, sol.sd) if sol.has_profile else None
                rows.append(dict(group=group, case=name, kappa=pr.kappa, solver=sv, interior=k,
                                 status=sol.status, repair=v.repair_scale if v else 0.0,
                                 verified=v.verified_cost if v else float("inf"),
                                 worst=max(v.max_torque_ratio, v.max_velocity_ratio) if v else 0,
                                 time=sol.compute_s))
                print(rows[-1], file=sys.stderr, flush=True)
    return rows


def table(rows, ks):
    k0, k1 = ks
    out = [f"| solver | set | κ | problems | repaired k=0 / k={k1} | verified cost k={k1} vs 0: "
           f"mean, min, max | worst repair k=0 | time k=0 | time k={k1} |",
           "|---|---|---|---|---|---|---|---|---|"]
    keys = sorted({(r["solver"], r["group"], r["kappa"]) for r in rows},
                  key=lambda t: (t[0], t[1], -t[2]))
    for sv, grp, kap in keys:
        sel = [r for r in rows if (r["solver"], r["group"], r["kappa"]) == (sv, grp, kap)]
        a = {r["case"]: r for r in sel if r["interior"] == k0}
        b = {r["case"]: r for r in sel if r["interior"] == k1}
        cases = sorted(set(a) & set(b))
        rel = np.array([b[c]["verified"] / a[c]["verified"] - 1 for c in cases]) * 100
        fmt = "{:+.4f} %" if np.abs(rel).max() < 10 else "{:+.1f} %"
        rep = [sum(d[c]["repair"] < 1 for c in cases) for d in (a, b)]
        worst = min(a[c]["repair"] for c in cases)
        ta = np.median([a[c]["time"] for c in cases])
        tb = np.median([b[c]["time"] for c in cases])
        out.append(f"| {sv} | {grp} | {kap:g} | {len(cases)} | {rep[0]} / {rep[1]} | "
                   f"{', '.join(fmt.format(x) for x in (rel.mean(), rel.min(), rel.max()))} | "
                   f"{1 - worst:.2%} | {ta:.2f} s | {tb:.2f} s ({tb / ta:.1f}x) |")
    return "\n".join(out)


def lazy_rows(solvers, k, repeat, grid=400):
    """Per solver, fixture and kappa: times of interior=0, lazy k, full k (medians), rounds."""
    out = []
    get_solver(solvers[0]).solve(make_problem("line", 1.0), grid=grid)  # imports, JIT
    for sv in solvers:
        for fx in FIXTURES:
            for kappa in (1.0, 0.5):
                pr, row = make_problem(fx, kappa), dict(solver=sv, case=fx, kappa=kappa)
                for tag, kw in (("k0", dict(interior=0)), ("lazy", dict(interior=k, lazy=True)),
                                ("full", dict(interior=k, lazy=False))):
                    sol = get_solver(sv).solve(pr, warmup=False, grid=grid, repeat=repeat, **kw)
                    row[tag] = sol.compute_s
                    row[tag + "_cost"] = sol.claimed_cost
                    row[tag + "_status"] = sol.status
                    if tag == "lazy":
                        row["rounds"] = sol.info.get("interior_rounds")
                        row["rows_added"] = sol.info.get("interior_rows_added")
                        v = judge(pr, sol.s, sol.sd)
                        row["repair"] = v.repair_scale
                out.append(row)
                print(row, file=sys.stderr, flush=True)
    return out


def lazy_table(rows, k):
    out = [f"| solver | fixture | κ | time k=0 | lazy k={k} | full k={k} | lazy / k=0 | "
           f"full / k=0 | rounds | rows added | cost lazy vs full |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['solver']} | {r['case']} | {r['kappa']:g} | {r['k0']:.2f} s | "
                   f"{r['lazy']:.2f} s | {r['full']:.2f} s | {r['lazy'] / r['k0']:.2f}x | "
                   f"{r['full'] / r['k0']:.2f}x | {r['rounds']} | {r['rows_added']} | "
                   f"{r['lazy_cost'] / r['full_cost'] - 1:+.1e} |")
    for sv in dict.fromkeys(r["solver"] for r in rows):
        sel = [r for r in rows if r["solver"] == sv]
        lz = np.median([r["lazy"] / r["k0"] for r in sel])
        fu = np.median([r["full"] / r["k0"] for r in sel])
        out.append(f"| {sv} | median | | | | | {lz:.2f}x | {fu:.2f}x | | | |")
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--paths", type=int, default=20)
    ap.add_argument("--solvers", default="socp-clarabel,socp-cvxpy,socp-casadi")
    ap.add_argument("--interior", type=int, default=INTERIOR_DEFAULT)
    ap.add_argument("--csv", default="interior_table.csv")
    ap.add_argument("--lazy", action="store_true", help="lazy vs full vs k=0 on the fixtures")
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    if args.lazy:
        print(lazy_table(lazy_rows(args.solvers.split(","), args.interior, args.repeat),
                         args.interior))
        return
    ks = (0, args.interior)
    rows = measure(args.solvers.split(","), args.paths, ks)
    with open(args.csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(table(rows, ks))


if __name__ == "__main__":
    main()
