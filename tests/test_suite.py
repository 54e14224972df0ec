"""copp's random-spline suite (issue 10): the generator exactly as specified, its path against
copp's own, the published travel times reproduced, and the 7-joint criterion."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.judge.row import solve_and_judge
from bench.store.schema import read_rows
from bench.sweep.config import load_config
from bench.sweep.runner import run_sweep
from paths import copp_spline
from paths.csv_path import SplinePath
from robots import Kinematic
from solvers.dp.singh import abs_diff_sums, criterion_pick
from solvers.problem import Problem

ROOT = Path(__file__).resolve().parent.parent


def test_instance_i_of_seed_s_is_built_exactly_as_specified():
    path, lim = copp_spline.instance(3, 17)
    rng = np.random.default_rng([3, 17])  # the specification, step by step
    W = rng.uniform(-0.5, 0.5, (50, 7))
    want = {"vmax": rng.uniform(0.9, 1.1, 7), "vmin": -rng.uniform(0.9, 1.1, 7),
            "amax": 5 * rng.uniform(0.9, 1.1, 7), "amin": -5 * rng.uniform(0.9, 1.1, 7)}
    assert np.array_equal(path.points, W)
    for k, v in want.items():
        assert np.array_equal(lim[k], v), k
    u = np.linspace(0, 1, 50)
    np.testing.assert_allclose(path(u), W, atol=1e-12)  # interpolating at uniform s
    _, dq, ddq = path.evaluate(np.array([0.0, 1.0]))
    assert np.abs(dq).max() < 1e-9 and np.abs(ddq).max() < 1e-6  # at rest at both ends


def test_an_instance_is_the_same_in_another_process():
    code = ("import hashlib, numpy as np; from paths import copp_spline; "
            "p, l = copp_spline.instance(0, 5); s = np.linspace(0, 1, 1001); "
            "print(hashlib.sha256(np.concatenate([*p.evaluate(s), *[l[k][None] for k in "
            "sorted(l)]]).tobytes()).hexdigest())")
    a = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    import hashlib

    p, lim = copp_spline.instance(0, 5)
    s = np.linspace(0, 1, 1001)
    here = hashlib.sha256(np.concatenate([*p.evaluate(s), *[lim[k][None] for k in sorted(lim)]])
                          .tobytes()).hexdigest()
    assert a.stdout.strip() == here, a.stderr


def test_the_path_is_copps_own_spline_to_1e_10():
    import copp_py as copp

    path, _ = copp_spline.instance(0, 0)
    s = np.linspace(0, 1, copp_spline.STATIONS)
    theirs = copp.Path.from_waypoints(path.points).evaluate_up_to_2nd(s)
    for mine, ref in zip(path.evaluate(s), (theirs.q, theirs.dq, theirs.ddq), strict=True):
        ref = np.asarray(ref)
        assert np.abs(mine - ref).max() <= 1e-10 * max(1.0, np.abs(ref).max())


@pytest.fixture(scope="module")
def suite_run(tmp_path_factory):
    cfg = load_config(ROOT / "bench" / "configs" / "copp_spline.toml",
                      {"solvers": ["copp-ra", "toppra"], "instances": 100, "seed": 0, "jobs": 2})
    return run_sweep(cfg, tmp_path_factory.mktemp("suite") / "run", quiet=True, save_profiles=False)


def test_copps_published_travel_time_is_reproduced(suite_run):
    """copp-ra's mean Tf over 100 instances within 0.5 s of the published 40.90 s (their generator
    is another draw of the same distribution), and toppra on every instance within 1e-4."""
    rows = read_rows(suite_run / "results.csv")
    assert len(rows) == 200 and {r["suite"] for r in rows} == {"copp-spline"}
    by = {(r["solver"], int(r["instance"])): r for r in rows}
    assert {int(r["seed"]) for r in rows} == {0} and {i for _, i in by} == set(range(100))
    ra = np.array([float(by["copp-ra", i]["claimed_cost"]) for i in range(100)])
    tp = np.array([float(by["toppra", i]["claimed_cost"]) for i in range(100)])
    assert all(by[k]["status"] == "optimal" for k in by)
    assert abs(ra.mean() - 40.90) < 0.5
    assert np.max(np.abs(tp - ra) / ra) < 1e-4
    # a bound no solver's formula enters: joint i cannot cover its travel faster than its speed
    # caps allow (up at vmax_i, down at |vmin_i|), so Tf >= max_i of that time, per instance
    s = np.linspace(0, 1, 20001)
    for i in range(100):
        path, lim = copp_spline.instance(0, i)
        dq = path.evaluate(s)[1]
        pace = np.where(dq > 0, dq / lim["vmax"], dq / lim["vmin"])  # s-derivative of the time
        bound = float(np.max(np.trapezoid(pace, s, axis=0)))
        for solver in ("copp-ra", "toppra"):  # the verified Tf: of the profile within limits
            r = by[solver, i]
            assert float(r["cost"]) >= bound / (1 + 1e-3), (solver, i, r["cost"], bound)


def test_the_suite_report_shows_both_and_the_published_rows(suite_run, tmp_path):
    from bench.report.sweep_report import write_report

    md = write_report(suite_run, tmp_path / "rep").read_text()
    rows = read_rows(suite_run / "results.csv")
    for solver in ("copp-ra", "toppra"):  # the measured row: counts, and Tf's mean and std
        mine = [r for r in rows if r["solver"] == solver]
        tf = np.array([float(r["travel_time"]) for r in mine])
        solved = sum(r["status"] == "optimal" and r["feasible"] == "True" for r in mine)
        line = next(x for x in md.splitlines() if x.startswith(f"| {solver} | 1000 |"))
        assert f"| {solved}/100 ({solved / 100:.0%}) |" in line, line
        assert f"| {tf.mean():.4f} ± {tf.std(ddof=1):.4f} |" in line, (line, tf.mean())
    assert (tmp_path / "rep" / "suite_gaps.png").exists() and (tmp_path / "rep" / "suite_times.png").exists()
    page = (tmp_path / "rep" / "report.html").read_text()
    assert page.count('<div id="fig') == 2  # the two box plots
    assert ">copp-ra<" in page and ">TOPP2-RA<" in page


def test_the_criterion_picks_among_seven_joints():
    """With 7 joints singh-all tries every joint that moves; its Criterion 1 pick is eq. 18's on
    the 7 sums, and its best joint the one with the lowest claimed cost (the study ranks both)."""
    rng = np.random.default_rng(11)
    pts = np.cumsum(rng.uniform(0.05, 0.4, (5, 7)) * rng.choice([-1, 1], 7), axis=0)
    path = SplinePath("seven", pts, space="joint")
    pr = Problem.make(Kinematic(7), path, vmax=1.0, amax=5.0)
    row, sol = solve_and_judge(pr, "singh-all", "seven", grid=40, nv=40, warmup=False)
    sums = abs_diff_sums(pr.grid_dynamics(40).q)
    assert len(row["abs_diff_sums_deg"]) == 7
    assert row["criterion_joint"] == criterion_pick(sums) + 1
    verified = {j: c for j, c in row["joint_costs_verified"].items() if c is not None}
    assert len(row["joint_costs_verified"]) == 7 and len(verified) >= 2
    claimed = {j: c for j, c in row["joint_costs"].items() if np.isfinite(c)}
    assert row["best_joint"] == min(claimed, key=claimed.get)  # by the DP's own claimed cost
    # what results.csv stores: a JSON object with one entry per joint
    assert set(json.loads(json.dumps(row["joint_costs_verified"]))) == {str(j) for j in range(1, 8)}
