"""ra-certified's speed against the node-only phase-plane peers and the solvers whose limits hold
between nodes, at N = 400 (`make bench-speed`; timings are ratios within one run, never asserted).

Writes reports/speed_ra.md: per problem (the DELTA's four fixtures, ur5-reach, panda-reach and ten
copp-spline instances) each solver's median solve time (Solver.solve: the path dynamics on the
grid are set-up, counted out for every solver alike) and ra-certified's as a ratio to each; its
time with and without the path dynamics at its points inside the segments, which copp-ra does not
need (`interior_dynamics_s`); the greedy pass alone (`exact=false`, timed the same way, the
interior dynamics left out too); and its verified cost against socp-clarabel's (interior = 8), with
the greedy pass's cost beside it.
"""

import numpy as np
import pytest

from paths import get_fixture
from paths.copp_spline import fixture_name
from robots import Delta
from solvers import get_solver
from solvers.problem import Problem

PEERS = ("copp-ra", "toppra", "socp-clarabel", "idp")
REPEAT = 5
GRID = 400


def _problems():
    from bench.sweep.runner import make_problem

    names = ["line", "arch", "spring", "adept", "ur5-reach", "panda-reach"]
    names += [fixture_name(0, i) for i in range(10)]
    for name in names:
        yield name, make_problem(name, 1.0)


@pytest.fixture(scope="module")
def arch():
    return Problem.make(Delta(), get_fixture("arch"))


@pytest.mark.parametrize("certify", [True, False])
def test_ra_certified_speed(benchmark, arch, certify):
    solver = get_solver("ra-certified")
    dyn = arch.grid_dynamics(GRID)
    params = solver.check_params({"grid": GRID, "certify": certify})
    solver._solve(arch, dyn, **params)  # warm-up (numba's cache load)
    benchmark.group = f"solve arch, grid {GRID}"
    sol = benchmark(solver._solve, arch, dyn, **params)
    assert sol.status == "optimal"


def test_ra_certified_against_its_peers():
    from bench.judge.row import solve_and_judge
    from bench.sweep.runner import ROOT

    head = " | ".join(f"{p} (ms)" for p in PEERS)
    lines = [f"| problem | ra-certified (ms) | without interior dynamics (ms) | {head} | "
             + " | ".join(f"/ {p}" for p in PEERS) + " | / copp-ra without | greedy alone / copp-ra "
             "| cost vs socp-clarabel | greedy's | ra repair | copp-ra repair |",
             "|" + "---|" * (2 * len(PEERS) + 9)]
    ratios = []
    for name, pr in _problems():
        row, sol = solve_and_judge(pr, "ra-certified", name, repeat=REPEAT, grid=GRID)
        assert row["status"] == "optimal", row
        t = row["compute_s"]
        bare = t - sol.info["interior_dynamics_s"]
        peers = {p: solve_and_judge(pr, p, name, repeat=REPEAT, grid=GRID)[0] for p in PEERS}
        pt = {p: peers[p]["compute_s"] for p in PEERS}
        ratios.append(bare / pt["copp-ra"])
        socp = peers["socp-clarabel"]["cost"]
        cost = f"{(row['cost'] / socp - 1) * 100:+.4f} %" if socp else "n/a"
        greedy = f"{(sol.info['greedy_cost'] / socp - 1) * 100:+.4f} %" if socp else "n/a"
        g_row, g_sol = solve_and_judge(pr, "ra-certified", name, repeat=REPEAT, grid=GRID,
                                       exact=False)
        alone = g_row["compute_s"] - g_sol.info["interior_dynamics_s"]
        lines.append(f"| {name} | {t * 1e3:.2f} | {bare * 1e3:.2f} | "
                     + " | ".join(f"{pt[p] * 1e3:.2f}" for p in PEERS) + " | "
                     + " | ".join(f"{t / pt[p]:.2f}" for p in PEERS)
                     + f" | {bare / pt['copp-ra']:.2f} | {alone / pt['copp-ra']:.2f} | {cost} | {greedy} | "
                     f"{row['repair_scale']:.4g} | "
                     f"{peers['copp-ra']['repair_scale']} |")
    out = ROOT / "reports" / "speed_ra.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text(f"ra-certified at N = {GRID} against its peers: median compute time of {REPEAT} "
                   "solves each, one process (`make bench-speed`).\n\n" + "\n".join(lines) + "\n")
    assert np.isfinite(ratios).all()
