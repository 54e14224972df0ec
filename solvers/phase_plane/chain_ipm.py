"""The exact optimum over ra-certified's rows where the greedy pass is not: a compiled barrier
method on the chain of node speeds (numba).

Written in the node variables x_i = s'^2 (u_i = (x_{i+1} - x_i) / (2 ds_i)), every stage row is
alpha x_i + beta x_{i+1} <= rho.  TOPP-RA's greedy forward pass returns the componentwise largest
feasible profile, which is the time-optimal one, when the feasible set is closed under the
componentwise max; a row is closed under it unless alpha > 0 and beta > 0 (a joint velocity inside
a segment, or a limit row whose s'' term is small against its s'^2 term), and there the optimum
can lie below the greedy profile.  The travel time T(x) = sum 2 ds_i / (sqrt x_i + sqrt x_{i+1})
is convex and every row ties two neighbouring nodes, so Newton's method on T + mu * (-sum log
slack) has a tridiagonal system: a few dozen O(N m) steps reach the optimum of the convex problem
over the same rows, started from the greedy profile pulled strictly inside.  Its answer keeps every
row strictly (a barrier point), so the certificate is the rows' own.
"""

from __future__ import annotations

import numba
import numpy as np

SHRINK = (1e-3, 1e-2, 1e-1)  # the greedy profile times 1 - this: a strictly feasible start
MU_DROP = 8.0  # the barrier weight's fall per outer step
MU0 = 1e-3  # the first barrier weight: this share of T over the rows
GAP = 1e-9  # stop when the barrier's duality gap m mu is below this share of T
NEWTON = 60  # Newton steps per barrier weight, at most
NEAR = 0.1  # rows with more slack than this share of their terms at the greedy profile: left out


@numba.njit(cache=True)
def travel_time(x, ds):
    T = 0.0
    for i in range(len(ds)):
        T += 2.0 * ds[i] / (np.sqrt(max(x[i], 0.0)) + np.sqrt(max(x[i + 1], 0.0)))
    return T


@numba.njit(cache=True)
def _merit_change(x, step, ds, A, B, R, mu):
    """(T + mu barrier)(x + step) - (T + mu barrier)(x), over mu, term by term (a difference
    of the sums would drown in their rounding at small mu); inf outside the rows."""
    S, m = A.shape
    F = 0.0
    for i in range(S):
        a0, b0 = max(x[i], 0.0), max(x[i + 1], 0.0)
        a1, b1 = max(x[i] + step[i], 0.0), max(x[i + 1] + step[i + 1], 0.0)
        F += 2.0 * ds[i] * (1.0 / (np.sqrt(a1) + np.sqrt(b1)) - 1.0 / (np.sqrt(a0) + np.sqrt(b0)))
    F /= mu
    for i in range(S):
        for k in range(m):
            a, b = A[i, k], B[i, k]
            if a == 0.0 and b == 0.0:
                continue
            s0 = R[i, k] - a * x[i] - b * x[i + 1]
            s1 = s0 - a * step[i] - b * step[i + 1]
            if s1 <= 0.0:
                return np.inf
            F -= np.log1p((s1 - s0) / s0)
    return F


@numba.njit(cache=True)
def _newton_system(x, ds, A, B, R, mu, g, d, e):
    """Gradient g, Hessian diagonal d and off-diagonal e (e[i]: nodes i, i + 1) over all nodes."""
    S, m = A.shape
    g[:], d[:], e[:] = 0.0, 0.0, 0.0
    for i in range(S):
        p, q = np.sqrt(x[i]), np.sqrt(x[i + 1])
        w = p + q
        h = ds[i]
        if p > 0.0:
            g[i] -= h / (w * w * p)
            d[i] += h * (1.0 / (w**3 * p * p) + 0.5 / (w * w * p**3))
        if q > 0.0:
            g[i + 1] -= h / (w * w * q)
            d[i + 1] += h * (1.0 / (w**3 * q * q) + 0.5 / (w * w * q**3))
        if p > 0.0 and q > 0.0:
            e[i] += h / (w**3 * p * q)
        for k in range(m):
            a, b = A[i, k], B[i, k]
            if a == 0.0 and b == 0.0:
                continue
            s = R[i, k] - a * x[i] - b * x[i + 1]
            r = mu / s
            g[i] += r * a
            g[i + 1] += r * b
            r /= s
            d[i] += r * a * a
            d[i + 1] += r * b * b
            e[i] += r * a * b


@numba.njit(cache=True)
def _tridiagonal(d, e, g, lo, hi, dx):
    """dx[lo:hi] = -H^{-1} g on nodes lo .. hi - 1 (the free ones), Thomas' algorithm."""
    n = hi - lo
    c, y = np.empty(n), np.empty(n)
    piv = d[lo]
    c[0], y[0] = e[lo] / piv, -g[lo] / piv
    for j in range(1, n):
        piv = d[lo + j] - e[lo + j - 1] * c[j - 1]
        c[j] = e[lo + j] / piv
        y[j] = (-g[lo + j] - e[lo + j - 1] * y[j - 1]) / piv
    dx[hi - 1] = y[n - 1]
    for j in range(n - 2, -1, -1):
        dx[lo + j] = y[j] - c[j] * dx[lo + j + 1]


@numba.njit(cache=True)
def _max_step(x, dx, A, B, R):
    """The largest step in (0, 1] along dx that keeps 1 % of every row's slack."""
    S, m = A.shape
    t = 1.0
    for i in range(S):
        for k in range(m):
            a, b = A[i, k], B[i, k]
            if a == 0.0 and b == 0.0:
                continue
            v = a * dx[i] + b * dx[i + 1]
            if v > 0.0:
                t = min(t, 0.99 * (R[i, k] - a * x[i] - b * x[i + 1]) / v)
    return t


@numba.njit(cache=True)
def barrier_optimum(x0, ds, A, B, R):
    """The barrier path from the strictly feasible x0 (its two ends fixed) to the optimum of
    min T(x) subject to A x_i + B x_{i+1} <= R: (x, ok).  ok is False if a Newton system broke
    down (the caller keeps its own answer)."""
    S, m = A.shape
    nrows = 0
    for i in range(S):
        for k in range(m):
            if A[i, k] != 0.0 or B[i, k] != 0.0:
                nrows += 1
    x = x0.copy()
    g, d, e, dx = np.zeros(S + 1), np.zeros(S + 1), np.zeros(S + 1), np.zeros(S + 1)
    T = travel_time(x, ds)
    mu = MU0 * T / max(nrows, 1)
    steps = 0
    while True:
        for _ in range(NEWTON):
            steps += 1
            _newton_system(x, ds, A, B, R, mu, g, d, e)
            _tridiagonal(d, e, g, 1, S, dx)
            dec = 0.0
            for j in range(1, S):
                dec -= g[j] * dx[j]
            if not np.isfinite(dec) or dec < 0.0:
                return x, False, steps
            lam = np.sqrt(dec / mu)  # the Newton decrement of T / mu + barrier
            if lam <= 1e-4:
                break
            t = _max_step(x, dx, A, B, R)
            if lam > 0.25:  # outside Newton's quadratic region: backtrack (Armijo)
                while t > 1e-10 and _merit_change(x, t * dx, ds, A, B, R, mu) > -0.25 * t * lam**2:
                    t *= 0.5
                if t <= 1e-10:
                    break
            x += t * dx
        if nrows * mu <= GAP * T:
            return x, True, steps
        mu /= MU_DROP


def node_rows(P: np.ndarray, Q: np.ndarray, R: np.ndarray, ds: np.ndarray, X: np.ndarray):
    """The stage rows P x + Q u <= R in node variables (alpha on x_i, beta on x_{i+1}, rho), the
    nodes' speed caps X (x_i <= X_i) appended as two more rows a stage."""
    g = 2.0 * ds[:, None]
    N = len(ds)
    al = np.concatenate([P - Q / g, np.ones((N, 1)), np.zeros((N, 1))], axis=1)
    be = np.concatenate([Q / g, np.zeros((N, 1)), np.ones((N, 1))], axis=1)
    rho = np.concatenate([R, X[:-1, None], X[1:, None]], axis=1)
    return al, be, rho


def not_a_lattice(al: np.ndarray, be: np.ndarray) -> np.ndarray:
    """The rows whose feasible set is not closed under the componentwise max: alpha, beta > 0."""
    tol = 1e-12 * (np.abs(al) + np.abs(be))
    return (al > tol) & (be > tol)


def polish(x: np.ndarray, ds: np.ndarray, al, be, rho) -> tuple[np.ndarray | None, int]:
    """The convex optimum over the rows, from the greedy profile x, and the Newton steps it took;
    None where no start strictly inside the rows is found or the result is no better.  The rows
    far from binding at x (slack above NEAR of their size) are left out of the barrier, then
    checked at its answer: if one broke, the barrier runs again with every row."""
    al, be = al.copy(), be.copy()
    al[0, be[0] == 0], be[-1, al[-1] == 0] = 0.0, 0.0  # rows on a fixed end node alone: constants
    on = (al != 0) | (be != 0)
    for shrink in SHRINK:
        x0 = x * (1.0 - shrink)
        x0[0], x0[-1] = x[0], x[-1]
        if np.all(x0[1:-1] > 0) and np.all(_slack(x0, al, be, rho)[on] > 0):
            break
    else:
        return None, 0
    size = np.abs(rho) + np.abs(al * x[:-1, None]) + np.abs(be * x[1:, None])
    near = on & (_slack(x, al, be, rho) < NEAR * size)
    total = 0
    for keep in (near, on):
        y, ok, steps = barrier_optimum(x0, ds, np.where(keep, al, 0.0), np.where(keep, be, 0.0),
                                       rho)
        total += steps
        if ok and np.all(_slack(y, al, be, rho)[on] >= 0.0):
            break
    else:
        return None, total
    if not travel_time(y, ds) < travel_time(x, ds):
        return None, total
    return y, total


def _slack(x, al, be, rho):
    return rho - al * x[:-1, None] - be * x[1:, None]
