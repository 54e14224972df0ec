"""The reference optimum's third method at kappa = 1: ra-certified on the reference's own grid.

The flag logic is the real `compute_reference` and `_record` with the solves replaced by fixed
answers, so one method's value can be moved across the tolerance; and one real reference on a
small grid shows the two exact methods of the same discretisation agreeing far inside it."""

from types import SimpleNamespace

import pytest

import bench.judge.optimum as optimum
from bench.judge.optimum import AGREEMENT, THIRD, compute_reference
from bench.sweep.runner import make_problem


def _answers(costs: dict, calls: list):
    """solve_and_judge answering costs[solver] (the SOCP's ladder in turn) as optimal rows, and
    recording (solver, grid) of every call."""
    ladder = list(costs["ladder"])

    def solve(problem, name, fixture, **kw):
        calls.append((name, kw.get("grid")))
        cost = ladder.pop(0) if name == "socp-clarabel" else costs[name]
        row = {"cost": cost, "status": "optimal", "feasible": True, "message": ""}
        return row, SimpleNamespace(has_profile=True, claimed_cost=cost)
    return solve


def _reference(monkeypatch, kappa=1.0, **costs):
    calls = []
    monkeypatch.setattr(optimum, "solve_and_judge",
                        _answers({"ladder": [1.01, 1.002, 1.0], **costs}, calls))
    problem = SimpleNamespace(j_hi=None, kappa=kappa)
    return compute_reference(problem, "arch", 40, 80), calls


def test_agreeing_methods_leave_the_reference_unflagged_and_the_third_runs_on_its_grid(monkeypatch):
    ref, calls = _reference(monkeypatch, toppra=1.0, **{THIRD: 1.0 + 1e-7})
    assert not ref["flagged"] and ref["flags"] == []
    assert ref["third_method"] == f"{THIRD} N=40" and ref["third_cost"] == 1.0 + 1e-7
    assert ref["third_disagreement"] == pytest.approx(-1e-7, rel=1e-6)  # the SOCP below it
    assert (THIRD, 40) in calls and ("toppra", 80) in calls


def test_a_reference_above_the_certified_answer_is_flagged(monkeypatch):
    """ra-certified's answer holds every limit: a reference more than the tolerance above it is
    not the optimum."""
    third = 1.0 - 2 * AGREEMENT
    ref, _ = _reference(monkeypatch, toppra=1.0, **{THIRD: third})
    assert ref["flagged"] and len(ref["flags"]) == 1, ref["flags"]
    d = (1.0 - third) / 1.0
    flag = ref["flags"][0]
    assert flag.startswith(f"{THIRD} disagrees with the SOCP by {d:+.2e}"), flag
    assert f"the SOCP above {THIRD}" in flag and "at most +1e-03" in flag, flag


def test_a_reference_below_the_certified_answer_is_not(monkeypatch):
    """Below it by any amount: ra-certified's greedy pass is not optimal where a row outside the
    lattice binds (2.4 % above the certified SOCP on the DELTA turning point), which is no fault
    of the reference; the disagreement is kept in the entry."""
    ref, _ = _reference(monkeypatch, toppra=1.0, **{THIRD: 1.0 + 30 * AGREEMENT})
    assert not ref["flagged"], ref["flags"]
    assert ref["third_disagreement"] == pytest.approx(-30 * AGREEMENT)


def test_a_reference_above_it_just_inside_the_tolerance_is_not_flagged(monkeypatch):
    ref, _ = _reference(monkeypatch, toppra=1.0, **{THIRD: 1.0 - 0.9 * AGREEMENT})
    assert not ref["flagged"], ref["flags"]


def test_the_second_method_still_flags_on_its_own(monkeypatch):
    ref, _ = _reference(monkeypatch, toppra=1.0 + 2 * AGREEMENT, **{THIRD: 1.0})
    assert ref["flagged"] and len(ref["flags"]) == 1 and ref["flags"][0].startswith("toppra")


def test_a_third_method_without_a_cost_flags_the_reference(monkeypatch):
    ref, _ = _reference(monkeypatch, toppra=1.0, **{THIRD: None})
    assert ref["flagged"] and any(f.startswith(f"{THIRD} disagrees") and "n/a" in f
                                  for f in ref["flags"]), ref["flags"]


def test_below_kappa_1_there_is_no_third_method(monkeypatch):
    ref, calls = _reference(monkeypatch, kappa=0.5, **{"socp-casadi": 1.0})
    assert "third_method" not in ref and all(name != THIRD for name, _ in calls)
    assert not ref["flagged"]


def test_ra_certified_agrees_with_the_socp_on_the_same_grid():
    """Two exact solvers of one discretisation (measured: 4e-6 on arch at N = 400; the finer
    grid's toppra differs by 4e-5 there), so a reference at a small grid already agrees inside
    a tenth of the tolerance."""
    ref = compute_reference(make_problem("arch", 1.0), "arch", 400, 800)
    assert ref["third_cost"] is not None and ref["third_disagreement"] < AGREEMENT / 10
    assert not ref["flagged"], ref["flags"]
