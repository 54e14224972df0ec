"""socp3-clarabel's pass as Clarabel's conic problem: the time and energy cones of the cost on the
node variables (b, a, c = sqrt(b / B), one per segment d), and Clarabel's solve.  The rows and
equalities are the pass's own (solvers/third_order/socp3_clarabel.py builds them; at kappa = 1
solvers/third_order/banded_ipm.py solves the same pass without cones)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from solvers.socp import CLARABEL_SETTINGS, Conic, clarabel, clarabel_status


def time_weights(s: np.ndarray, b_guess):
    """Per segment the w of dt = w / (s'_k + s'_k+1): 2 ds, and 3 ds / s'_node on a rest segment
    (an end with b = 0), whose end speed is 0; and which ends are at rest."""
    ds = np.diff(s)
    w2 = 2 * ds
    rest = b_guess[0] == 0, b_guess[-1] == 0
    if rest[0]:
        w2[0] = 3 * ds[0]
    if rest[1]:
        w2[-1] = 3 * ds[-1]
    return w2, rest


def cones(s: np.ndarray, b_guess, fx):
    """The speed cones c_k^2 <= bt_k and per segment one rotated cone d_k sigma_k >= w2_k (kappa +
    (1 - kappa) (|u_start|^2 + |u_end|^2) / 2) / J0 (w2 = 2 ds, 3 ds on a rest segment), balanced
    as (lam d + sigma / lam, lam d - sigma / lam, 2 w...); torq = (A_u, g_u) of the end torques.
    b_guess's ends are the boundary b (0 at rest; a moving end's c is the constant sqrt(b / B)).
    Returns (A, b, soc_blocks); the problem's sizes, kappa, J0 and torq come from `fx`."""
    B, ni, nx, kappa, J0, torq = fx.B, fx.ni, fx.nx, fx.kappa, fx.J0, fx.torq
    K = len(s) - 1
    mu = np.maximum(b_guess[1:-1] / B, 1e-6)
    kn = np.arange(ni)
    r3 = 3 * kn
    cone_c = sp.csr_matrix((np.concatenate([-1 / mu, -2 * np.ones(ni), -1 / mu]),
                            (np.concatenate([r3, r3 + 1, r3 + 2]),
                             np.concatenate([kn, 2 * ni + kn, kn]))), shape=(3 * ni, nx))
    b_c = np.stack([mu, np.zeros(ni), -mu], 1).ravel()
    w2, rest = time_weights(s, b_guess)
    sq = np.sqrt(np.maximum(b_guess / B, 1e-6))
    sig = sq[:-1] + sq[1:]
    if rest[0]:
        sig[0] = sq[1]
    if rest[1]:
        sig[-1] = sq[-2]
    lam = np.sqrt(sig / (w2 / sig))
    k = np.arange(K)
    st, en = k[k >= 1], k[k <= K - 2]  # segments with an interior start / end node
    rows = np.concatenate([3 * st, 3 * st + 1, 3 * en, 3 * en + 1, 3 * k, 3 * k + 1])
    cols = np.concatenate([2 * ni + st - 1] * 2 + [2 * ni + en] * 2 + [3 * ni + k] * 2)
    vals = np.concatenate([-1 / lam[st], 1 / lam[st], -1 / lam[en], 1 / lam[en], -lam, -lam])
    cone_t = sp.csr_matrix((vals, (rows, cols)), shape=(3 * K, nx))
    b_t = np.stack([np.zeros(K), np.zeros(K), 2 * np.sqrt(w2 * kappa / J0)], 1).ravel()
    for k, node, moving in ((0, 0, not rest[0]), (K - 1, -1, not rest[1])):
        if moving:  # sigma_k holds the end's constant speed c = sqrt(b_end / B)
            c_end = np.sqrt(b_guess[node] / B)
            b_t[3 * k] += c_end / lam[k]
            b_t[3 * k + 1] -= c_end / lam[k]
    if kappa == 1:
        return sp.vstack([cone_c, cone_t]), np.concatenate([b_c, b_t]), [(3, ni + K)]
    A_u, g_u = torq
    m = A_u.shape[0] // K  # 2 n torques per segment
    e = np.repeat(2 * np.sqrt(w2 * (1 - kappa) / (2 * J0)), m)
    E = -sp.diags(e) @ A_u * B
    order = np.concatenate([np.arange(3 * K).reshape(K, 3), 3 * K + np.arange(m * K).reshape(K, m)],
                           1).ravel()
    A = sp.vstack([cone_t, E]).tocsr()[order]
    bv = np.concatenate([b_t, e * g_u])[order]
    return sp.vstack([cone_c, A]), np.concatenate([b_c, bv]), [(3, ni), (3 + m, K)]


# Clarabel's iterative refinement of each KKT solve, to 1e-13 relative by default, was 40 % of a
# pass's solve at 1000 segments; refined to 1e-10 the answers agree to 1e-9 (measured on
# copp-spline3).  A solve that does not end `optimal` with it is solved again with the suite's own
# settings, then (if `failed`) with Clarabel's own KKT regularisation, 1e-8 instead of the suite's
# 1e-10: near kappa = 1 the energy entries of the cones are ~sqrt(1 - kappa) of the time's, and at
# kappa = 0.999 on arch every pass ended InsufficientProgress at 1e-10, none at 1e-8.
ATTEMPTS = ({"iterative_refinement_reltol": 1e-10, "iterative_refinement_abstol": 1e-10}, {},
            {"static_regularization_constant": 1e-8})


def solve_clarabel(conic: Conic):
    """(raw status, x, objective) of Clarabel on a `Conic`, through ATTEMPTS until `optimal`."""
    cones = [clarabel.ZeroConeT(conic.n_zero), clarabel.NonnegativeConeT(conic.n_nonneg)]
    for dim, count in conic.soc_blocks:
        cones += [clarabel.SecondOrderConeT(dim)] * count
    n = len(conic.q)
    for i, over in enumerate(ATTEMPTS):
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for k, v in {**CLARABEL_SETTINGS, **over}.items():
            setattr(settings, k, v)
        sol = clarabel.DefaultSolver(sp.csc_matrix((n, n)), conic.q, conic.A, conic.b, cones,
                                     settings).solve()
        status = clarabel_status(str(sol.status))
        if status == "optimal" or (i == 1 and status != "failed"):
            break
    return str(sol.status), sol.x, sol.obj_val
