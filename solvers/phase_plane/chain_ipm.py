"""The exact optimum over ra-certified's rows where the greedy pass is not: a compiled primal-dual
interior-point method on the chain of node speeds (numba).

Written in the node variables x_i = s'^2 (u_i = (x_{i+1} - x_i) / (2 ds_i)), every stage row is
alpha x_i + beta x_{i+1} <= rho.  TOPP-RA's greedy forward pass returns the componentwise largest
feasible profile, which is the time-optimal one, when the feasible set is closed under the
componentwise max; a row is closed under it unless alpha > 0 and beta > 0 (a joint velocity inside
a segment, or a limit row whose s'' term is small against its s'^2 term), and there the optimum
can lie below the greedy profile.  The travel time T(x) = sum 2 ds_i / (sqrt x_i + sqrt x_{i+1})
is convex and every row ties two neighbouring nodes, so each Newton system of Mehrotra's
predictor-corrector method (slacks s, multipliers z, s z -> 0) is tridiagonal in x: a few dozen
O(N + rows) steps reach the optimum of the convex problem over the same rows, started from the
greedy profile.  The answer is taken only where every row holds at it, so the certificate is the
rows' own.
"""

from __future__ import annotations

import numba
import numpy as np

from solvers.mehrotra import corrector, to_boundary

START = 1e-3  # the first slacks: at least this share of the row's terms
ZSTART = 10.0  # the first complementarity s z: this times T over the rows
GAP = 1e-10  # stop when the duality gap s . z is below this share of T
ITERATIONS = 100  # predictor-corrector steps, at most (60 the most measured where it converged)
CUTS = 6  # rounds of rows added where the answer breaks one left out, at most
NEAR = 0.1  # rows with more slack than this share of their terms at the greedy profile: left out


@numba.njit(cache=True, error_model="numpy")
def travel_time(x, ds):
    T = 0.0
    for i in range(len(ds)):
        T += 2.0 * ds[i] / (np.sqrt(max(x[i], 0.0)) + np.sqrt(max(x[i + 1], 0.0)))
    return T


@numba.njit(cache=True, error_model="numpy")
def _objective(x, ds, g, d, e):
    """T's gradient g, Hessian diagonal d and off-diagonal e (e[i]: nodes i, i + 1)."""
    g[:], d[:], e[:] = 0.0, 0.0, 0.0
    for i in range(len(ds)):
        p, q = np.sqrt(x[i]), np.sqrt(x[i + 1])
        w, h = p + q, ds[i]
        if p > 0.0:
            g[i] -= h / (w * w * p)
            d[i] += h * (1.0 / (w**3 * p * p) + 0.5 / (w * w * p**3))
        if q > 0.0:
            g[i + 1] -= h / (w * w * q)
            d[i + 1] += h * (1.0 / (w**3 * q * q) + 0.5 / (w * w * q**3))
        if p > 0.0 and q > 0.0:
            e[i] += h / (w**3 * p * q)


@numba.njit(cache=True, error_model="numpy")
def _factor(d, e, lo, hi, c, piv):
    """Thomas' elimination of the tridiagonal matrix (d, e) on nodes lo .. hi - 1 (the free ones):
    its pivots and multipliers, once for both of an iteration's right-hand sides."""
    piv[0] = d[lo]
    c[0] = e[lo] / piv[0]
    for j in range(1, hi - lo):
        piv[j] = d[lo + j] - e[lo + j - 1] * c[j - 1]
        c[j] = e[lo + j] / piv[j]


@numba.njit(cache=True, error_model="numpy")
def _back(c, piv, e, rhs, lo, hi, dx, y):
    """dx[lo:hi] = H^{-1} rhs from _factor's pivots."""
    n = hi - lo
    y[0] = rhs[lo] / piv[0]
    for j in range(1, n):
        y[j] = (rhs[lo + j] - e[lo + j - 1] * y[j - 1]) / piv[j]
    dx[hi - 1] = y[n - 1]
    for j in range(n - 2, -1, -1):
        dx[lo + j] = y[j] - c[j] * dx[lo + j + 1]


@numba.njit(cache=True, error_model="numpy")
def _assemble(x, s, z, stg, al, be, rho, ds, rd, d, e, rp):
    """One pass over the rows: the dual residual rd = grad T + A' z, the Newton matrix
    H + A' Z/S A (d, e), the primal residuals rp = A x + s - rho; returns (the largest row
    excess A x - rho, |rd| over |grad T| at the free nodes)."""
    S = len(ds)
    _objective(x, ds, rd, d, e)
    top = 0.0
    for j in range(1, S):
        top = max(top, abs(rd[j]))
    worst = -np.inf
    for k in range(len(stg)):
        i = stg[k]
        a, b = al[k], be[k]
        v = a * x[i] + b * x[i + 1] - rho[k]
        worst = max(worst, v)
        rp[k] = v + s[k]
        w = z[k] / s[k]
        rd[i] += z[k] * a
        rd[i + 1] += z[k] * b
        d[i] += w * a * a
        d[i + 1] += w * b * b
        e[i] += w * a * b
    stat = 0.0
    for j in range(1, S):
        stat = max(stat, abs(rd[j]))
    return worst, stat / top


@numba.njit(cache=True, error_model="numpy")
def _direction(s, z, rc, rp, stg, al, be, rd, fac, dx, dz, dsl, rhs):
    """The Newton step for the complementarity residual rc (s z - sigma mu):
    (H + A' Z/S A) dx = -rd + A' S^-1 (rc - Z rp), ds = -rp - A dx, dz = S^-1 (-rc - Z ds)."""
    c, piv, e, y = fac
    S = len(rd) - 1
    for j in range(S + 1):
        rhs[j] = -rd[j]
    for k in range(len(stg)):
        f = (rc[k] - z[k] * rp[k]) / s[k]
        rhs[stg[k]] += f * al[k]
        rhs[stg[k] + 1] += f * be[k]
    dx[:] = 0.0
    _back(c, piv, e, rhs, 1, S, dx, y)
    for k in range(len(stg)):
        i = stg[k]
        dsl[k] = -rp[k] - al[k] * dx[i] - be[k] * dx[i + 1]
        dz[k] = (-rc[k] - z[k] * dsl[k]) / s[k]


@numba.njit(cache=True, error_model="numpy")
def barrier_optimum(x0, ds, stg, al, be, rho):
    """Mehrotra's predictor-corrector primal-dual method for min T(x) subject to
    al_k x_i + be_k x_{i+1} <= rho_k (i = stg_k), from x0 (its ends fixed; the rows need not
    hold there): (x, ok, iterations).  ok: the duality gap fell below GAP of T, every row held
    and T's gradient balanced by the rows' to 1e-8."""
    S, m = len(ds), len(stg)
    x = x0.copy()
    s, z = np.empty(m), np.empty(m)
    T0 = travel_time(x0, ds)
    for k in range(m):
        i = stg[k]
        size = abs(rho[k]) + abs(al[k] * x[i]) + abs(be[k] * x[i + 1])
        s[k] = max(rho[k] - al[k] * x[i] - be[k] * x[i + 1], START * size + 1e-300)
        z[k] = ZSTART * T0 / (max(m, 1) * s[k])
    rd, d, e, dx, rhs = np.zeros(S + 1), np.zeros(S + 1), np.zeros(S + 1), np.zeros(S + 1), np.zeros(S + 1)
    c, piv, y = np.empty(S - 1), np.empty(S - 1), np.empty(S - 1)
    fac = (c, piv, e, y)
    rp, dz, dsl, rc = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    for it in range(ITERATIONS):
        worst, stat = _assemble(x, s, z, stg, al, be, rho, ds, rd, d, e, rp)
        gap = 0.0
        for k in range(m):
            gap += s[k] * z[k]
        if gap <= GAP * travel_time(x, ds) and worst <= 0.0 and stat <= 1e-8:
            return x, True, it
        if not np.isfinite(gap):  # diverged: no later step recovers
            return x, False, it
        mu = gap / m
        _factor(d, e, 1, S, c, piv)
        for k in range(m):  # predictor: the affine step
            rc[k] = s[k] * z[k]
        _direction(s, z, rc, rp, stg, al, be, rd, fac, dx, dz, dsl, rhs)
        tp = min(to_boundary(s, dsl, 1.0), to_boundary(x[1:S], dx[1:S], 1.0))
        td = to_boundary(z, dz, 1.0)
        corrector(s, z, dsl, dz, tp, td, mu, rc)
        _direction(s, z, rc, rp, stg, al, be, rd, fac, dx, dz, dsl, rhs)
        tp = min(to_boundary(s, dsl, 0.99), to_boundary(x[1:S], dx[1:S], 0.99))
        td = to_boundary(z, dz, 0.99)
        if not (np.isfinite(tp) and np.isfinite(td)):
            return x, False, it
        for j in range(1, S):
            x[j] += tp * dx[j]
        for k in range(m):
            s[k] += tp * dsl[k]
            z[k] += td * dz[k]
    return x, False, ITERATIONS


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


def greedy_is_exact(x: np.ndarray, al, be, rho) -> bool:
    """No row outside the lattice binds at the greedy profile x (then x is the optimum)."""
    tight = _slack(x, al, be, rho) <= 1e-9 * _size(x, al, be, rho)
    return not np.any(not_a_lattice(al, be) & tight)


def polish(x: np.ndarray, ds: np.ndarray, al, be, rho,
           near: float | None = NEAR) -> tuple[np.ndarray | None, int, bool]:
    """The convex optimum over the rows, from the greedy profile x, the steps it took and whether
    the method converged; None where the greedy profile stops inside the path, the method does not
    converge, or its answer is no better.  The rows far from binding at x (slack above NEAR of
    their size; `near`, None: none) are left out, then checked at its answer: those it breaks,
    and those near it, join and it runs again (CUTS)."""
    al, be = al.copy(), be.copy()
    al[0, be[0] == 0], be[-1, al[-1] == 0] = 0.0, 0.0  # rows on a fixed end node alone: constants
    on = (al != 0) | (be != 0)
    if len(ds) < 2 or not np.all(x[1:-1] > 1e-9 * x.max()):  # a stop inside the path (a cusp): T's
        return None, 0, True  # derivatives are not finite there, and the greedy profile stands
    keep = on if near is None else on & (_slack(x, al, be, rho) < near * _size(x, al, be, rho))
    total, start = 0, x
    for _ in range(CUTS):
        stg = np.ascontiguousarray(np.nonzero(keep)[0])  # a view of nonzero's rows: strided
        y, ok, steps = barrier_optimum(start, ds, stg, al[keep], be[keep], rho[keep])
        total += steps
        if not ok:
            return None, total, False
        slack = _slack(y, al, be, rho)
        if np.all(slack[on] >= 0.0):
            break
        if near is None:  # every row was in: nothing to cut in
            return None, total, False
        # cutting planes: the rows left out that the answer breaks, and those near it, join;
        # the next run starts from this answer (the method needs no feasible start)
        keep, start = keep | (on & (slack < near * _size(y, al, be, rho))), y
    else:
        return None, total, False
    if not travel_time(y, ds) < travel_time(x, ds):
        return None, total, True
    return y, total, True


def _size(x, al, be, rho):
    """A row's scale in the stage's own terms, |rho| + |p x_i| + |q u_i| (p = alpha + beta,
    q u_i = beta (x_{i+1} - x_i)): alpha x_i and beta x_{i+1} alone are ~1 / ds larger and cancel."""
    return np.abs(rho) + np.abs((al + be) * x[:-1, None]) + np.abs(be * np.diff(x)[:, None])


def _slack(x, al, be, rho):
    return rho - al * x[:-1, None] - be * x[1:, None]


@numba.njit(cache=True, error_model="numpy")
def worst_excess(x, P, Q, R, ds):
    """The largest (P x_i + Q u_i - R) / (|P x_i| + |Q u_i| + |R|) over every stage row at the
    profile x (u_i = (x_{i+1} - x_i) / (2 ds_i)): <= 0 where every row holds."""
    worst = -np.inf
    for i in range(P.shape[0]):
        u = (x[i + 1] - x[i]) / (2.0 * ds[i])
        for j in range(P.shape[1]):
            a, b = P[i, j] * x[i], Q[i, j] * u
            size = abs(a) + abs(b) + abs(R[i, j])
            if size > 0.0:
                worst = max(worst, (a + b - R[i, j]) / size)
    return worst


def warm_up() -> None:
    """Compile the kernels on a three-segment chain (the forkserver's compile-ahead run): the
    sweep's rows call them only where the greedy pass is not exact, too late for its warm-up."""
    x, ds = np.array([0.0, 1.0, 1.0, 0.0]), np.full(3, 1.0 / 3.0)
    barrier_optimum(x, ds, np.array([1], np.int64), np.array([0.5]), np.array([0.5]),
                    np.array([0.9]))
    worst_excess(x, np.ones((3, 2)), np.ones((3, 2)), np.ones((3, 2)), ds)
