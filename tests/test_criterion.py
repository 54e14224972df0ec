"""The random corpus and the joint selection study, through both executors."""

import csv
import re

import numpy as np
import pytest

from bench.criterion.analysis import load_rows, summarise
from bench.criterion.rules import EXACT_RANDOM, RULES, rule_picks
from bench.criterion.study import TIMING_COLUMNS, run_study
from bench.judge.row import solve_and_judge
from bench.report.criterion import write_criterion_report
from bench.report.stats import wilson
from paths.random_paths import (
    LENGTH,
    MIN_JOINT_TRAVEL_DEG,
    load_corpus,
    random_corpus,
    random_path,
    save_corpus,
)
from solvers.problem import Problem

SMALL = dict(grids=[(30, 30)], kappas=[1.0], ref_grid=200)


def test_corpus_is_seeded_and_meets_its_constraints(robot):
    a = random_corpus(12, seed=3, robot=robot)
    b = random_corpus(12, seed=3, robot=robot)
    assert all(np.array_equal(p.points, q.points) for p, q in zip(a, b, strict=True))
    assert not np.array_equal(a[0].points, random_corpus(1, seed=4, robot=robot)[0].points)
    # path i alone is path i of the corpus (a worker rebuilds it from (seed, i))
    assert np.array_equal(random_path(3, 7, robot).points, a[7].points)
    s = np.linspace(0, 1, 1001)  # denser than the generator's own check
    for p in a:
        assert 3 <= len(p.points) <= 6
        assert LENGTH[0] <= p.length() <= LENGTH[1]
        det_d, det_s = robot.singularity_measures(p(s))
        assert det_d.min() > 0.9 * robot.MIN_DET_D and det_s.min() > 0.9 * robot.MIN_DET_S
        travel = np.rad2deg(np.abs(np.diff(robot.inverse_kinematics(p(s)), axis=0)).sum(0))
        assert np.all(travel >= MIN_JOINT_TRAVEL_DEG)


def test_corpus_round_trips_through_csv(robot, tmp_path):
    corpus = random_corpus(5, seed=1, robot=robot)
    save_corpus(corpus, tmp_path)
    back = load_corpus(tmp_path)
    s = np.linspace(0, 1, 333)
    for p, q in zip(corpus, back, strict=True):
        np.testing.assert_allclose(q(s), p(s), atol=1e-7)  # spline through 201 samples, s kept


def test_rules_pick_valid_joints(robot):
    path = random_path(0, 0, robot)
    dyn = Problem.make(robot, path).grid_dynamics(50)
    pr = Problem.make(robot, path)
    picks = rule_picks(pr, dyn, 40, np.random.default_rng(0))
    assert set(picks) == set(RULES) and all(1 <= j <= 3 for j in picks.values())
    sums = np.abs(np.diff(dyn.q, axis=0)).sum(0)
    assert picks["largest-sum"] == int(np.argmax(sums)) + 1
    assert picks["criterion-1-strict"] == int(np.argmin(sums)) + 1  # every joint moves here
    # share: counted level by level against the velocity-limit curve
    shares = []
    vlc = pr.speed_limit(dyn)
    for i in range(3):
        gain = np.maximum(np.abs(dyn.dq[:, i]), 0.1 * np.abs(dyn.dq[:, i]).max())
        lv = np.linspace(0, pr.vmax[i], 40)[None, :] / gain[:, None]
        shares.append(float((lv <= vlc[:, None] * (1 + 1e-12)).mean()))
    assert picks["share"] == int(np.argmax(shares)) + 1


def test_wilson_interval():
    lo, hi = wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    assert wilson(0, 20)[0] == 0.0 and wilson(20, 20)[1] == 1.0


def _rows(csv_file):
    with open(csv_file, newline="") as f:
        return sorted(({k: v for k, v in r.items() if k not in TIMING_COLUMNS }
                       for r in csv.DictReader(f)), key=lambda r: (int(r["path"]), r["kappa"]))


def test_local_and_dask_executors_give_the_same_rows(tmp_path):
    a = run_study(20, 5, out_dir=tmp_path / "local", executor="local", jobs=2, progress=False, **SMALL)
    b = run_study(20, 5, out_dir=tmp_path / "dask", executor="dask", jobs=2, progress=False, **SMALL)
    ra, rb = _rows(a), _rows(b)
    assert len(ra) == 20 and [r.keys() for r in ra] == [r.keys() for r in rb]
    for x, y in zip(ra, rb, strict=True):
        for col in x:
            assert same_value(x[col], y[col]), (x["path"], x["kappa"], col, x[col], y[col])


# Rows from two processes (other BLAS threads, another summation order): costs agree to rounding
# and the DP's tie-breaks, 1e-9 relative; a row of another task or joint differs by percents.
ACROSS_PROCESSES = 1e-9


def same_value(a: str, b: str) -> bool:
    """One CSV field from either executor: numbers (also inside JSON objects) within
    ACROSS_PROCESSES relative, anything else exactly."""
    import json

    def parse(text):
        try:
            return float(text)
        except ValueError:
            pass
        try:
            return json.loads(text)
        except ValueError:
            return text

    u, v = parse(a), parse(b)
    if isinstance(u, dict) and isinstance(v, dict):
        return u.keys() == v.keys() and all(same_value(json.dumps(u[k]), json.dumps(v[k])) for k in u)
    if isinstance(u, list) and isinstance(v, list):
        return len(u) == len(v) and all(same_value(json.dumps(p), json.dumps(q))
                                        for p, q in zip(u, v, strict=True))
    if isinstance(u, float) and isinstance(v, float):
        return u == pytest.approx(v, rel=ACROSS_PROCESSES, abs=1e-12, nan_ok=True)
    return u == v


def test_study_resumes_and_reports(tmp_path):
    out = tmp_path / "study"
    run_study(3, 2, out_dir=out, progress=False, **SMALL)
    first = (out / "criterion.csv").read_text()
    f = run_study(5, 2, out_dir=out, progress=False, **SMALL)  # adds paths 3 and 4 only
    text = f.read_text()
    assert text.startswith(first) and len(load_rows(f)) == 5
    summary = summarise(load_rows(f))
    assert {s["rule"] for s in summary} == set(RULES) | {EXACT_RANDOM}
    assert {s["ranking"] for s in summary} == {"verified", "claimed"}
    for s in summary:
        assert 0 <= s["ci_lo"] <= s["hit_rate"] <= s["ci_hi"] <= 1
    md = write_criterion_report(f, tmp_path / "rep").read_text()
    assert "criterion-1" in md and "Compute:" in md
    assert (tmp_path / "rep" / "regret_cdf.png").exists()
    page = (tmp_path / "rep" / "report.html").read_text()
    shown = set(re.findall(r"\]\(([^)]+)\.png\)", md))  # the same figures in both reports
    assert ">criterion-1<" in page and set(re.findall(r'<div id="fig-([^"]+)"', page)) == shown


def test_best_joint_is_the_cheapest_verified_joint(tmp_path):
    rows = load_rows(run_study(4, 9, out_dir=tmp_path / "s", progress=False, **SMALL))
    for r in rows:
        costs = {j: c for j, c in r["joint_costs"].items() if c is not None}
        assert r["best_joint"] == min(costs, key=costs.get)
        assert float(r["reference_cost"]) <= min(costs.values()) * (1 + 1e-3)


def test_the_exact_random_baseline_and_both_rankings_on_known_costs():
    """Two paths: by verified costs joint 2 is best on the first (of 3 joints) and joint 1 on the
    second (of 2); the DP's own claimed costs rank joint 3 first on path 0."""
    base = {"kappa": 1.0, "grid": 40, "nv": 40, "reference_cost": "1.0",
            **{f"pick_{r}": 1 for r in RULES}}
    rows = [{**base, "path": 0, "joint_costs": {1: 1.2, 2: 1.0, 3: 1.1}, "best_joint": 2,
             "joint_costs_claimed": {1: 1.2, 2: 1.05, 3: 1.0}, "best_joint_claimed": 3},
            {**base, "path": 1, "joint_costs": {1: 2.0, 2: 3.0}, "best_joint": 1,
             "joint_costs_claimed": {1: 2.0, 2: 3.0}, "best_joint_claimed": 1}]
    s = {(x["ranking"], x["rule"]): x for x in summarise(rows)}
    exact = s["verified", EXACT_RANDOM]
    assert exact["hit_rate"] == pytest.approx((1 / 3 + 1 / 2) / 2)
    # regrets: path 0 mean(0.2, 0, 0.1) = 0.1; path 1 mean(0, 0.5) = 0.25
    assert sorted(exact["regrets"]) == pytest.approx([0.1, 0.25])
    assert s["verified", "criterion-1"]["hit_rate"] == 0.5  # joint 1: wrong, then right
    assert s["claimed", "criterion-1"]["hit_rate"] == 0.5
    assert sorted(s["claimed", "criterion-1"]["regrets"]) == pytest.approx([0.0, 0.2])


def test_sensitivity_variants_and_the_mechanism_plot(tmp_path):
    from bench.criterion.analysis import sensitivity_table
    from bench.criterion.study import VARIANTS, run_sensitivity

    f = run_study(3, 4, out_dir=tmp_path / "s", progress=False, grids=[(30, 30), (80, 80)],
                  kappas=[1.0], ref_grid=200)
    variants = run_sensitivity(3, 4, tmp_path / "s", ref_grid=200, progress=False)
    assert set(variants) == set(VARIANTS)
    table = sensitivity_table(load_rows(f), variants)
    names = [v["variant"] for v in table]
    assert names[0].startswith("base") and "grid 30" in names and set(VARIANTS) <= set(names)
    assert all(v["n"] == 3 and "criterion-1" in v for v in table)
    md = write_criterion_report(f, tmp_path / "rep", variants).read_text()
    assert "## Sensitivity" in md and "UR5 corpus" in md and (tmp_path / "rep" / "mechanism.png").exists()


def test_the_reachable_top_bounds_every_feasible_profile(robot):
    from bench.criterion.rules import reachable_top

    pr = Problem.make(robot, random_path(0, 3, robot))
    top = reachable_top(pr, 80)
    assert all(0 < t <= v * (1 + 1e-9) for t, v in zip(top, pr.vmax, strict=True))
    row, sol = solve_and_judge(pr, "singh-all", "p", grid=80, nv=80, warmup=False)
    d = pr.node_dynamics(sol.s)
    assert np.all(np.abs(d.dq) * sol.sd[:, None] <= np.array(top) * (1 + 1e-6) + 1e-9)
    # levels on [0, top] instead of [0, vmax]: the same DP, finer levels, never a worse answer
    # by more than the grid's own error
    fine, _ = solve_and_judge(pr, "singh-all", "p", grid=80, nv=80, warmup=False, level_top=top)
    assert fine["status"] == "optimal" and fine["cost"] <= row["cost"] * 1.02
