"""Side-by-side speed of the solvers in one run (pytest-benchmark): `make bench-speed`.

Not part of `make test`: timings are measured and compared as ratios, never asserted in a unit test.
The target: singh-modified and shin at 80 x 80 on `arch` within 2x of the toppra adapter at N = 80;
the path dynamics at N = 400 in a few milliseconds.  Written reports (docs/benchmarks.md quotes
them): reports/speed_dp.md, the DPs' medians as ratios to toppra's in this run, with their sweep
counts; reports/speed_idp.md, idp against copp-socp, socp-clarabel, socp-cvxpy and shin, gap and
time; reports/speed_idp_k1.md, idp's gap to the best known optimum at kappa = 1 and its time
against copp-socp's at N = 400, on every fixture and a random corpus.
"""

import pytest

from paths import get_fixture
from robots import Delta
from solvers import get_solver
from solvers.problem import Problem

CASES = [("singh-modified", {"grid": 80, "nv": 80}), ("shin", {"grid": 80, "nv": 80}),
         ("idp", {"grid": 400, "nv": 12}), ("idp", {"grid": 800, "nv": 12}),
         ("singh-all", {"grid": 80, "nv": 80}), ("toppra", {"grid": 80}),
         ("copp-ra", {"grid": 80}), ("socp-cvxpy", {"grid": 80}), ("socp-casadi", {"grid": 80}),
         ("copp-socp", {"grid": 80}), ("socp-clarabel", {"grid": 80}), ("toppra", {"grid": 400}),
         ("copp-ra", {"grid": 400}), ("socp-cvxpy", {"grid": 400}), ("socp-clarabel", {"grid": 400}),
         ("copp-socp", {"grid": 400}), ("socp-clarabel", {"grid": 1600}),
         ("socp-cvxpy", {"grid": 1600}), ("copp-socp", {"grid": 1600})]


# the SOCPs again on the mixed cost, where the energy cones make the problem larger
MIXED = [(n, {"grid": g}) for g in (400, 1600) for n in ("socp-clarabel", "socp-cvxpy", "copp-socp")]


@pytest.fixture(scope="module")
def problem():
    return Problem.make(Delta(), get_fixture("arch"))


@pytest.mark.parametrize("name, params", CASES, ids=[f"{n}-{p['grid']}" for n, p in CASES])
def test_solve_speed(benchmark, problem, name, params):
    _bench(benchmark, problem, name, params, f"solve arch, grid {params['grid']}")


@pytest.mark.parametrize("name, params", MIXED, ids=[f"{n}-{p['grid']}" for n, p in MIXED])
def test_mixed_cost_speed(benchmark, name, params):
    problem = Problem.make(Delta(), get_fixture("arch"), kappa=0.5)
    _bench(benchmark, problem, name, params, f"solve arch kappa=0.5, grid {params['grid']}")


MEDIANS, COUNTS = {}, {}  # per (group, solver, grid): this run's median (s) and sweep counts


def _bench(benchmark, problem, name, params, group):
    solver = get_solver(name)
    dyn = problem.node_dynamics(solver.grid_nodes(problem, **{**solver.params, **params}))
    full = solver.check_params(params)
    solver._solve(problem, dyn, **full)  # warm-up (JIT, imports)
    benchmark.group = group
    sol = benchmark(solver._solve, problem, dyn, **full)
    assert sol.status == "optimal"
    stats = getattr(getattr(benchmark, "stats", None), "stats", None)  # None when disabled
    if stats is not None:
        MEDIANS[(group, name, params["grid"])] = stats.median
        COUNTS[(group, name, params["grid"])] = {k: sol.info[k] for k in
                                                 ("transitions", "interior_exact", "interior_sure")
                                                 if k in sol.info}


def test_dp_ratios_to_toppra():
    """Writes reports/speed_dp.md: the DPs at 80 x 80 as ratios to toppra at N = 80, medians of
    the benchmarks above (this run), and what each sweep visited."""
    from bench.sweep.runner import ROOT

    group = "solve arch, grid 80"
    if (group, "toppra", 80) not in MEDIANS:
        pytest.skip("run with --benchmark-enable (make bench-speed)")
    base = MEDIANS[(group, "toppra", 80)]
    lines = ["| solver (arch, 80 x 80) | median (ms) | / toppra N = 80 | transitions | interior "
             "checks settled by the interval | point-by-point |", "|---|---|---|---|---|---|",
             f"| toppra N = 80 | {base * 1e3:.2f} | 1.00 | | | |"]
    for name in ("singh-modified", "shin", "singh-all"):
        t, c = MEDIANS[(group, name, 80)], COUNTS[(group, name, 80)]
        lines.append(f"| {name} | {t * 1e3:.2f} | {t / base:.2f} | {c.get('transitions', '')} | "
                     f"{c.get('interior_sure', '')} | {c.get('interior_exact', '')} |")
    out = ROOT / "reports" / "speed_dp.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("Medians of one pytest-benchmark run (`make bench-speed`), solve only.\n\n"
                   + "\n".join(lines) + "\n")


@pytest.mark.parametrize("n", [80, 400, 2000])
def test_path_dynamics_speed(benchmark, problem, n):
    import numpy as np

    s = np.linspace(0, 1, n + 1)
    benchmark.group = "path dynamics"
    benchmark(problem.dynamics, s)


# Issue 13: idp against the convex solvers and shin at matched accuracy, on every DELTA fixture at
# kappa 1 and 0.5.  The cases run in one process, one after the other; each time is the median of
# REPEAT solves (Solver.solve), and every answer is judged by the referee against the run's
# reference (socp-clarabel at N = 1600, as `make bench` computes it).
MATCHED = [("idp", {"grid": 400}), ("idp", {"grid": 800}), ("copp-socp", {"grid": 400}),
           ("socp-clarabel", {"grid": 400}), ("socp-cvxpy", {"grid": 400}),
           ("shin", {"grid": 160, "nv": 320})]
REPEAT = 5


def test_idp_at_matched_accuracy():
    """Writes reports/speed_idp.md: per problem, each solver's verified gap and median time, and
    idp's time as a ratio to copp-socp's and socp-cvxpy's at N = 400."""
    import numpy as np

    from bench.judge.optimum import get_reference
    from bench.judge.row import solve_and_judge
    from bench.sweep.runner import ROOT, make_problem

    cache = ROOT / "results" / ".cache" / "reference"
    lines = ["| fixture | kappa | " + " | ".join(f"{n} {_grid(p)}" for n, p in MATCHED)
             + " | idp-400 / copp-socp | idp-800 / copp-socp | idp-400 / socp-cvxpy |",
             "|" + "---|" * (len(MATCHED) + 5)]
    for fx in ("line", "arch", "spring", "adept"):
        for kappa in (1.0, 0.5):
            pr = make_problem(fx, kappa)
            ref = get_reference(pr, fx, 1600, 3200, cache_dir=cache)["cost"]
            cells, t = [], {}
            for name, params in MATCHED:
                row, _ = solve_and_judge(pr, name, fx, repeat=REPEAT, **params)
                assert row["repair_scale"] == 1.0 or name != "idp", row
                t[(name, params["grid"])] = row["compute_s"]
                cells.append(f"{(row['cost'] / ref - 1) * 100:+.3f} % / {row['compute_s'] * 1e3:.1f} ms")
            r = [t[("idp", 400)] / t[("copp-socp", 400)], t[("idp", 800)] / t[("copp-socp", 400)],
                 t[("idp", 400)] / t[("socp-cvxpy", 400)]]
            lines.append(f"| {fx} | {kappa:g} | " + " | ".join(cells) + " | "
                         + " | ".join(f"{x:.2f}" for x in r) + " |")
    out = ROOT / "reports" / "speed_idp.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("Verified gap to the reference / median compute time (ms) per solve, "
                   f"{REPEAT} solves each, one process (`make bench-speed`).\n\n"
                   + "\n".join(lines) + "\n")
    assert np.isfinite(list(t.values())).all()


def _grid(p):
    return f"{p['grid']}x{p['nv']}" if "nv" in p else f"N={p['grid']}"


# idp at kappa = 1 against the best known optimum: the lowest verified cost of socp-clarabel at
# N = 1600 and toppra / copp-ra at N = 4000 (a TOPP-RA at N = 4000 is sometimes below the SOCP).
K1_CORPUS = (("delta", 8), ("ur5", 3))  # random paths 0..n-1 of seed 0 per robot
K1_SOLVERS = [("idp", {}), ("idp", {"refine": 0}), ("copp-socp", {"grid": 400})]


def _k1_problems():
    from bench.sweep.runner import make_problem
    from paths.random_paths import corpus_path
    from robots import get_robot

    for fx in ("line", "arch", "spring", "adept", "ur5-reach", "panda-reach"):
        yield fx, make_problem(fx, 1.0)
    for rob, n in K1_CORPUS:
        r = get_robot(rob)
        for i in range(n):
            path = corpus_path(0, i, r)
            yield path.name, Problem.make(r, path)


def test_idp_gap_to_the_best_known_optimum_at_kappa_1():
    """Writes reports/speed_idp_k1.md: per problem the best known optimum, and idp's (with and
    without its refinement) and copp-socp's verified gap to it and median compute time."""
    from bench.judge.row import solve_and_judge
    from bench.sweep.runner import ROOT

    head = " | ".join(f"{n} {'refine=0' if p.get('refine') == 0 else _grid(p) if 'grid' in p else ''}"
                      for n, p in K1_SOLVERS)
    lines = [f"| problem | best known (from) | {head} | idp / copp-socp time | idp segments |",
             "|" + "---|" * (len(K1_SOLVERS) + 4)]
    worst = 0.0
    for name, pr in _k1_problems():
        refs = {}
        for sv, g in (("socp-clarabel", 1600), ("toppra", 4000), ("copp-ra", 4000)):
            row, _ = solve_and_judge(pr, sv, name, grid=g)
            if row["status"] == "optimal" and row["repair_scale"] == 1.0:
                refs[f"{sv} {g}"] = row["cost"]
        src = min(refs, key=refs.get)
        best = refs[src]
        cells, t = [], {}
        for sv, params in K1_SOLVERS:
            row, sol = solve_and_judge(pr, sv, name, repeat=REPEAT, **params)
            gap = (row["cost"] / best - 1) * 100
            rep = "" if row["repair_scale"] == 1.0 else f" (repaired x{row['repair_scale']:.4f})"
            cells.append(f"{gap:+.4f} % / {row['compute_s'] * 1e3:.0f} ms{rep}")
            t[(sv, params.get("refine"))] = row["compute_s"]
            if sv == "idp" and "refine" not in params:
                worst, segs = max(worst, gap), sol.info.get("final_segments")
        lines.append(f"| {name} | {best:.6f} ({src}) | " + " | ".join(cells)
                     + f" | {t[('idp', None)] / t[('copp-socp', None)]:.2f} | {segs} |")
    out = ROOT / "reports" / "speed_idp_k1.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("kappa = 1: verified gap to the best known optimum / median compute time, "
                   f"{REPEAT} solves each, one process (`make bench-speed`).  Worst idp gap "
                   f"{worst:+.4f} %.\n\n" + "\n".join(lines) + "\n")
