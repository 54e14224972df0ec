"""The figures of a sweep's report hold what the results table says, checked against the table
itself and not against a second copy of the code that builds them: in each Pareto plot every row
with a time is one point, at its compute time and its gap to the reference (or, past the scale or
without a gap, in the band at the top with a label); one colour per solver that no other solver
shares, one marker per parameter set; the plotly dict and the PNG draw the specification's points;
report.md and report.html show the same figures; the hand-made subplot grid is make_subplots'."""

import base64
import math
import re

import numpy as np
import plotly.graph_objects as go
import pytest
from plotly.subplots import make_subplots
from report_run import small_run

from bench.report import html_page as H
from bench.report import render_plotly, render_png, sweep_figures
from bench.report.common import plt, solver_styles
from bench.report.figures import SYMLOG_LIN
from bench.report.sweep_html import heat_rows
from bench.report.sweep_report import _load, best_profiles
from solvers import REGISTRY

CAP_PCT = 1000.0  # the scale's documented end: a gap past 10x the reference is off scale


def _decode(v):
    dt = {"f8": "<f8", "f4": "<f4", "i1": "i1", "i2": "<i2", "i4": "<i4", "u1": "u1"}[v["dtype"]]
    return np.frombuffer(base64.b64decode(v["bdata"]), dtype=dt)


def _plain(obj):
    """JSON-like values with every array (typed-array dict, numpy, tuple) as a list of floats."""
    if isinstance(obj, dict) and set(obj) >= {"dtype", "bdata"}:
        return [float(x) for x in _decode(obj)]
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [_plain(v) for v in obj]
    return obj.item() if isinstance(obj, np.generic) else obj


def _diff(a, b, where="fig") -> list[str]:
    """Where two plain figures differ (floats to 1e-12 relative: the subplot domains are sums)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}.{k}: only in one" for k in set(a) ^ set(b)]
        return out + [d for k in set(a) & set(b) for d in _diff(a[k], b[k], f"{where}.{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} != {len(b)} items"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in _diff(x, y, f"{where}[{i}]")]
    if isinstance(a, float) or isinstance(b, float):
        ok = (isinstance(a, int | float) and isinstance(b, int | float) and not isinstance(a, bool)
              and (a == b or np.isclose(a, b, rtol=1e-12, atol=1e-15) or (np.isnan(a) and np.isnan(b))))
        return [] if ok else [f"{where}: {a!r} != {b!r}"]
    return [] if a == b and type(a) is type(b) else [f"{where}: {a!r} != {b!r}"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    results, _ = small_run(tmp_path_factory)
    return results, _load(results)


def _perturbed(df):
    """Every kind of point: off scale (100x the cost, failed), no cost at all (failed), repaired,
    inaccurate, a second parameter set of one solver, a row without a time."""
    df = df.copy()
    arch = df[(df.fixture == "arch") & df.cost.notna()].sort_values("compute_s")
    i, j, k, m, q, u = arch.index[:6]
    df.loc[i, ["cost", "gap", "status"]] = [df.loc[i, "cost"] * 100, 99.0, "failed"]
    df.loc[u, ["cost", "gap", "status"]] = [np.nan, np.nan, "failed"]
    df.loc[j, ["feasible", "repair_scale"]] = [False, 0.97]
    df.loc[k, "status"] = "inaccurate"
    df.loc[m, "line"] = f"{df.loc[m, 'solver']} tol=0.001"
    df.loc[q, "compute_s"] = np.nan
    return df


def _points(fig):
    """{row key: (x, y, panel index, series)} of a figure specification."""
    out = {}
    for n, p in enumerate(fig.panels):
        for s in p.series:
            for key, x, y in zip(s.keys or [], s.x, s.y, strict=True):
                assert key not in out, f"row {key} drawn twice"
                out[key] = (x, y, n, s)
    return out


@pytest.mark.parametrize("perturb", [False, True])
def test_every_row_is_one_point_at_its_time_and_gap(run, perturb):
    df = _perturbed(run[1]) if perturb else run[1]
    sty = solver_styles(df.solver.unique())
    kappas = sorted(df.kappa.unique(), reverse=True)
    for fx in df.fixture.unique():
        fig = sweep_figures.pareto(df, fx, sty)
        pts = _points(fig)
        rows = df[df.fixture == fx]
        timed = rows[rows.compute_s.notna()]
        assert set(pts) == set(timed.key)
        for r in timed.itertuples():
            x, y, n, s = pts[r.key]
            assert n == kappas.index(r.kappa)
            assert x == pytest.approx(r.compute_s * 1e3, rel=1e-12)
            panel = fig.panels[n]
            on_scale = [v for v, t in panel.yticks if t != "off scale"]
            if math.isfinite(r.gap) and r.gap * 100 <= CAP_PCT:
                assert y == pytest.approx(r.gap * 100, rel=1e-12, abs=1e-15)
                assert panel.ylim[0] < y < max(on_scale) * 1.0001
            else:  # in the band above the scale, wholly inside the axes, with a label
                assert max(on_scale) < y < panel.ylim[1]
                assert s.marker == "triangle-up" and set(s.fills) == {"hollow"}
                text = [lab.text for lab in panel.labels if lab.x == x and lab.y == y]
                want = "failed" if math.isnan(r.gap) else f"{r.gap * 100:+.3g} %"
                assert text == [f"{r.line}: {want}"]
            assert s.color == sty[r.solver]["color"] and s.group == r.line
        for p in fig.panels:  # the reference at 0
            assert [h.y for h in p.hlines if h.name.startswith("reference")] == [0.0]
        for r in rows[rows.compute_s.isna()].itertuples():  # not drawn: named under the plot
            assert f"{r.solver} {r.grid_label} ({r.status}) at kappa {r.kappa:g}" in fig.caption


def _lab(hex_colour: str):
    """CIELAB (D65) of an sRGB colour, the textbook formulas."""
    c = np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    c = np.where(c > 0.04045, ((c + 0.055) / 1.055) ** 2.4, c / 12.92)
    x, y, z = np.array([[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750],
                        [0.0193339, 0.1191920, 0.9503041]]) @ c / np.array([0.95047, 1.0, 1.08883])
    f = [t ** (1 / 3) if t > 216 / 24389 else (24389 / 27 * t + 16) / 116 for t in (x, y, z)]
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def test_no_two_solvers_share_a_colour_up_to_25_solvers():
    """The registry's solvers and ten more each get a colour clearly apart from every other
    (CIELAB distance; about 2.3 is a just noticeable difference), whichever run shows them."""
    names = [*REGISTRY, *[f"new-{i}" for i in range(25 - len(REGISTRY))]]
    sty = solver_styles(names)
    labs = {n: _lab(s["color"]) for n, s in sty.items()}
    worst = min((np.linalg.norm(labs[a] - labs[b]), a, b) for a in labs for b in labs if a < b)
    assert worst[0] > 20, worst
    assert all(20 < labs[n][0] < 80 for n in labs)  # readable on white
    # a solver keeps its style in a run of a few solvers
    assert solver_styles(["toppra", "shin"])["toppra"] == sty["toppra"]
    assert len({(s["color"], s["marker"]) for s in sty.values()}) == len(names)


def test_each_parameter_set_has_its_own_marker(run):
    df = _perturbed(run[1])
    fig = sweep_figures.pareto(df, "arch", solver_styles(df.solver.unique()))
    style = {}
    for p in fig.panels:
        for s in p.series:
            if s.legend or s.group not in style:
                style.setdefault(s.group, (s.color, s.marker, s.dash))
    by_solver = {}
    for line, (colour, marker, dash) in style.items():
        by_solver.setdefault(line.split(" tol=")[0], []).append((colour, marker, dash))
    assert max(len(v) for v in by_solver.values()) == 2  # the perturbed second set
    for sets in by_solver.values():
        assert len({c for c, _, _ in sets}) == 1  # one colour per solver
        assert len({m for _, m, _ in sets}) == len(sets) == len({d for _, _, d in sets})
    colours = [sets[0][0] for sets in by_solver.values()]
    assert len(set(colours)) == len(colours)


def _inv_symlog(v):
    return np.sign(v) * SYMLOG_LIN * (10.0 ** np.abs(v) - 1.0)


def test_the_plotly_dict_draws_the_specification(run):
    df = _perturbed(run[1])
    sty = solver_styles(df.solver.unique())
    for fx in df.fixture.unique():
        spec = sweep_figures.pareto(df, fx, sty)
        d = render_plotly.render(spec)
        go.Figure(d)  # every property is one plotly knows (it raises on an unknown one)
        traces = [s for p in spec.panels for s in p.series]
        assert len(d["data"]) == len(traces)
        for tr, s in zip(d["data"], traces, strict=True):
            assert _decode(tr["x"]).tolist() == pytest.approx(s.x, rel=1e-12)
            assert _inv_symlog(_decode(tr["y"])) == pytest.approx(s.y, rel=1e-9, abs=1e-12)
            assert tr["customdata"] == s.keys and len(tr["text"]) == len(s.x)
        legend = [tr["name"] for tr in d["data"] if tr["showlegend"]]
        assert sorted(legend) == sorted(set(df[df.fixture == fx].line))  # each set once
        n_labels = sum(len(p.labels) for p in spec.panels)
        assert len([a for a in d["layout"].get("annotations", []) if "kappa" not in a["text"]]) \
            == n_labels


def test_the_png_draws_the_specification(run):
    df = _perturbed(run[1])
    spec = sweep_figures.pareto(df, "arch", solver_styles(df.solver.unique()))
    fig = render_png.render(spec)
    for ax, p in zip(fig.axes, spec.panels, strict=False):
        drawn = {(round(x, 9), round(y, 9)) for ln in ax.lines for x, y in ln.get_xydata()}
        for s in p.series:
            for x, y in zip(s.x, s.y, strict=True):
                assert (round(x, 9), round(y, 9)) in drawn
        assert ax.get_yscale() == "function"
    plt.close(fig)


def test_the_profile_limits_and_traces(run):
    """A series per family per joint, the joint's two limits dashed at its torque limits."""
    results, df = run
    got = best_profiles(df, results, "arch", 1.0)
    pr, best = got
    joints, phase = sweep_figures.profiles(got, "arch", 1.0, solver_styles(df.solver.unique()))
    n = pr.robot.n_joints
    assert len(joints.panels) == n and len(phase.panels[0].series) == 1 + len(best)
    for i, p in enumerate(joints.panels):
        assert sorted(h.y for h in p.hlines) == sorted([float(pr.tau_lo[i]), float(pr.tau_hi[i])])
        assert len(p.series) == len(best)
        for s, (_, _, smp) in zip(p.series, best, strict=True):
            assert s.x[0] == smp.t[0] and s.x[-1] == smp.t[-1]
            assert s.y[-1] == pytest.approx(float(smp.tau[-1, i]), rel=1e-12)
    for s, (_, prof, _) in zip(phase.panels[0].series[1:], best, strict=True):
        assert s.y[0] == pytest.approx(float(prof[1][0]), rel=1e-12)


def test_both_reports_show_the_same_figures(tmp_path_factory):
    """Every PNG report.md shows is a plot of report.html (the div's id is the figure's name),
    and the other way round; each exists."""
    rep = small_run(tmp_path_factory)[1]
    md = set(re.findall(r"!\[[^\]]*\]\(([^)]+)\.png\)", (rep / "report.md").read_text()))
    page = (rep / "report.html").read_text()
    html = set(re.findall(r'<div id="fig-([^"]+)"', page))
    assert md == html and len(md) >= 1 + 2 + 2 * 2 * 2  # gap vs grid; a Pareto per fixture, ...
    assert all((rep / f"{n}.png").is_file() for n in md)
    assert len(re.findall(r'<div id="fig', page)) == len(html)  # no plot without a name


def test_the_row_flags_at_once_are_the_rows_own(run):
    """H.flags (vectorised) gives every row the flag H.flag gives it alone."""
    for df in (run[1], _perturbed(run[1])):
        want = [H.flag(r) for r in df.itertuples()]
        assert H.flags(df).tolist() == want
        assert {"repaired", "failed", "inaccurate"} <= set(H.flags(_perturbed(run[1])))


def test_the_subplot_layout_is_make_subplots(run):
    """The hand-made grid is make_subplots' for the shapes the report draws and a few more."""
    for rows, cols, kw in [(1, 2, {}), (1, 3, {}), (3, 1, {"vspace": 0.03}), (7, 1, {"vspace": 0.03}),
                           (2, 2, {}), (3, 2, {"titles": None})]:
        titles = kw.pop("titles", [f"t{i}" for i in range(rows * cols)])
        ref = make_subplots(rows=rows, cols=cols, shared_xaxes=rows > 1, subplot_titles=titles,
                            **({"vertical_spacing": kw["vspace"]} if kw else {}))
        want = ref.to_dict()["layout"]
        want.pop("template")
        got = render_plotly.subplots(rows, cols, titles=titles, shared_x=rows > 1, **kw)
        assert _diff(_plain(got), _plain(want)) == []


def test_the_heat_tables_compare_like_with_like(run):
    """Each row of the gap table is one parameter set at one grid, the one nearest the grid most
    rows share, named in the row; rows by family (DPs first), then by median gap."""
    df = run[1]
    n, cols, rows = heat_rows(df)
    assert n == 50  # the small sweep: shin 20x20, toppra 50, socp-clarabel 50 and 100
    clarabel = next(r for r in rows if r["solver"] == "socp-clarabel")
    assert clarabel["label"] == "socp-clarabel (N = 50)"
    at50 = df[(df.solver == "socp-clarabel") & (df.grid == 50) & df.status.eq("optimal")]
    assert clarabel["gaps"] == {(r.fixture, r.kappa): r.gap for r in at50.itertuples()}
    families = [r["family"] for r in rows]
    assert families == sorted(families, key=["dp", "phase-plane", "socp"].index)
    for fam in set(families):
        gaps = [r["median_gap"] for r in rows if r["family"] == fam]
        assert gaps == sorted(gaps)


def test_the_robustness_line_says_how_to_get_one(tmp_path_factory):
    """The small sweep has no robustness run beside it: both reports say how to make one."""
    results, rep = small_run(tmp_path_factory)
    for name in ("report.md", "report.html"):
        text = (rep / name).read_text()
        assert f"trajbench run --suite robustness --out {results.parent}/robustness" in text
        assert "no run yet" not in text
