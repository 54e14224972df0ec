"""The SOCP's scaling keeps its numbers of order one (solvers/socp/conic.py, "Conditioning"):
squared speeds are modelled as bt = b / B with B a typical squared speed of the problem, time as
t sqrt(B) and the cost rate in units J0, so the objective is about the path's length in s (1)
slowed by its rest ramps, whatever the path's length, the limits and kappa.  Clarabel stops on an
absolute or a relative gap: an objective of 1e-3 or 1e3 is solved to another accuracy, and an
a-priori scale far off is what made its statuses hang on rounding before.

The bounds are a factor 2-5 outside what the problems below measure (objective 1.05-1.82 at
kappa = 1 on the DELTA, 1.02-1.41 on the kinematic lines, 1.3-11.3 below kappa = 1; median bt
0.77-1.07 at kappa = 1, 0.015-1.0 below it, where an energy-optimal motion is 3-6x slower than B
guesses: solve_socp's documented re-solve covers a guess that far off).  A scale off by a factor
of a few is a tuning; one off by ten or more is a bug.
"""

import numpy as np
import pytest

from paths import get_fixture
from paths.stress import straight
from robots import Delta, Kinematic, delta
from solvers.problem import Problem
from solvers.socp.clarabel import solve_conic
from solvers.socp.conic import build_conic

DELTA = [(fx, kappa, tau) for fx in ("line", "arch", "spring", "adept")
         for kappa in (1.0, 0.5, 0.1, 0.0) for tau in (35.2, 5.0)]


def _solved(pr, N=100):
    dyn = pr.dynamics(np.linspace(0, 1, N + 1))
    conic = build_conic(pr, dyn, "le")
    raw, x, obj = solve_conic(conic)
    assert str(raw) in ("Solved", "AlmostSolved"), raw  # the scale is the point here, not the status
    return obj, np.median(np.asarray(x)[: conic.n_inner])


@pytest.mark.parametrize(("fixture", "kappa", "tau"), DELTA)
def test_the_scaled_delta_socp_is_of_order_one(fixture, kappa, tau):
    obj, bt = _solved(Problem.make(Delta(), get_fixture(fixture), kappa=kappa, tau_max=tau))
    if kappa == 1:
        assert 0.8 <= obj <= 4 and 0.3 <= bt <= 3
    else:
        assert 0.8 <= obj <= 30 and 0.005 <= bt <= 3


@pytest.mark.parametrize("length", [0.01, 1.0, 100.0])
def test_the_scaled_socp_is_of_order_one_whatever_the_paths_length(length):
    """Two joints along a line of `length` rad (and half that) under speed and acceleration
    limits: the time grows as sqrt(length) to length, the scaled objective stays near 1."""
    pr = Problem.make(Kinematic(2), straight("line", [length, length / 2]), vmax=1.0, amax=1.0)
    obj, bt = _solved(pr)
    assert 0.8 <= obj <= 4 and 0.3 <= bt <= 3


@pytest.mark.parametrize("fixture", ["arch", "adept"])
def test_the_scaled_socp_is_of_order_one_without_gravity(fixture, monkeypatch):
    """A DELTA with no gravity (in orbit, or lying flat): holding the path costs nothing, so the
    cost rate's scale comes from the torques at the typical speed instead, a rougher guess
    (measured at kappa = 0.5: objective 0.28 and 1.30; 0.11 at kappa = 0.2 on adept; kappa = 0 has
    no optimum without gravity: the slower, the cheaper)."""
    monkeypatch.setattr(delta, "GRAVITY", 0.0)
    pr = Problem.make(Delta(), get_fixture(fixture), kappa=0.5)
    assert not np.any(pr.dynamics(np.linspace(0, 1, 11)).g)
    obj, bt = _solved(pr)
    assert 0.05 <= obj <= 30 and 0.005 <= bt <= 3


def test_an_socp_takes_two_segments_and_refuses_one():
    pr = Problem.make(Delta(), get_fixture("arch"))
    obj, _ = _solved(pr, N=2)
    assert obj > 0
    with pytest.raises(ValueError, match="at least 2 segments"):
        _solved(pr, N=1)
