"""The robustness suite: its closed forms against a second method, its outcome rules one by one,
and its quick subset run end to end (our own solvers correct on every case, no case lost against
results/robustness_baseline.csv, the case x solver report)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from cli_check import refused

from bench.judge.outcome import outcome
from bench.judge.row import solve_and_judge
from bench.store.compare import compare
from bench.store.schema import read_rows
from bench.sweep.config import load_config
from bench.sweep.robustness import CASES
from bench.sweep.runner import _finish, run_sweep
from paths.stress import out_and_back, straight, trapezoid_time, turning_point

ROOT = Path(__file__).resolve().parent.parent
QUICK = ROOT / "bench" / "configs" / "robustness_baseline.toml"
ROBUST_BASELINE = ROOT / "results" / "robustness_baseline.csv"
OURS = ("socp-clarabel", "socp-cvxpy", "socp-casadi", "idp")


# --- the cases' facts ----------------------------------------------------------------------------
@pytest.mark.parametrize("path", [straight("l", [0.8, -0.5, 0.3]), out_and_back("c", [0.8, -0.5]),
                                  turning_point("t", 1.0, 0.6)], ids=["line", "cusp", "turn"])
def test_stress_paths_derivatives_match_finite_differences(path):
    s, h = np.linspace(0.05, 0.95, 7), 1e-5
    for k, f in enumerate((lambda x: path.evaluate(x)[0], lambda x: path.evaluate(x)[1],
                           lambda x: path.evaluate(x)[2])):
        fd = (f(s + h) - f(s - h)) / (2 * h)
        exact = path.evaluate(s)[k + 1] if k < 2 else path.third(s)
        np.testing.assert_allclose(fd, exact, atol=1e-6)


def _phase_plane_time(distance: float, v: float, a: float, n: int = 200_001) -> float:
    """A second method for the closed form: the speed bound min(v, sqrt(2 a x), sqrt(2 a (D - x)))
    along the distance, integrated as T = int dx / speed (midpoints: finite at both ends)."""
    x = (np.arange(n) + 0.5) / n * distance
    speed = np.minimum(v, np.sqrt(2 * a * np.minimum(x, distance - x)))
    return float(np.sum(distance / n / speed))


@pytest.mark.parametrize("distance, v, a", [(1e-5, 1.0, 1e6), (1e3, 1.0, 1.0), (1.0, 1.0, 4.0),
                                            (0.1, 1.0, 4.0)])
def test_trapezoid_time_matches_the_phase_plane_integral(distance, v, a):
    assert trapezoid_time(distance, v, a) == pytest.approx(_phase_plane_time(distance, v, a),
                                                           rel=2e-3)


@pytest.mark.parametrize("name", [c for c, case in CASES.items() if case.expect == "time"
                                  and c not in ("tiny-path", "slow-joint") and "toppra" not in case.skip])
def test_closed_forms_agree_with_toppra_on_a_fine_grid(name):
    """toppra (built by the toppra package, not our conic builder) at N = 4000 within 1e-3 of the
    case's closed form, and never below it.  (toppra fails the tiny path: that is the case; on
    the slow joint, s'' <= 2e-6, it is 0.9 % above the triangle's 1414.2 s, which bobrow meets to
    rounding: tests/test_phase_integration.py.)"""
    case = CASES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        row, _ = solve_and_judge(case.problem(), "toppra", name, grid=4000, warmup=False)
    assert row["status"] == "optimal" and row["repair_scale"] == pytest.approx(1.0, abs=1e-6)
    assert case.time * (1 - 1e-6) <= row["cost"] <= case.time * (1 + 1e-3)


def test_the_gravity_case_is_infeasible_by_a_margin():
    """The pre-check proves it at the start pose, naming why; the limit sits 10 % below the
    holding torque, far beyond the pre-check's 1e-9 slack."""
    pr = CASES["gravity-over-limit"].problem()
    from solvers.feasibility import infeasible_reason

    reason = infeasible_reason(pr)
    assert reason and "to hold still" in reason and "s = 0" in reason


# --- the outcome rules ---------------------------------------------------------------------------
OPT = {"status": "optimal", "feasible": True, "repair_scale": 1.0, "cost": 1.01}


@pytest.mark.parametrize("row, expect, mark", [
    (OPT, "time", "correct"),
    ({**OPT, "cost": 1.06}, "time", "wrong outcome"),  # over the 5 % tolerance
    ({**OPT, "cost": 0.999}, "time", "wrong outcome"),  # below a proven optimum
    ({**OPT, "cost": 0.999}, "reference", "correct"),  # within a reference's accuracy below it
    ({**OPT, "cost": 0.99}, "reference", "wrong outcome"),
    ({**OPT, "repair_scale": 0.99}, "time", "broke limits"),  # optimal, but needed repair
    ({**OPT, "feasible": False}, "time", "broke limits"),
    ({**OPT, "status": "inaccurate"}, "time", "wrong outcome"),
    ({"status": "infeasible"}, "time", "wrong outcome"),
    ({"status": "infeasible"}, "infeasible", "correct"),
    (OPT, "infeasible", "wrong outcome"),  # a motion where none exists
    ({"status": "failed"}, "time", "failed"),
    ({"status": "timeout"}, "infeasible", "timed out"),
    ({"status": "unsupported"}, "time", "unsupported"),
], ids=lambda x: x if isinstance(x, str) else None)
def test_outcome_rules(row, expect, mark):
    got, correct = outcome(row, expect, 1.0, 0.05)
    assert got == mark and correct == (mark == "correct")


def test_a_crashed_row_is_marked_crashed_not_failed():
    task = {"solver": "idp", "fixture": "robust:cusp", "kappa": 1.0, "grid": 100, "nv": 12,
            "suite": "robustness", "case": "cusp"}
    ref = {"cost": 2.6, "expect": "time", "tol": 0.05}
    row = _finish({"status": "failed", "message": "worker died (exit -9)", "crashed": True}, task,
                  {("robust:cusp", 1.0): ref}, False)
    assert (row["outcome"], row["correct"], row["status"]) == ("crashed", False, "failed")
    row = _finish({"status": "failed", "message": "no admissible path"}, task,
                  {("robust:cusp", 1.0): ref}, False)
    assert row["outcome"] == "failed" and "crashed" not in row


# --- the command line ----------------------------------------------------------------------------
def test_bad_suite_options_are_refused(capsys):
    refused(capsys, ["run", "--suite", "robustness", "--cases", "cusp,nope"], "unknown case 'nope'")
    refused(capsys, ["run", "--suite", "robustness", "--cases", "cusp,cusp"], "listed twice")
    refused(capsys, ["run", "--cases", "cusp"], "--cases applies to the robustness suite only")
    refused(capsys, ["run", "--suite", "robustness", "--instances", "3"], "--instances")
    refused(capsys, ["run", "--suite", "copp-spline", "--cases", "cusp"], "--cases")


# --- the quick subset end to end -----------------------------------------------------------------
@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust") / "run"
    return run_sweep(load_config(QUICK), out, quiet=True, save_profiles=False)


def test_every_row_carries_its_case_and_verdict(quick):
    rows = read_rows(quick / "results.csv")
    cfg = load_config(QUICK)
    assert len(rows) == len(cfg.tasks()) == len(cfg.cases) * len(cfg.solvers)
    for r in rows:
        assert r["case"] in CASES and r["expected"] and r["outcome"] and r["correct"] in ("True",
                                                                                        "False")


def test_our_own_solvers_get_every_case_right(quick):
    rows = read_rows(quick / "results.csv")
    wrong = [f"{r['case']}/{r['solver']}: {r['outcome']} ({r['status']}, gap {r['gap']}, repair "
             f"{r['repair_scale']}) {r['message'][:100]}" for r in rows
             if r["solver"] in OURS and r["correct"] != "True"]
    assert wrong == []


def test_no_case_is_lost_against_the_committed_baseline(quick):
    rows, worse = compare(ROBUST_BASELINE, quick, tol_gap=0.002)
    assert len(rows) == len(read_rows(ROBUST_BASELINE)) and worse == []


def test_every_infeasible_answer_says_why(quick):
    for r in read_rows(quick / "results.csv"):
        if r["expected"] == "infeasible" and r["status"] == "infeasible":
            msg = r["message"]
            assert "joint" in msg and ("Nm" in msg or "rad/s" in msg), msg


def test_the_report_has_the_case_by_solver_table(quick, tmp_path):
    from bench.report.sweep_report import write_report

    md = write_report(quick, tmp_path).read_text()
    cfg = load_config(QUICK)
    table = [line for line in md.splitlines() if line.startswith("| ")]
    header = table[0]
    assert all(s in header for s in cfg.solvers)
    for c in cfg.cases:
        assert any(line.startswith(f"| {c} |") for line in table), c
    counts = next(line for line in table if line.startswith("| **correct**"))
    rows = read_rows(quick / "results.csv")
    for solver in cfg.solvers:
        k = sum(r["correct"] == "True" for r in rows if r["solver"] == solver)
        assert f"**{k}/{len(cfg.cases)}**" in counts
    assert (tmp_path / "robustness.png").stat().st_size > 5000
    assert (tmp_path / "report.html").exists()


def test_the_main_report_counts_each_solvers_correct_cases(quick, tmp_path):
    """A sweep's report beside a robustness run (same results folder): each solver's count."""
    import shutil

    from bench.report.sweep_report import write_report

    results = tmp_path / "results"
    shutil.copytree(quick, results / "robust", ignore=shutil.ignore_patterns("report"))
    (results / "sweep").mkdir()
    shutil.copy(ROOT / "results" / "baseline.csv", results / "sweep" / "results.csv")
    md = write_report(results / "sweep", tmp_path / "report").read_text()
    line = next(x for x in md.splitlines() if x.startswith("Robustness (cases correct, run robust"))
    rows = read_rows(quick / "results.csv")
    for solver in ("idp", "toppra", "socp-clarabel"):
        k = sum(r["correct"] == "True" for r in rows if r["solver"] == solver)
        assert f"{solver} {k}/{len(load_config(QUICK).cases)}" in line
    assert "copp-ra not run" in line  # in the sweep, not in the robustness subset
    html = (tmp_path / "report" / "report.html").read_text()
    assert "robustness (cases correct)" in html
