"""report.html's figures are built as plain dicts (plotly's validation was most of the report's
time): they hold what the same figures built through plotly's own API (go.Figure, make_subplots,
add_hline -- the way the report was built before) hold, trace by trace and shape by shape, and the
facts read from the results table independently: a point per row at its compute time and cost, a
dotted reference line per kappa at the reference cost, a dashed line per limit per joint."""

import base64

import numpy as np
import plotly.graph_objects as go
import pytest
from plotly.subplots import make_subplots
from report_run import small_run

from bench.report import html_page as H
from bench.report.sweep_html import HOVER, MARK, _custom, _decimate, pareto_figure, profile_figures
from bench.report.sweep_report import _load, best_profiles

# -- the reference: the same figures through plotly's API (the report's code before the dicts) --

def _ref_pareto(df, fixture, sty):
    kappas = sorted(df.kappa.unique(), reverse=True)
    fig = make_subplots(rows=1, cols=len(kappas), subplot_titles=[f"kappa = {k:g}" for k in kappas])
    shown = set()
    for col, kappa in enumerate(kappas, start=1):
        sub = df[(df.fixture == fixture) & (df.kappa == kappa) & df.cost.notna() & df.compute_s.notna()]
        flags = sub.apply(H.flag, axis=1)
        ok = sub[flags.isin(["ok", "repaired"])]
        top = float(ok.cost.max()) * 1.002 if len(ok) else None
        for line, g in sub.groupby("line", sort=False):
            name = g.solver.iloc[0]
            color, symbol = sty[name]
            g = g.sort_values("compute_s")
            fl = flags[g.index]
            for kind, part in (("line", g[fl == "ok"]), ("marks", g[fl != "ok"])):
                if part.empty:
                    continue
                f = fl[part.index]
                off = top is not None and kind == "marks"
                y = [min(c, top) if off else c for c in part.cost]
                sym = ["triangle-up-open" if (off and c > top) else symbol + MARK.get(x, "-open")
                       for c, x in zip(part.cost, f, strict=True)]
                fig.add_trace(go.Scatter(
                    x=part.compute_s * 1e3, y=y, mode="lines+markers" if kind == "line" else "markers",
                    name=name, legendgroup=name, showlegend=name not in shown,
                    line={"color": color, "dash": "solid" if line == name else "dash"},
                    marker={"color": color, "symbol": sym, "size": 9 if kind == "line" else 11,
                            "line": {"color": ["black" if x == "repaired" else color for x in f],
                                     "width": [2 if x == "repaired" else 1 for x in f]}},
                    customdata=[_custom(r, x) for r, x in zip(part.itertuples(), f, strict=True)],
                    hovertemplate=HOVER), row=1, col=col)
                shown.add(name)
        ref = sub.reference_cost.dropna()
        if len(ref):
            fig.add_hline(y=float(ref.iloc[0]), line={"color": "black", "dash": "dot", "width": 1},
                          row=1, col=col)
            if top is not None:
                fig.update_yaxes(range=[float(ref.iloc[0]) * 0.9995, top], row=1, col=col)
        fig.update_xaxes(type="log", title_text="compute time per solve (ms, log)", row=1, col=col)
        fig.update_yaxes(title_text="verified cost J (s); dotted: reference", row=1, col=col)
    fig.update_layout(height=480, margin={"t": 80, "b": 40}, legend={"title": "solver (click: hide)"},
                      title=f"{fixture}: cost against compute time")
    return fig


def _ref_profiles(got, fixture, kappa):
    pr, profiles = got
    n = pr.robot.n_joints
    torque = pr.tau_lo is not None
    lo, hi = (pr.tau_lo, pr.tau_hi) if torque else (pr.v_lo, pr.v_hi)
    what = "torque (Nm)" if torque else "velocity (rad/s)"
    fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.03)
    colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]
    phase = go.Figure()
    s_f = np.linspace(0, 1, 1001)
    vlc = pr.speed_limit(pr.dynamics(s_f))
    phase.add_trace(go.Scatter(x=s_f, y=vlc, name="velocity-limit curve",
                               line={"color": "black", "width": 1.5}))
    for k, (r, prof, smp) in enumerate(profiles):
        lab, c = f"{r.family}: {r.solver} {r.grid_label}", colors[k % len(colors)]
        y = smp.tau if torque else smp.qd
        t, y = _decimate(smp.t, y)
        for i in range(n):
            fig.add_trace(go.Scatter(x=t, y=y[:, i], name=lab, legendgroup=lab, showlegend=i == 0,
                                     line={"color": c, "width": 1.2}), row=i + 1, col=1)
        s, sd = _decimate(prof[0], prof[1])
        phase.add_trace(go.Scatter(x=s, y=sd, name=lab, line={"color": c, "width": 1.2}))
    for i in range(n):
        if lo is not None:
            for lim in (lo[i], hi[i]):
                fig.add_hline(y=float(lim), line={"color": "red", "dash": "dash", "width": 1},
                              row=i + 1, col=1)
        fig.update_yaxes(title_text=f"{'tau' if torque else 'qd'}_{i + 1}", row=i + 1, col=1)
    fig.update_xaxes(title_text="t (s)", row=n, col=1)
    fig.update_layout(height=170 * n + 80, margin={"t": 40},
                      title=f"joint {what} of the best answer per family: {fixture}, kappa = "
                            f"{kappa:g} (limits dashed red)")
    finite = vlc[np.isfinite(vlc)]
    phase.update_layout(height=380, margin={"t": 40}, title=f"phase plane: {fixture}, kappa = {kappa:g}",
                        xaxis_title="s", yaxis_title="s' (1/s)",
                        yaxis_range=[0, 1.15 * float(finite.max())] if len(finite) else None)
    return [fig, phase]


# -- comparing --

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
    """Every kind of point: off scale (failed at 10x), repaired (feasible False, repair < 1),
    inaccurate, a second tolerance's line (dashed), a row without a time."""
    df = df.copy()
    arch = df[(df.fixture == "arch") & df.cost.notna()].sort_values("compute_s")
    i, j, k, m, q = arch.index[:5]
    df.loc[i, ["cost", "status"]] = [df.loc[i, "cost"] * 10, "failed"]
    df.loc[j, ["feasible", "repair_scale"]] = [False, 0.97]
    df.loc[k, "status"] = "inaccurate"
    df.loc[m, "line"] = f"{df.loc[m, 'solver']} tol=0.001"
    df.loc[q, "compute_s"] = np.nan
    return df


def test_the_row_flags_at_once_are_the_rows_own(run):
    """H.flags (vectorised) gives every row the flag H.flag gives it alone."""
    for df in (run[1], _perturbed(run[1])):
        want = [H.flag(r) for r in df.itertuples()]
        assert H.flags(df).tolist() == want
        assert {"repaired", "failed", "inaccurate"} <= set(H.flags(_perturbed(run[1])))


@pytest.mark.parametrize("perturb", [False, True])
def test_the_pareto_dict_is_the_plotly_api_figure(run, perturb):
    df = _perturbed(run[1]) if perturb else run[1]
    sty = H.styles(df.solver.unique())
    for fx in df.fixture.unique():
        new = pareto_figure(df, fx, sty)
        go.Figure(new)  # every property is one plotly knows (it raises on an unknown one)
        assert _diff(_plain(new), _plain(_ref_pareto(df, fx, sty).to_dict())) == []


def test_the_profile_dicts_are_the_plotly_api_figures(run):
    results, df = run
    for fx in df.fixture.unique():
        for kappa in df.kappa.unique():
            got = best_profiles(df, results, fx, kappa)
            assert got is not None
            new, ref = profile_figures(got, fx, kappa), _ref_profiles(got, fx, kappa)
            for a, b in zip(new, ref, strict=True):
                go.Figure(a)
                assert _diff(_plain(a), _plain(b.to_dict())) == []


def test_the_pareto_points_are_the_rows(run):
    """Independently of plotly: each row with a cost and a time is one point at (compute_s * 1e3,
    cost) (or pinned to the top when off scale), one dotted line per kappa at the reference cost."""
    df = _perturbed(run[1])
    sty = H.styles(df.solver.unique())
    for fx in df.fixture.unique():
        fig = _plain(pareto_figure(df, fx, sty))
        sub = df[(df.fixture == fx) & df.cost.notna() & df.compute_s.notna()]
        pts = {}
        for tr in fig["data"]:
            assert len(tr["x"]) == len(tr["y"]) == len(tr["customdata"]) == len(tr["marker"]["symbol"])
            for x, y, cd in zip(tr["x"], tr["y"], tr["customdata"], strict=True):
                pts[(cd[0], cd[1], cd[2], cd[3])] = (x, y, tr["xaxis"])
        assert len(pts) == len(sub)
        kappas = sorted(df.kappa.unique(), reverse=True)
        for r in sub.itertuples():
            x, y, xa = pts[(r.solver, r.grid_label, r.status, H.num(r.cost, ".6f"))]
            assert x == pytest.approx(r.compute_s * 1e3, rel=1e-12)
            # a row not optimal above the optimal ones' range is pinned to its top edge
            same = sub[(sub.kappa == r.kappa) & sub.status.eq("optimal")]
            top = same.cost.max() * 1.002
            pinned = r.status != "optimal" and r.cost > top
            assert y == pytest.approx(top if pinned else r.cost, rel=1e-12)
            assert xa == H.axis_ref(kappas.index(r.kappa) + 1)[0]
        lines = fig["layout"]["shapes"]
        assert len(lines) == len(kappas)
        for k, sh in enumerate(lines, start=1):
            want = sub[sub.kappa == kappas[k - 1]].reference_cost.dropna().iloc[0]
            assert (sh["y0"], sh["y1"], sh["line"]["dash"]) == (want, want, "dot")
            assert (sh["xref"], sh["yref"]) == (f"{H.axis_ref(k)[0]} domain", H.axis_ref(k)[1])
        names = {tr["name"] for tr in fig["data"] if tr["showlegend"]}
        assert names == set(sub.solver)  # one legend entry per solver: a click hides all of it


def test_the_profile_limits_and_traces(run):
    """A trace per family per joint, the joint's two limits dashed at their values on its axes."""
    results, df = run
    got = best_profiles(df, results, "arch", 1.0)
    pr, profiles = got
    joints, phase = map(_plain, profile_figures(got, "arch", 1.0))
    n = pr.robot.n_joints
    assert len(joints["data"]) == n * len(profiles) and len(phase["data"]) == 1 + len(profiles)
    shapes = joints["layout"]["shapes"]
    assert len(shapes) == 2 * n
    for i in range(n):
        mine = [sh for sh in shapes if sh["yref"] == H.axis_ref(i + 1)[1]]
        assert sorted(sh["y0"] for sh in mine) == sorted([float(pr.tau_lo[i]), float(pr.tau_hi[i])])
        assert all(sh["line"]["dash"] == "dash" for sh in mine)
    for k, (_, prof, smp) in enumerate(profiles):
        tr = joints["data"][k * n]
        assert tr["x"][0] == smp.t[0] and tr["x"][-1] == smp.t[-1]
        assert tr["y"][-1] == pytest.approx(float(smp.tau[-1, 0]), rel=1e-12)
        assert phase["data"][k + 1]["y"][0] == pytest.approx(float(prof[1][0]), rel=1e-12)


def test_the_subplot_layout_is_make_subplots(run):
    """The hand-made grid is make_subplots' for the shapes the report draws and a few more."""
    for rows, cols, kw in [(1, 2, {}), (1, 3, {}), (3, 1, {"vspace": 0.03}), (7, 1, {"vspace": 0.03}),
                           (2, 2, {}), (3, 2, {"titles": None})]:
        titles = kw.pop("titles", [f"t{i}" for i in range(rows * cols)])
        ref = make_subplots(rows=rows, cols=cols, shared_xaxes=rows > 1, subplot_titles=titles,
                            **({"vertical_spacing": kw["vspace"]} if kw else {}))
        want = ref.to_dict()["layout"]
        want.pop("template")
        got = H.subplots(rows, cols, titles=titles, shared_x=rows > 1, **kw)
        assert _diff(_plain(got), _plain(want)) == []
