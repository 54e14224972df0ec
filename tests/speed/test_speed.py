"""Side-by-side speed of the solvers in one run (pytest-benchmark): `make bench-speed`.

Not part of `make test`: timings are measured and compared as ratios, never asserted in a unit test.
The issue's target: singh-modified and shin at 80 x 80 on `arch` within 2x of the toppra adapter at
N = 80 (and <= 10 ms); the path dynamics at N = 400 in a few milliseconds.  The last test writes
reports/speed_idp.md: idp against copp-socp, socp-clarabel, socp-cvxpy and shin, gap and time.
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


def _bench(benchmark, problem, name, params, group):
    solver = get_solver(name)
    dyn = problem.node_dynamics(solver.grid_nodes(problem, **{**solver.params, **params}))
    full = solver.check_params(params)
    solver._solve(problem, dyn, **full)  # warm-up (JIT, imports)
    benchmark.group = group
    sol = benchmark(solver._solve, problem, dyn, **full)
    assert sol.status == "optimal"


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
            ref = get_reference(pr, fx, 1600, 3200, cache)["cost"]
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
