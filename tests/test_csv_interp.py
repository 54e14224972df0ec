"""A user's CSV path with jerk limits: `--interp quintic` (scipy's make_interp_spline(k=5)), exact on
collinear rows, refused with a one-line pointer to it when jerk limits meet the default cubic."""

import json

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

from bench.cli import main
from paths.csv_path import SplinePath, read_path_csv, write_path_csv
from paths.stress import ProfilePath

Q0 = np.array([0.1, -0.4, 0.25, 0.0, 1.2, -0.7, 0.3])
Q1 = np.array([0.9, 0.2, -0.35, 0.5, 0.6, -0.1, 1.1])


def _line_rows(n: int, uneven: bool = True) -> np.ndarray:
    """n collinear rows from Q0 to Q1, unevenly spaced (the chord-length parameter follows)."""
    u = np.linspace(0.0, 1.0, n)
    if uneven:
        u = u + 0.3 * np.sin(np.pi * u) * np.diff(u).min()  # still strictly increasing, 0 and 1 kept
    return Q0 + np.outer(u, Q1 - Q0)


def _write_exact(f, rows):
    """The rows at full precision: write_path_csv rounds to 1e-12, and three derivatives through
    rows 0.1 apart amplify that rounding ~1e3-fold (7e-9 in q''')."""
    with open(f, "w") as fh:
        fh.write(",".join(f"q{i + 1}" for i in range(rows.shape[1])) + "\n")
        fh.writelines(",".join(repr(float(v)) for v in r) + "\n" for r in rows)


def test_a_quintic_csv_through_collinear_rows_is_the_straight_line(tmp_path):
    """The quintic spline reproduces a line: q', q'' and q''' of the built-in straight line
    (q0 + (q1 - q0) s, its derivatives exact) to 1e-9 over the whole path."""
    f = tmp_path / "line.csv"
    _write_exact(f, _line_rows(11))
    path = read_path_csv(f, interp="quintic")
    line = ProfilePath("line", Q0, [(Q1 - Q0, [1.0, 0.0])])
    s = np.linspace(0.0, 1.0, 2001)
    for got, want in zip(path.evaluate(s), line.evaluate(s), strict=True):
        assert np.max(np.abs(got - want)) <= 1e-9
    assert np.max(np.abs(path.third(s) - line.third(s))) <= 1e-9
    assert path.c3 and not read_path_csv(f).c3  # only the quintic may carry jerk limits


def test_the_quintic_is_scipys_k5_spline_with_its_end_conditions():
    """Not collinear rows: the interpolant is make_interp_spline(k=5) itself, through every row,
    with p'' = p''' = 0 at both ends, and its p''' continuous (it jumps at every row for the cubic)."""
    rng = np.random.default_rng(4)
    pts = rng.uniform(-1, 1, (9, 3))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    s /= s[-1]
    path = SplinePath("q", pts, space="joint", interp="quintic")
    z = np.zeros(3)
    ref = make_interp_spline(s, pts, k=5, bc_type=([(2, z), (3, z)], [(2, z), (3, z)]))
    x = np.linspace(0, 1, 777)
    assert np.allclose(path(x), ref(x), atol=1e-12) and np.allclose(path(s), pts, atol=1e-12)
    for end in (0.0, 1.0):
        assert np.allclose(path.evaluate(np.array([end]))[2], 0, atol=1e-9)
        assert np.allclose(path.third(np.array([end])), 0, atol=1e-8)
    eps = 1e-7
    for knot in s[1:-1]:
        left, right = path.third(np.array([knot - eps])), path.third(np.array([knot + eps]))
        assert np.max(np.abs(left - right)) < 1e-4 * np.max(np.abs(path.third(x)))
    cubic = SplinePath("q", pts, space="joint")
    jumps = [np.max(np.abs(cubic.third(np.array([k - eps])) - cubic.third(np.array([k + eps]))))
             for k in s[1:-1]]
    assert min(jumps) > 1e-3


def _solve(capsys, *argv):
    code = main(["solve", "--json", *argv])
    out = capsys.readouterr()
    return code, (json.loads(out.out) if code == 0 else out.err)


def test_jerk_limits_on_a_default_csv_name_the_interp_option(tmp_path, capsys):
    f = tmp_path / "line.csv"
    write_path_csv(f, _line_rows(11), space="joint")
    base = ["--robot", "kinematic", "--path-csv", str(f), "--vmax", "1.1", "--amax", "2.7",
            "--jmax", "9.5", "--solver", "socp3-clarabel", "--grid", "40"]
    for extra in ([], ["--interp", "cubic"]):
        code, err = _solve(capsys, *base, *extra)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and "--interp quintic" in lines[0], err
    code, row = _solve(capsys, *base, "--interp", "quintic")
    assert code == 0 and row["status"] == "optimal" and row["feasible"], row
    assert row["max_jerk_ratio"] <= 1 + 1e-3
    assert main(["solve", "--fixture", "arch", "--solver", "toppra", "--interp", "quintic"]) == 2
    assert "--interp applies to a --path-csv" in capsys.readouterr().err


@pytest.mark.parametrize("interp", ["cubic", "quintic"])
def test_smooth_works_with_either_interpolation(tmp_path, interp):
    """--smooth moves the rows onto a smoothing spline first; the interpolant then goes through
    the moved rows, and the quintic's third derivative stays continuous."""
    s = np.linspace(0, 1, 400)
    pts = np.stack([np.sin(2 * s), 0.5 * s**2, np.cos(s)], 1)
    f = tmp_path / "coarse.csv"
    with open(f, "w") as fh:
        fh.write("q1,q2,q3\n")
        for p in pts:
            fh.write(",".join(f"{v:.4f}" for v in p) + "\n")
    with pytest.raises(ValueError, match="too coarse"):
        read_path_csv(f, interp=interp)
    path = read_path_csv(f, smooth=1e-4, interp=interp)
    assert path.interp == interp and path.c3 == (interp == "quintic")
    assert np.sqrt(np.mean(np.sum((path(path.knots) - pts) ** 2, 1))) <= 2e-4


def test_the_overshoot_the_docs_quote():
    """docs/third_order.md (and docs/figures/quintic_overshoot.py): on a step given by six rows
    the quintic overshoots more than the cubic, by the figures the page states."""
    rows, s = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0]), np.linspace(0, 1, 6)
    x = np.linspace(0, 1, 20001)
    over = {k: SplinePath("step", rows[:, None], s=s, space="joint", interp=k)(x)[:, 0].max() - 1
            for k in ("cubic", "quintic")}
    assert over["cubic"] == pytest.approx(0.1092, abs=1e-4)
    assert over["quintic"] == pytest.approx(0.1257, abs=1e-4)
