"""The Richardson estimate of the reference ladder (bench.judge.optimum.richardson) against its
closed form: costs c + C h^p on grids h, h/2, h/4 give back c and p exactly (to rounding), with
the correction on the right side whether the ladder converges from above (C > 0, a coarse grid
is slower) or from below (C < 0)."""

import math

import pytest

from bench.judge.optimum import richardson


def _ladder(c: float, C: float, p: float, h: float) -> tuple[float, float, float]:
    return tuple(c + C * (h / 2**k) ** p for k in range(3))


@pytest.mark.parametrize("p", [0.3, 0.5, 1.0, 1.5, 2.0, 3.0])
@pytest.mark.parametrize("C", [0.3, -0.3, 40.0])
def test_costs_c_plus_C_h_to_the_p_give_back_c_and_p(C, p):
    c, h = 1.7, 0.1
    ladder = _ladder(c, C, p, h)
    estimate, order = richardson(*ladder)
    assert order == pytest.approx(p, rel=1e-9)
    assert estimate == pytest.approx(c, rel=1e-12, abs=1e-12 * abs(C))
    # the correction points away from the coarser grids, past the finest cost: below it when the
    # ladder falls (C > 0), above it when it rises -- by C (h/4)^p, the finest grid's own error
    correction = estimate - ladder[2]
    assert math.copysign(1.0, correction) == -math.copysign(1.0, C)
    assert correction == pytest.approx(-C * (h / 4) ** p, rel=1e-9)


@pytest.mark.parametrize("ladder", [
    (1.0, 1.0, 1.0), (1.2, 1.1, 1.2),  # flat; turning back
    (1.3, 1.2, 1.1),  # equal steps, which rounding makes 1 + 1e-15 apart (was an estimate of -4.5e13)
    _ladder(1.0, 0.3, 0.2, 0.1)])  # an order below MIN_ORDER: a correction of 6.7 last steps
def test_a_ladder_that_does_not_converge_gives_the_finest_cost_and_no_order(ladder):
    assert richardson(*ladder) == (ladder[2], None)
