"""totg's compiled switching-point condition (totg_scan.condition) against the same closed form
written as whole-array numpy (the scan's form before it was compiled): x_mvc, g, the VLC flag and
the binding curve equal bit for bit on the same q', q'', q''' -- a copp-spline instance (seven
joints, asymmetric limits), a joint that reverses (q' = 0 inside the path) and a path with no
acceleration limits -- and the pieces the kernel reads give the path's q''' to rounding."""

import numpy as np
import pytest

from bench.sweep.robustness import CASES
from paths.copp_spline import instance
from paths.stress import straight
from robots import Kinematic
from solvers.phase_plane.totg_rows import CANCEL
from solvers.phase_plane.totg_scan import condition
from solvers.phase_plane.totg_switch import SlopeCondition, _derivatives
from solvers.problem import Problem


def numpy_condition(problem, dq, ddq, d3):
    N_, n = dq.shape
    live = np.abs(dq) > 1e-300
    sdq = np.where(live, dq, 1.0)
    vb = np.where(dq > 0, problem.v_hi, problem.v_lo)
    xv = np.where(live, (vb / sdq) ** 2, np.inf)
    cands, slopes = [xv], [np.where(live, -2 * xv * ddq / sdq, 0.0)]
    if problem.a_hi is not None:
        alo, ahi = problem.a_lo, problem.a_hi
        a_i = np.where(dq > 0, alo, ahi)[:, :, None]
        A_j = np.where(dq > 0, ahi, alo)[:, None, :]
        qi, qj = dq[:, :, None], dq[:, None, :]
        sg = np.where(qi * qj > 0, 1.0, -1.0)
        D = sg * (ddq[:, None, :] * qi - ddq[:, :, None] * qj)
        N = sg * (A_j * qi - a_i * qj)
        Dp = sg * (d3[:, None, :] * qi - d3[:, :, None] * qj)
        Np = sg * (A_j * ddq[:, :, None] - a_i * ddq[:, None, :])
        scale = np.abs(ddq[:, None, :] * qi) + np.abs(ddq[:, :, None] * qj)
        pair = live[:, :, None] & live[:, None, :] & (D > CANCEL * scale)
        with np.errstate(divide="ignore", invalid="ignore"):
            cands.append(np.where(pair, N / D, np.inf).reshape(N_, n * n))
            slopes.append(np.where(pair, (Np * D - N * Dp) / D**2, 0.0).reshape(N_, n * n))
            bdead = np.where(ddq > 0, ahi, alo)
            xd = np.where(~live & (ddq != 0), bdead / np.where(ddq != 0, ddq, 1.0), np.inf)
            slopes.append(np.where(~live & (ddq != 0), -xd * d3 / np.where(ddq != 0, ddq, 1.0), 0.0))
            cands.append(xd)
    cand, slope = np.hstack(cands), np.hstack(slopes)
    j = np.argmin(cand, axis=1)
    x, xs = cand[np.arange(N_), j], slope[np.arange(N_), j]
    lo = np.full(N_, -np.inf)
    if problem.a_hi is not None:
        r = ddq * x[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(dq > 0, (problem.a_lo - r) / sdq, (problem.a_hi - r) / sdq)
        lo = np.where(live, e, -np.inf).max(axis=1)
    with np.errstate(invalid="ignore"):
        g = xs - 2 * lo
    return np.where(np.isfinite(x) & (x > 0) & np.isfinite(g), g, np.nan), x, j < n, j


PROBLEMS = {
    "copp-spline-1": lambda: Problem.make(Kinematic(7), instance(0, 1)[0], **instance(0, 1)[1]),
    "turning-point": lambda: CASES["turning-point"].problem(),
    "velocity-only": lambda: Problem.make(Kinematic(2), straight("v", [0.8, -0.5]), vmax=1.0),
}


@pytest.mark.parametrize("name", PROBLEMS)
def test_compiled_condition_equals_the_numpy_form(name):
    pr = PROBLEMS[name]()
    s = np.sort(np.concatenate([np.random.default_rng(3).uniform(0, 1, 4000), [0.5, 1e-5]]))
    dq, ddq, d3 = (np.ascontiguousarray(a, float) for a in _derivatives(pr, s))
    g, x, vel, j = numpy_condition(pr, dq, ddq, d3)
    X, G, V, J = condition(dq, ddq, d3, *SlopeCondition(pr).limits)
    assert np.array_equal(X, x) and np.array_equal(G, g, equal_nan=True)
    assert np.array_equal(V, vel) and np.array_equal(J, j)
    assert np.isfinite(G).any() == (pr.a_hi is not None)  # switching points only with acceleration rows


def test_the_scan_reads_the_paths_third_derivative_off_its_pieces():
    pr = PROBLEMS["copp-spline-1"]()
    s = np.random.default_rng(4).uniform(0, 1, 500)
    d3 = SlopeCondition(pr).pieces[3]
    assert d3.shape[0] == 3  # a quintic's third derivative: quadratic pieces
    ref = pr.path.third(s)
    got = pr.path.pieces().derivative(3)(s)
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
