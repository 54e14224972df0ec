"""idp's two guides at kappa = 1, side by side in one run (a benchmark: timings are ratios within
the run, never asserted).  Writes reports/speed_idp_guide.md: per problem each variant's verified
gap and median compute time as a ratio to the default (`guide = band`).  The variants: band and ra
at 400 x 12, band at grid 800 (the other way to buy a smaller gap), and ra-certified alone at
N = 400 (what the guide costs).  The problems: the four DELTA fixtures (gap to the shipped
reference) and DELTA paths 0-3 of corpus seed 1, held out from idp's own tuning (gap to the lower
of socp-clarabel at N = 1600 and ra-certified at N = 4000).  The solves are interleaved, so a
change in the machine's load reaches every variant alike.  docs/solvers.md quotes the table; the
guide is worth making the default only where it is faster at the same gap.
"""

import numpy as np

from bench.judge.row import solve_and_judge
from bench.sweep.runner import ROOT, make_problem
from paths.random_paths import corpus_path
from robots import Delta
from solvers import get_solver
from solvers.problem import Problem
from tests.test_idp_guide import shipped_cost

VARIANTS = [("band", "idp", {"grid": 400, "guide": "band"}),
            ("ra", "idp", {"grid": 400, "guide": "ra"}),
            ("band, grid 800", "idp", {"grid": 800, "guide": "band"}),
            ("ra-certified N=400", "ra-certified", {"grid": 400})]
ROUNDS = 7


def _problems():
    for fx in ("line", "arch", "spring", "adept"):
        yield fx, make_problem(fx, 1.0), shipped_cost(fx, 1.0), "shipped reference"
    for i in range(4):
        path = corpus_path(1, i, Delta())
        pr = Problem.make(Delta(), path)
        best = {}
        for name, grid in (("socp-clarabel", 1600), ("ra-certified", 4000)):
            row, _ = solve_and_judge(pr, name, path.name, grid=grid, warmup=False)
            if row["status"] == "optimal" and row["repair_scale"] == 1.0:
                best[f"{name} {grid}"] = row["cost"]
        src = min(best, key=best.get)
        yield path.name, pr, best[src], src


def test_idp_guides_at_kappa_1():
    lines = ["| problem | best known (from) | " + " | ".join(v[0] for v in VARIANTS) + " |",
             "|" + "---|" * (len(VARIANTS) + 2)]
    for name, pr, best, src in _problems():
        gaps, times = {}, {v[0]: [] for v in VARIANTS}
        for label, solver, params in VARIANTS:  # judged once (and warmed up)
            row, _ = solve_and_judge(pr, solver, name, **params)
            assert row["status"] == "optimal" and row["repair_scale"] == 1.0, (name, label, row)
            gaps[label] = (row["cost"] / best - 1) * 100
        for _ in range(ROUNDS):
            for label, solver, params in VARIANTS:
                times[label].append(get_solver(solver).solve(pr, warmup=False, **params).compute_s)
        t = {k: float(np.median(v)) for k, v in times.items()}
        cells = [f"{gaps[k]:+.4f} % / {t[k] / t['band']:.2f}x" for k in t]
        lines.append(f"| {name} | {best:.6f} ({src}) | " + " | ".join(cells) + " |")
    out = ROOT / "reports" / "speed_idp_guide.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("kappa = 1, idp at 400 x 12 unless said: verified gap to the best known optimum / "
                   f"median compute time of {ROUNDS} interleaved solves as a ratio to guide = band "
                   "(`pytest tests/speed/test_speed_idp_guide.py`).\n\n" + "\n".join(lines) + "\n")
