"""idp's `guide = "ra"`: at kappa = 1 ra-certified's profile on idp's grid seeds its final grid.
Its answers go through the referee against the shipped reference and against ra-certified itself
on the same grid (the DP keeps the guide among its levels, so it can only improve on it)."""

import json
import re

import numpy as np
import pytest

import solvers.dp.idp_guide as idp_guide
from bench.judge.optimum import SHIPPED
from bench.judge.row import solve_and_judge
from bench.sweep.runner import make_problem
from solvers import get_solver


def shipped_cost(fixture: str, kappa: float) -> float:
    """The shipped reference's cost for the default sweep's problem (found by what it is for, so
    a recomputed set is read alike)."""
    for f in sorted(SHIPPED.glob("*.json")):
        ref = json.loads(f.read_text())["reference"]
        if ref["fixture"] == fixture and ref["kappa"] == kappa and ref["cost"] is not None:
            return ref["cost"]
    raise LookupError(f"no shipped reference for {fixture} kappa={kappa}")


@pytest.mark.parametrize("fixture", ["arch", "adept"])
def test_the_guided_answer_is_verified_and_within_0p03_percent_of_the_reference(problems, fixture):
    """Measured +0.004 % (arch) and +0.018 % (adept) at 400 x 12; the default (band) +0.019 % and
    +0.038 %.  The referee's verified cost, unrepaired, and never below the optimum."""
    row, sol = solve_and_judge(problems[fixture], "idp", fixture, warmup=False, guide="ra")
    ref = shipped_cost(fixture, 1.0)
    assert row["status"] == "optimal" and row["feasible"] and row["repair_scale"] == 1.0, row
    assert -1e-5 <= row["cost"] / ref - 1 <= 3e-4, row["cost"] / ref - 1
    assert sol.info["guide_ms"] > 0 and sol.info["history"][0]["grid"] == 200  # the seeded path


@pytest.mark.parametrize("fixture", ["line", "adept"])
def test_the_first_guided_pass_never_loses_ra_certified_s_profile(problems, fixture):
    """Without refinement the answer lies on ra-certified's grid; ra-certified's profile meets a
    superset of the sweep's limits and is one path through the levels, so idp is at most its cost."""
    pr = problems[fixture]
    ra, _ = solve_and_judge(pr, "ra-certified", fixture, warmup=False, grid=400)
    row, sol = solve_and_judge(pr, "idp", fixture, warmup=False, guide="ra", refine=0)
    assert row["status"] == "optimal" and row["repair_scale"] == 1.0, row
    assert sol.info["final_segments"] == 400
    assert row["cost"] <= ra["cost"] * (1 + 1e-9), (row["cost"], ra["cost"])


def test_without_a_profile_from_ra_certified_the_guide_is_the_band(problems, monkeypatch):
    pr = problems["arch"]
    band = get_solver("idp").solve(pr, warmup=False, refine=0)
    monkeypatch.setattr(idp_guide, "ra_profile", lambda problem, grid: None)
    fell_back = get_solver("idp").solve(pr, warmup=False, refine=0, guide="ra")
    assert fell_back.claimed_cost == band.claimed_cost
    np.testing.assert_array_equal(fell_back.sd, band.sd)


def test_below_kappa_1_the_guide_is_not_used():
    """ra-certified is time-optimal only; as a seed for kappa = 0.5 it changed nothing but the time
    (measured on the four fixtures), so it is not called."""
    pr = make_problem("arch", 0.5)
    a = get_solver("idp").solve(pr, warmup=False, refine=0, passes=4)
    b = get_solver("idp").solve(pr, warmup=False, refine=0, passes=4, guide="ra")
    assert a.claimed_cost == b.claimed_cost and b.info["guide_ms"] < 0.1  # ms; a solve takes tens


def test_a_bad_guide_is_named():
    with pytest.raises(ValueError, match=re.escape("idp: guide must be one of band, ra, got 'rb'")):
        get_solver("idp").check_params({"guide": "rb"})
