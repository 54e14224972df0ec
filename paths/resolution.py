"""Rows whose resolution makes the spline through them noise, found before anything is solved.

A cubic spline through rows rounded to a quantum q has second derivatives ~ q / h^2 from the
rounding alone (h the row spacing): a path sampled every 30 um and written to 1 um has a spline
whose curvature is mostly noise, and its time-optimal motion came out 35-1000x slower than the
exact curve's.  The test compares two curvature energies, E = integral |p''(s)|^2 ds, on the
file's own knots:
- E_noise, the energy of the spline through rounding noise alone: each value replaced by a draw
  uniform in +-q_i/2, q_i the quantum its digits state (0.123456 -> 1e-6; fixed seed, so the
  verdict is reproducible);
- E_ref = max(E, L^2), the spline's own energy, floored at that of a curve bending once per
  path length L (a straight line has E = 0 and must not be refused for rounding it cannot feel).
E_noise > NOISE_SHARE * E_ref means the digits cannot carry the curvature: refused, or smoothed
on request (`smooth_points`); files of fewer than MIN_ROWS rows are knots placed by hand and
are taken as written.  Measured on the arch sampled densely: 50-100000 rows at 12 digits
give E_noise / E_ref <= 2e-3; rounded to 1 um, 300 rows give 0.135, 1000 rows 2.0, 10^4 rows 3.6.
A row almost repeating the previous one (a step below NEAR_REPEAT of the median step) is refused
too: its direction is noise, and a 1e-11 m offset changed the answer 21 %.
"""

from __future__ import annotations

from decimal import Decimal, InvalidOperation

import numpy as np
from scipy.interpolate import CubicSpline, splev, splprep

NOISE_SHARE = 0.1
MIN_ROWS = 100  # fewer rows are hand-placed knots, each meant as written: not judged for rounding
NEAR_REPEAT = 1e-3


def quantum(text: str) -> float:
    """The resolution a number's digits state: 10^(exponent of its last digit)."""
    try:
        exp = Decimal(text.strip()).as_tuple().exponent
    except InvalidOperation:
        return 0.0
    return 10.0 ** exp if isinstance(exp, int) else 0.0


def curvature_energy(s: np.ndarray, points: np.ndarray) -> float:
    """Integral of |p''|^2 over s for the natural cubic spline through the rows (exact: p'' is
    linear on each interval)."""
    d2 = CubicSpline(s, points, bc_type="natural")(s, 2)
    a, b, h = d2[:-1], d2[1:], np.diff(s)
    return float((h[:, None] * (a * a + a * b + b * b)).sum() / 3)


def knots(points: np.ndarray, s: np.ndarray | None) -> np.ndarray:
    """The spline's parameter at the rows, as SplinePath sets it (chord length when s is None)."""
    if s is None:
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    s = np.asarray(s, float)
    return (s - s[0]) / (s[-1] - s[0])


def file_quanta(quanta: np.ndarray) -> np.ndarray:
    """Each value's quantum, capped at its column's median over values with a fractional part:
    "-0.4" among values written "0.123456" was rounded like them (a writer that drops trailing
    zeros, %g, wrote it so), not to 0.1, and "0" not to 1; a value finer than the median keeps its
    own (6 significant digits of 1.23456e-05 are 1e-10)."""
    quanta = np.asarray(quanta, float).copy()
    for j in range(quanta.shape[1]):
        col = quanta[:, j]
        frac = col[(col > 0) & (col < 1)]
        if frac.size:
            quanta[:, j] = np.minimum(col, np.median(frac))
    return quanta


def check_near_repeats(points: np.ndarray) -> int | None:
    """The index of the first row (>= 1) that almost repeats the previous one, or None."""
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    bad = np.flatnonzero(step < NEAR_REPEAT * np.median(step))
    return int(bad[0]) + 1 if bad.size else None


def noise_ratio(points: np.ndarray, s: np.ndarray | None, quanta: np.ndarray) -> float:
    """E_noise / E_ref (module docstring): > NOISE_SHARE, the rows' digits make the curve noise."""
    if len(points) < MIN_ROWS:
        return 0.0
    u = knots(points, s)
    rng = np.random.default_rng(0)
    e_noise = curvature_energy(u, rng.uniform(-0.5, 0.5, points.shape) * file_quanta(quanta))
    length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    return e_noise / max(curvature_energy(u, points), length**2, 1e-300)


def smooth_points(points: np.ndarray, s: np.ndarray | None, tol: float) -> np.ndarray:
    """The rows moved onto a smoothing spline (FITPACK splprep) whose root-mean-square distance
    to them is at most `tol` (same unit as the rows); the spline is then built through these."""
    u = knots(points, s)
    tck, _ = splprep(points.T, u=u, s=len(points) * tol**2, k=3)
    return np.array(splev(u, tck)).T
