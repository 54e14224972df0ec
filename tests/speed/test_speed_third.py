"""socp3-clarabel against copp-topp3-socp on copp-spline3 at the suite's grid (1001 stations), in
one run (pytest-benchmark): `pytest tests/speed/test_speed_third.py --benchmark-enable`.

Not part of `make test`.  Each case is one solve (a solve takes seconds), timed in this process
after a warm-up on a small grid; the ratio is read within this run, beside each solver's pass
count and its claimed and verified Tf.  Both solvers solve in one thread, so the CPU time of this
process is timed too: on a shared machine the wall time of one solve moves by 2x with the load,
its CPU time much less.  Writes reports/speed_third.md (docs/third_order.md quotes it).
"""

import time

import pytest

from bench.judge.referee import judge
from bench.sweep.runner import make_problem
from solvers import get_solver

GRID = 1000
INSTANCES = ["copp-spline3:0:0", "copp-spline3:0:1", "copp-spline3:0:2"]
SOLVERS = ["socp3-clarabel", "copp-topp3-socp"]
RESULTS = {}


@pytest.mark.parametrize("fixture", INSTANCES)
@pytest.mark.parametrize("name", SOLVERS)
def test_third_order_speed(benchmark, fixture, name):
    problem = make_problem(fixture, 1.0)
    solver = get_solver(name)
    full = solver.check_params({"grid": GRID})
    dyn = problem.node_dynamics(solver.grid_nodes(problem, **full))
    small = solver.check_params({"grid": 20})
    solver._solve(problem, problem.node_dynamics(solver.grid_nodes(problem, **small)), **small)
    benchmark.group = f"third order {fixture}, grid {GRID}"
    cpu = []

    def timed():
        t = time.process_time()
        out = solver._solve(problem, dyn, **full)
        cpu.append(time.process_time() - t)
        return out

    sol = benchmark.pedantic(timed, rounds=1, iterations=1)
    assert sol.status == "optimal", sol.message
    v = judge(problem, sol.s, sol.sd, sdd=sol.sdd)
    stats = getattr(getattr(benchmark, "stats", None), "stats", None)
    if stats is not None:
        RESULTS[(fixture, name)] = {"s": stats.median, "cpu": cpu[-1],
                                    "passes": sol.info.get("passes"),
                                    "claimed": sol.claimed_cost, "verified": v.verified_cost,
                                    "certified": v.feasible and v.repair_scale == 1.0}


def test_write_ratio():
    import os
    import subprocess

    from bench.sweep.runner import ROOT

    if len(RESULTS) < len(INSTANCES) * len(SOLVERS):
        pytest.skip("run with --benchmark-enable")
    load = os.getloadavg()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, cwd=ROOT).stdout.strip()
    lines = ["| instance | solver | wall (s) | CPU (s) | passes | claimed Tf | verified Tf | "
             "certified | wall / copp-topp3-socp | CPU / copp-topp3-socp |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for fx in INSTANCES:
        base = RESULTS[(fx, "copp-topp3-socp")]
        for name in SOLVERS:
            r = RESULTS[(fx, name)]
            lines.append(f"| {fx} | {name} | {r['s']:.2f} | {r['cpu']:.2f} | {r['passes']} | "
                         f"{r['claimed']:.4f} | {r['verified']:.4f} | "
                         f"{'yes' if r['certified'] else 'no'} | {r['s'] / base['s']:.2f} | "
                         f"{r['cpu'] / base['cpu']:.2f} |")
    out = ROOT / "reports" / "speed_third.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text(f"One pytest-benchmark run, grid {GRID}, commit {commit}, load average "
                   f"{load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} at the end.\n\n"
                   + "\n".join(lines) + "\n")
