"""Verscheure et al. 2009: the convex problem in b = s'^2, a = s'' shared by both SOCP adapters.

Discretisation (the one the referee is strict about): b on the nodes, a constant per segment,
b_k+1 - b_k = 2 a_k ds_k, each segment's a imposed at *both* of its ends, torque rows divided by
tau_max (unscaled rows made solvers stop 0.4-1 % short on fine grids, REFERENCE.md section 3),
joint velocities at the nodes as an upper bound on b.  The segment time is exact for constant a:
dt_k = 2 ds_k / (sqrt b_k + sqrt b_k+1).  Cost and time are always recomputed from b.
"""

from __future__ import annotations

import numpy as np

from bench.problem import Problem
from robots.base import PathDynamics


def torque_rows(problem: Problem, dyn: PathDynamics):
    """Scaled rows: u_start = Ms a + Cs b_k + Gs, u_end = Me a + Ce b_k+1 + Ge, each (N, n)."""
    inv = 1.0 / problem.tau_max
    e = dyn.end
    return (dyn.m[:-1] * inv, dyn.c[:-1] * inv, dyn.g[:-1] * inv,
            e.m[1:] * inv, e.c[1:] * inv, e.g[1:] * inv)


# J is O(1e-3..1e-1) s; x100 brings it near 1, which removed most 'optimal_inaccurate' stops of
# Clarabel on the mixed cost (measured on arch and spring, N = 80 and 400).  Both models use it.
OBJECTIVE_SCALE = 100.0


def b_scale(ub: np.ndarray) -> float:
    """A typical squared speed: b is modelled in these units (halves Clarabel's iterations on fine
    grids and avoids most 'optimal_inaccurate' stops, measured on line/arch/adept at N = 2000)."""
    inner = ub[1:-1]
    return float(np.median(inner)) if len(inner) else 1.0


def b_upper(problem: Problem, dyn: PathDynamics) -> np.ndarray:
    vlc = problem.speed_limit(dyn)
    ub = np.where(np.isfinite(vlc), vlc**2, 1e6)
    ub[0] = ub[-1] = 0.0  # rest to rest
    return ub


def cost_from_b(problem: Problem, dyn: PathDynamics, b: np.ndarray) -> tuple[float, float]:
    """(J, T) of the discretised problem for squared speeds b, recomputed from b alone."""
    b = np.maximum(np.asarray(b, float), 0.0)
    b[0] = b[-1] = 0.0
    ds = np.diff(dyn.s)
    sq = np.sqrt(b)
    dt = 2 * ds / np.maximum(sq[:-1] + sq[1:], 1e-300)
    T = float(dt.sum())
    if problem.kappa == 1:
        return T, T
    a = np.diff(b) / (2 * ds)
    Ms, Cs, Gs, Me, Ce, Ge = torque_rows(problem, dyn)
    us = Ms * a[:, None] + Cs * b[:-1, None] + Gs
    ue = Me * a[:, None] + Ce * b[1:, None] + Ge
    E = float((dt * 0.5 * ((us**2).sum(1) + (ue**2).sum(1))).sum())
    return problem.kappa * T + (1 - problem.kappa) * E, T
