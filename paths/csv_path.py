"""User paths from CSV: a spline through the rows, cubic (C2, the default) or quintic (C4).

Header x,y,z (metres) for a Cartesian path, or q1,...,qn (rad) for a joint-space one; either may
add an s column (the parameter of each row; chord length when absent).

The quintic interpolant is scipy's make_interp_spline(k=5), the one paths.copp_spline.QuinticPath
uses, with p'' = p''' = 0 at both ends instead of QuinticPath's p' = p'' = 0: the natural cubic's
p'' = 0 and one more, so that, like the cubic, it is exact on rows along a straight line (a line
meets both end conditions, and the interpolant of a polynomial of degree <= 5 that meets them is
that polynomial; QuinticPath's p' = 0 would stop the line at its ends).  Only the quintic may
carry jerk limits (`c3`): the cubic's p''' jumps at every row.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline, make_interp_spline

from paths.base import GeometricPath, spline_pieces
from paths.resolution import NOISE_SHARE, check_near_repeats, file_quanta, noise_ratio, quantum, smooth_points
from paths.textfile import InputFileError, read_text

MAX_COORD = 1e3  # metres: any robot cell; larger values only overflow the kinematics
INTERPS = ("cubic", "quintic")


class PathFileError(InputFileError):
    pass


class SplinePath(GeometricPath):
    """Natural cubic spline through points (Cartesian, or joint vectors with space="joint"),
    parameter normalised to [0, 1]; interp="quintic": the quintic spline (module docstring)."""

    def __init__(self, name: str, points: np.ndarray, s: np.ndarray | None = None,
                 space: str = "cartesian", interp: str = "cubic"):
        if interp not in INTERPS:
            raise ValueError(f"interp must be one of {', '.join(INTERPS)}, got {interp!r}")
        self.space, self.interp = space, interp
        self.c3 = interp == "quintic"
        points = np.asarray(points, float)
        if s is None:
            chord = np.linalg.norm(np.diff(points, axis=0), axis=1)
            s = np.concatenate([[0.0], np.cumsum(chord)])
        s = np.asarray(s, float)
        s = (s - s[0]) / (s[-1] - s[0])
        self.name, self.points, self.knots = name, points, s
        # natural end conditions: p'' = 0 at both ends, so the path adds no centripetal load at rest
        if interp == "cubic":
            self._sp = CubicSpline(s, points, bc_type="natural")
        else:
            z = np.zeros(points.shape[1])
            self._sp = make_interp_spline(s, points, k=5, bc_type=([(2, z), (3, z)], [(2, z), (3, z)]))

    def evaluate(self, s):
        s = np.clip(np.asarray(s, float), 0, 1)
        return self._sp(s), self._sp(s, 1), self._sp(s, 2)

    def pieces(self):
        return spline_pieces(self._sp)

    def third(self, s):
        """The cubic's: piecewise constant, jumping at every knot (only C2, `c3` False), so a
        problem on it cannot state jerk limits; the quintic's: continuous (C4)."""
        return self._sp(np.clip(np.asarray(s, float), 0, 1), 3)


def _columns(filename: Path, first: list[str], header: list[str]):
    """The header's meaning: (coordinate names, space, unit, columns read, their indices)."""
    joint = [h for h in header if h.startswith("q")]
    if joint and not {"x", "y", "z"} & set(header):
        n = len(joint)
        names = [f"q{i}" for i in range(1, n + 1)]
        if sorted(joint, key=lambda h: (len(h), h)) != names:
            raise PathFileError(f"{filename}: line 1: joint columns {','.join(joint)} must be "
                                f"q1..q{n}, each once")
        space, unit = "joint", "rad"
    else:
        names, space, unit = ["x", "y", "z"], "cartesian", "m"
        missing = [c for c in names if c not in header]
        if missing:
            raise PathFileError(
                f"{filename}: line 1: header {','.join(first)!r} lacks column(s) {', '.join(missing)}"
                " (expected x,y,z or q1,...,qn, and optionally s)")
    unknown = [h for h in header if h not in names and h != "s"]
    if unknown or len(set(header)) != len(header):
        raise PathFileError(f"{filename}: line 1: unexpected or repeated column(s) "
                            f"{', '.join(unknown) or 'in ' + ','.join(first)}")
    cols = names + (["s"] if "s" in header else [])
    idx = [header.index(c) for c in cols]
    return names, space, unit, cols, idx


def read_path_csv(filename: str | Path, smooth: float | None = None,
                  interp: str = "cubic") -> SplinePath:
    """The spline (`interp`: INTERPS) through a CSV's rows; `smooth` (the rows' unit): move them onto
    a smoothing spline within that rms distance rather than refuse too coarse digits."""
    filename = Path(filename)
    try:
        text = read_text(filename)
    except InputFileError as e:
        raise PathFileError(str(e)) from None
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise PathFileError(f"{filename}: line 1: empty file, expected a header x,y,z[,s] or q1,...,qn[,s]")
    header = [h.strip().lower() for h in rows[0]]
    names, space, unit, cols, idx = _columns(filename, rows[0], header)
    data, lines, quanta = [], [], []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        vals = []
        for c, i in zip(cols, idx, strict=True):
            if i >= len(row):
                raise PathFileError(f"{filename}: line {lineno}: missing value for column {c}")
            try:
                v = float(row[i])
            except ValueError:
                raise PathFileError(
                    f"{filename}: line {lineno}: column {c} is not a number: {row[i]!r}") from None
            if not math.isfinite(v):
                raise PathFileError(f"{filename}: line {lineno}: column {c} is {row[i].strip()}")
            if c != "s" and abs(v) > MAX_COORD:
                raise PathFileError(f"{filename}: line {lineno}: column {c} = {row[i].strip()} {unit} "
                                    f"is out of range (|{c}| <= {MAX_COORD:g} {unit})")
            vals.append(v)
        if extra := [c for c in row[len(header):] if c.strip()]:  # trailing empty fields: fine
            raise PathFileError(f"{filename}: line {lineno}: {len(row)} fields for the "
                                f"{len(header)} columns of the header ({extra[0].strip()!r} extra)")
        data.append(vals)
        lines.append(lineno)
        quanta.append([quantum(row[i]) for i in idx[: len(names)]])
    if len(data) < 4:
        raise PathFileError(f"{filename}: {len(data)} data row(s); a path needs at least 4")
    arr = np.array(data)
    pts = arr[:, : len(names)]
    for k in range(1, len(pts)):
        if np.allclose(pts[k], pts[k - 1], rtol=0, atol=1e-12):
            raise PathFileError(
                f"{filename}: line {lines[k]}: point repeats the previous row (line {lines[k - 1]})")
    s = None
    if "s" in cols:
        s = arr[:, -1]
        if not math.isfinite(s[-1] - s[0]):
            raise PathFileError(f"{filename}: column s spans more than a float can hold")
        for k in range(1, len(s)):
            if not s[k] > s[k - 1]:
                raise PathFileError(f"{filename}: line {lines[k]}: s must increase strictly")
    given = pts
    pts = _checked_rows(filename, pts, s, quanta=np.array(quanta), lines=lines, unit=unit,
                        smooth=smooth)
    path = SplinePath(filename.stem, pts, s, space=space, interp=interp)
    path.source_lines = lines
    path.source = str(filename)
    path.smoothing = None if smooth is None else moved(given, pts, smooth, unit, lines)
    return path


# a smoothing tolerance above this share of the path's length may give another path, not the
# same one without its rounding noise: said in a warning (`moved`)
SMOOTH_SHARE = 0.01


def moved(given: np.ndarray, smoothed: np.ndarray, tol: float, unit: str, lines: list[int]) -> dict:
    """How far smoothing moved the rows: the root mean square and the largest distance (with its
    line), the path's length (of the given rows' polygon), and a warning when `tol` exceeds
    SMOOTH_SHARE of that length (None otherwise)."""
    d = np.linalg.norm(smoothed - given, axis=1)
    length = float(np.linalg.norm(np.diff(given, axis=0), axis=1).sum())
    k = int(np.argmax(d))
    out = {"tol": tol, "rms": float(np.sqrt(np.mean(d**2))), "max": float(d[k]),
           "line": lines[k], "length": length, "unit": unit, "warning": None}
    out["report"] = (f"--smooth {tol:g}: the rows moved {out['rms']:.3g} {unit} (root mean square), "
                     f"{out['max']:.3g} {unit} at most (line {lines[k]}), on a path {length:.3g} "
                     f"{unit} long")
    if tol > SMOOTH_SHARE * length:
        out["warning"] = (f"--smooth {tol:g} exceeds {SMOOTH_SHARE:.0%} of the path's length "
                          f"({length:.3g} {unit}): the smoothed rows may trace another path "
                          f"(moved up to {out['max']:.3g} {unit}); give TOL near the rows' "
                          "rounding quantum")
    return out


def _checked_rows(filename, pts, s, *, quanta, lines, unit, smooth):
    """The rows, refused if one nearly repeats the previous one or if their digits are too coarse
    for their spacing (paths/resolution.py) -- or, with `smooth`, moved onto a smoothing spline."""
    k = check_near_repeats(pts)
    if k is not None:
        raise PathFileError(f"{filename}: line {lines[k]}: point is "
                            f"{np.linalg.norm(pts[k] - pts[k - 1]):.3g} {unit} from the previous row "
                            f"(line {lines[k - 1]}), a near repeat whose direction is noise; remove it")
    if smooth is not None:
        return smooth_points(pts, s, smooth)
    ratio = noise_ratio(pts, s, quanta)
    if ratio > NOISE_SHARE:
        step = float(np.median(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        raise PathFileError(
            f"{filename}: rows written to {np.median(file_quanta(quanta)):.3g} {unit} are too "
            f"coarse for their spacing ({step:.3g} {unit}): rounding alone makes {ratio:.3g}x the "
            f"curve's own curvature energy (limit {NOISE_SHARE:g}x), so the spline through them is "
            "noise; give more digits or fewer rows, or smooth them (--smooth)")
    return pts


def write_path_csv(filename, points: np.ndarray, s: np.ndarray | None = None,
                   space: str = "cartesian") -> None:
    points = np.asarray(points)
    names = ["x", "y", "z"] if space == "cartesian" else [f"q{i + 1}" for i in range(points.shape[1])]
    with open(filename, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names + (["s"] if s is not None else []))
        for i, p in enumerate(np.asarray(points)):
            w.writerow([f"{v:.12f}" for v in p] + ([f"{s[i]:.12f}"] if s is not None else []))
