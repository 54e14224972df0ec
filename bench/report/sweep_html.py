"""report.html of a sweep: the run's provenance and reference optima, the summary, a solver x
fixture heat table of gaps and of compute times, and per fixture an interactive Pareto plot, the
torques and phase plane of the best answer per family (limits drawn), and every row."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from bench.report import html as H
from bench.report.summary import best_and_fastest

MAX_POINTS = 600  # per profile trace: the page stays small, the curve's shape stays
HOVER = ("<b>%{customdata[0]}</b> %{customdata[1]}<br>status %{customdata[2]} (%{customdata[8]})"
         "<br>verified J %{customdata[3]}<br>claimed J %{customdata[4]}<br>gap %{customdata[5]}"
         "<br>repair %{customdata[6]}<br>compute %{customdata[7]} ms<extra></extra>")
MARK = {"ok": "", "repaired": "-dot", "inaccurate": "-open-dot"}  # anything else: "-open"


def _custom(r, f: str) -> list[str]:
    return [r.solver, r.grid_label, r.status, H.num(r.cost, ".6f"), H.num(r.claimed_cost, ".6f"),
            H.num(r.gap, "+.4%"), H.num(r.repair_scale, ".4f"), H.num(r.compute_s * 1e3, ".3g"), f]


def pareto_figure(df: pd.DataFrame, fixture: str, sty: dict) -> go.Figure:
    """Cost against compute time (log), a subplot per kappa; a line per solver (and tolerance)
    through its `ok` rows; other rows as marks of their flag; off-scale rows pinned to the top edge
    as a hollow triangle, their true cost in the hover.  Clicking a legend entry hides a solver."""
    kappas = sorted(df.kappa.unique(), reverse=True)
    fig = make_subplots(rows=1, cols=len(kappas), subplot_titles=[f"kappa = {k:g}" for k in kappas])
    shown = set()
    for col, kappa in enumerate(kappas, start=1):
        sub = df[(df.fixture == fixture) & (df.kappa == kappa) & df.cost.notna() & df.compute_s.notna()]
        flags = sub.apply(H.flag, axis=1) if len(sub) else pd.Series(dtype=str)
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
            # no text on the plot: a label there could cover a point (the axis title says it)
            fig.add_hline(y=float(ref.iloc[0]), line={"color": "black", "dash": "dot", "width": 1},
                          row=1, col=col)
            if top is not None:
                fig.update_yaxes(range=[float(ref.iloc[0]) * 0.9995, top], row=1, col=col)
        fig.update_xaxes(type="log", title_text="compute time per solve (ms, log)", row=1, col=col)
        fig.update_yaxes(title_text="verified cost J (s); dotted: reference", row=1, col=col)
    fig.update_layout(height=480, margin={"t": 80, "b": 40}, legend={"title": "solver (click: hide)"},
                      title=f"{fixture}: cost against compute time")
    return fig


def _decimate(*arrays):
    n = len(arrays[0])
    idx = np.unique(np.linspace(0, n - 1, min(n, MAX_POINTS)).round().astype(int))
    return [a[idx] for a in arrays]


def profile_figures(got, fixture: str, kappa: float) -> list[go.Figure]:
    """The joint torques (or, for a robot without dynamics, the joint velocities) of the best
    answer per family against time with the limits dashed, and the phase plane under the
    velocity-limit curve."""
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


def heat_tables(df: pd.DataFrame, robust: dict | None = None) -> tuple[str, str]:
    """Solver x (fixture, kappa): the best gap of the solver's optimal rows, and the median compute
    time of all its rows; sortable, coloured on a log scale.  `robust` ({solver: (correct, run)},
    the newest robustness suite's) adds a column to the gaps."""
    cols = [(fx, k) for fx in df.fixture.unique() for k in sorted(df.kappa.unique(), reverse=True)
            if ((df.fixture == fx) & (df.kappa == k)).any()]
    heads = ["solver"] + [f"{fx} k={k:g}" for fx, k in cols]
    gaps, times = [], []
    for name in df.solver.unique():
        g_row, t_row = [name], [name]
        for fx, k in cols:
            sub = df[(df.solver == name) & (df.fixture == fx) & (df.kappa == k)]
            opt = sub[sub.status.eq("optimal") & sub.gap.notna()]
            if opt.empty:
                g_row.append(("no optimal row", "", "background:#eee"))
            else:
                gap = float(opt.gap.min())
                g_row.append((f"{gap:+.3%}", repr(gap), H.heat(max(gap, 0.0), 1e-4, 1e-1)))
            t = sub.compute_s.dropna()
            if t.empty:
                t_row.append(("", "", "background:#eee"))
            else:
                ms = float(t.median()) * 1e3
                t_row.append((f"{ms:.3g}", repr(ms), H.heat(ms, 1.0, 1e4)))
        if robust is not None:
            k, n = robust.get(name, (0, 0))
            g_row.append((f"{k}/{n}" if n else "not run", repr(k / n) if n else "",
                          H.heat(1 - k / n, 0.01, 1.0) if n else "background:#eee"))
        gaps.append(g_row)
        times.append(t_row)
    return (H.table(heads + (["robustness (cases correct)"] if robust is not None else []), gaps),
            H.table(heads, times))


def rows_table(sub: pd.DataFrame) -> str:
    flags = [H.flag(r) for r in sub.itertuples()]
    rows = [[r.solver, r.grid_label, r.status, f, H.num(r.cost), H.num(r.claimed_cost),
             (H.num(r.gap, "+.3%"), "" if pd.isna(r.gap) else repr(float(r.gap))),
             str(r.feasible), H.num(r.repair_scale, ".4f"), H.num(r.compute_s * 1e3, ".3g")]
            for r, f in zip(sub.itertuples(), flags, strict=True)]
    return H.table(["solver", "grid", "status", "flag", "verified J", "claimed J", "gap", "feasible",
                    "repair", "compute (ms)"], rows, [H._row_class(f) for f in flags], left=4)


FLAGS_NOTE = ('<p class="legend-flags note">Rows: <span>ok: optimal, feasible as given (filled '
              'marks)</span><span style="background:#fff3cd">repaired: optimal, slowed by the '
              'referee to meet a limit between nodes (dot, black rim)</span><span style="background:'
              '#fde2c8">inaccurate (hollow with dot)</span><span style="background:#f8d7da">failed, '
              'timeout, infeasible, unsupported (hollow; off scale: a hollow triangle at the top '
              'edge)</span></p>')


def write_sweep_html(df: pd.DataFrame, results_dir: Path, out: Path, meta: dict, refs: list,
                     profiles, robust: tuple[dict, str] | None = None) -> Path:
    """`profiles(fixture, kappa)` gives best_profiles' answer (bench.report.sweep); `robust` the
    newest robustness run's counts and where they come from (bench.report.robustness)."""
    page = H.Page(f"trajbench report: {results_dir.name}")
    H.header(page, meta, out, results_dir)
    page.p("Cost is the referee's verified cost (the repaired cost where the profile broke a limit "
           "between nodes); gap = (cost - reference) / reference.", "note")
    page.h(2, "Summary")
    summ = []
    for b in best_and_fastest(df):
        best, fast = b["best"], b["fastest"]
        summ.append([b["fixture"], H.num(b["kappa"], "g"),
                     H.num(best.cost, ".6f") if best is not None else "no optimal row",
                     f"{best.solver} {best.grid_label}" if best is not None else "",
                     f"{fast.solver} {fast.grid_label}" if fast is not None else "",
                     H.num(fast.compute_s * 1e3, ".3g") if fast is not None else ""])
    page.add(H.table(["fixture", "kappa", "best verified J", "reached by", "fastest within 0.1 %",
                      "its compute (ms)"], summ, left=2))
    page.h(2, "Reference optima").add(H.references_table(refs))
    gaps, times = heat_tables(df, robust[0] if robust else None)
    page.h(2, "Best gap per solver and fixture (optimal rows; click a header to sort)").add(gaps)
    page.p("Robustness: cases of the robustness suite answered correctly, from "
           + (robust[1] if robust else "no run yet") + " (trajbench run --suite robustness).",
           "note")
    page.h(2, "Median compute time per solver and fixture (ms)").add(times)
    page.add(FLAGS_NOTE)
    sty = H.styles(df.solver.unique())
    for fx in df.fixture.unique():
        page.h(2, fx, anchor=f"fixture-{fx}").figure(pareto_figure(df, fx, sty))
        for kappa in sorted(df[df.fixture == fx].kappa.unique(), reverse=True):
            page.h(3, f"{fx}, kappa = {kappa:g}")
            got = profiles(fx, kappa)
            if got is not None:
                for fig in profile_figures(got, fx, kappa):
                    page.figure(fig)
            page.add(rows_table(df[(df.fixture == fx) & (df.kappa == kappa)]))
    return page.write(out / "report.html")
