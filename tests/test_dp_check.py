"""The DP's own node check of a finished profile (dp_core.check_profile, Singh's Step 17) against
the referee, an independent reconstruction: at both ends of every segment the referee samples the
same rows, so the check's ratio of a segment is the worse of the referee's two end samples."""

import numpy as np
import pytest

from bench.judge.referee import reconstruct
from paths import get_fixture
from solvers.dp.core import check_profile
from solvers.problem import Problem


@pytest.mark.parametrize("fixture", ["arch", "spring"])
def test_the_node_check_is_the_referee_at_the_segment_ends(robot, fixture):
    pr = Problem.make(robot, get_fixture(fixture), amax=60.0, amin=-40.0,
                      tau_max=[30, 35, 40], tau_min=[-20, -35, -50])
    s = np.linspace(0, 1, 61)
    sd = 4.0 * np.sin(np.pi * s) ** 0.6 * (1 + 0.3 * np.sin(5 * s))  # uneven, both signs of s''
    rows, tr, vr = check_profile(pr, pr.dynamics(s), sd)
    smp = reconstruct(pr, s, sd)
    P = len(smp.s) // (len(s) - 1)
    ratio = np.abs(smp.x + smp.c) / smp.h
    ends = np.maximum(ratio[0::P], ratio[P - 1::P])  # each segment's first and last sample
    assert tr.shape == ends.shape == (len(s) - 1, len(rows.h))
    np.testing.assert_allclose(tr, ends, rtol=1e-9, atol=1e-12)
    assert np.max(tr) > 1  # the profile is beyond some limit: the check has something to find
    node_qd = np.vstack([smp.qd[0::P], smp.qd[-1:]])  # the referee's samples at the nodes
    np.testing.assert_allclose(vr, pr.velocity_ratio(node_qd), rtol=1e-9)
