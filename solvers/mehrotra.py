"""Two pieces of Mehrotra's predictor-corrector method shared by the interior-point methods of two
families: ra-certified's exact step (solvers/phase_plane/chain_ipm.py) and socp3-clarabel's banded
passes (solvers/third_order/banded_ipm.py).  numba compiles them into their callers' kernels."""

from __future__ import annotations

import numba


@numba.njit(cache=True, error_model="numpy")
def to_boundary(v, dv, frac):
    """The largest step in (0, 1] keeping v + t dv above (1 - frac) of v (v > 0)."""
    t = 1.0
    for k in range(len(v)):
        if dv[k] < 0.0:
            t = min(t, -frac * v[k] / dv[k])
    return t


@numba.njit(cache=True, error_model="numpy")
def corrector(s, z, dsl, dz, tp, td, mu, rc):
    """Mehrotra's corrector from the affine step (dsl, dz, its lengths tp, td) at s . z = m mu:
    the centring sigma = (mu after the step / mu)^3 and rc = s z + ds dz - sigma mu."""
    after = 0.0
    for k in range(len(s)):
        after += (s[k] + tp * dsl[k]) * (z[k] + td * dz[k])
    sigma = (after / (mu * max(len(s), 1))) ** 3
    for k in range(len(s)):
        rc[k] = s[k] * z[k] + dsl[k] * dz[k] - sigma * mu
