"""report.html of a sweep: the run's provenance and reference optima, the summary, a solver x
fixture heat table of gaps and of compute times, and per fixture an interactive Pareto plot, the
torques and phase plane of the best answer per family (limits drawn), and every row."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd

from bench.report import html_page as H
from bench.report.common import records
from bench.report.summary import best_and_fastest

ROW_COLS = ["solver", "grid_label", "status", "cost", "claimed_cost", "gap", "feasible",
            "repair_scale", "compute_s"]  # what the hovers and the tables show of a row
MAX_POINTS = 600  # per profile trace: the page stays small, the curve's shape stays
HOVER = ("<b>%{customdata[0]}</b> %{customdata[1]}<br>status %{customdata[2]} (%{customdata[8]})"
         "<br>verified J %{customdata[3]}<br>claimed J %{customdata[4]}<br>gap %{customdata[5]}"
         "<br>repair %{customdata[6]}<br>compute %{customdata[7]} ms<extra></extra>")
MARK = {"ok": "", "repaired": "-dot", "inaccurate": "-open-dot"}  # anything else: "-open"


def _custom(r, f: str) -> list[str]:
    return [r.solver, r.grid_label, r.status, H.num(r.cost, ".6f"), H.num(r.claimed_cost, ".6f"),
            H.num(r.gap, "+.4%"), H.num(r.repair_scale, ".4f"), H.num(r.compute_s * 1e3, ".3g"), f]


def _pareto_traces(sub: pd.DataFrame, flags: pd.Series, top, col: int, sty: dict, shown: set):
    """The traces of one kappa's subplot: per line (solver, tolerance) its `ok` rows joined, its
    other rows as marks."""
    x_ref, y_ref = H.axis_ref(col)
    out = []
    for line, g in sub.groupby("line", sort=False):
        name = g.solver.iloc[0]
        color, symbol = sty[name]
        g = g.sort_values("compute_s")
        fl = flags[g.index]
        for kind, part in (("line", g[fl == "ok"]), ("marks", g[fl != "ok"])):
            if part.empty:
                continue
            f = fl[part.index].tolist()
            off = top is not None and kind == "marks"
            cost = part.cost.tolist()
            y = [min(c, top) if off else c for c in cost]
            sym = ["triangle-up-open" if (off and c > top) else symbol + MARK.get(x, "-open")
                   for c, x in zip(cost, f, strict=True)]
            out.append({
                "customdata": [_custom(r, x) for r, x in zip(records(part, ROW_COLS), f, strict=True)],
                "hovertemplate": HOVER, "legendgroup": name,
                "line": {"color": color, "dash": "solid" if line == name else "dash"},
                "marker": {"color": color, "line": {"color": ["black" if x == "repaired" else color
                                                              for x in f],
                                                    "width": [2 if x == "repaired" else 1 for x in f]},
                           "size": 9 if kind == "line" else 11, "symbol": sym},
                "mode": "lines+markers" if kind == "line" else "markers", "name": name,
                "showlegend": name not in shown, "x": H.typed(part.compute_s.to_numpy() * 1e3),
                "y": y, "type": "scatter", "xaxis": x_ref, "yaxis": y_ref})
            shown.add(name)
    return out


def pareto_figure(df: pd.DataFrame, fixture: str, sty: dict) -> dict:
    """Cost against compute time (log), a subplot per kappa; a line per solver (and tolerance)
    through its `ok` rows; other rows as marks of their flag; off-scale rows pinned to the top edge
    as a hollow triangle, their true cost in the hover.  Clicking a legend entry hides a solver.
    A plotly figure dict (bench.report.html_page.figure_dict)."""
    kappas = sorted(df.kappa.unique(), reverse=True)
    layout = H.subplots(1, len(kappas), titles=[f"kappa = {k:g}" for k in kappas])
    data, shapes, shown = [], [], set()
    # only the columns drawn: every filter and sort below copies what it keeps of a wide table
    here = df.loc[(df.fixture == fixture) & df.cost.notna() & df.compute_s.notna(),
                  [*ROW_COLS, "line", "kappa", "reference_cost"]]
    by_kappa = dict(tuple(here.groupby("kappa", sort=False)))
    for col, kappa in enumerate(kappas, start=1):
        sub = by_kappa.get(kappa, here.iloc[:0])
        flags = H.flags(sub)
        ok = sub[flags.isin(["ok", "repaired"])]
        top = float(ok.cost.max()) * 1.002 if len(ok) else None
        data += _pareto_traces(sub, flags, top, col, sty, shown)
        xa, ya = layout[H.axis_key("x", col)], layout[H.axis_key("y", col)]
        ref = sub.reference_cost.dropna()
        if len(ref):
            # no text on the plot: a label there could cover a point (the axis title says it)
            shapes.append(H.hline(float(ref.iloc[0]), col,
                                  {"color": "black", "dash": "dot", "width": 1}))
            if top is not None:
                ya["range"] = [float(ref.iloc[0]) * 0.9995, top]
        xa |= {"title": {"text": "compute time per solve (ms, log)"}, "type": "log"}
        ya["title"] = {"text": "verified cost J (s); dotted: reference"}
    if shapes:
        layout["shapes"] = shapes
    layout |= {"height": 480, "margin": {"t": 80, "b": 40},
               "legend": {"title": {"text": "solver (click: hide)"}},
               "title": {"text": f"{fixture}: cost against compute time"}}
    return H.figure_dict(data, layout)


@functools.lru_cache(maxsize=64)  # the PNG and the HTML plots draw the same (Problem: by identity)
def velocity_limit_curve(pr, points: int = 1001):
    """(s, the largest s' the velocity limits allow at s), sampled on [0, 1]."""
    s_f = np.linspace(0, 1, points)
    return s_f, pr.speed_limit(pr.dynamics(s_f))


def _decimate(*arrays):
    n = len(arrays[0])
    idx = np.unique(np.linspace(0, n - 1, min(n, MAX_POINTS)).round().astype(int))
    return [a[idx] for a in arrays]


def profile_figures(got, fixture: str, kappa: float) -> list[dict]:
    """The joint torques (or, for a robot without dynamics, the joint velocities) of the best
    answer per family against time with the limits dashed, and the phase plane under the
    velocity-limit curve (plotly figure dicts)."""
    pr, profiles = got
    n = pr.robot.n_joints
    torque = pr.tau_lo is not None
    lo, hi = (pr.tau_lo, pr.tau_hi) if torque else (pr.v_lo, pr.v_hi)
    what = "torque (Nm)" if torque else "velocity (rad/s)"
    layout = H.subplots(n, 1, shared_x=True, vspace=0.03)
    colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]
    s_f, vlc = velocity_limit_curve(pr)
    joints, phase = [], [{"line": {"color": "black", "width": 1.5}, "name": "velocity-limit curve",
                          "x": H.typed(s_f), "y": H.typed(vlc), "type": "scatter"}]
    for k, (r, prof, smp) in enumerate(profiles):
        lab, c = f"{r.family}: {r.solver} {r.grid_label}", colors[k % len(colors)]
        t, y = _decimate(smp.t, smp.tau if torque else smp.qd)
        for i in range(n):
            xr, yr = H.axis_ref(i + 1)
            joints.append({"legendgroup": lab, "line": {"color": c, "width": 1.2}, "name": lab,
                           "showlegend": i == 0, "x": H.typed(t), "y": H.typed(y[:, i]),
                           "type": "scatter", "xaxis": xr, "yaxis": yr})
        s, sd = _decimate(prof[0], prof[1])
        phase.append({"line": {"color": c, "width": 1.2}, "name": lab, "x": H.typed(s),
                      "y": H.typed(sd), "type": "scatter"})
    dashed = {"color": "red", "dash": "dash", "width": 1}
    if lo is not None:
        layout["shapes"] = [H.hline(float(lim), i + 1, dashed) for i in range(n)
                            for lim in (lo[i], hi[i])]
    for i in range(n):
        layout[H.axis_key("y", i + 1)]["title"] = {"text": f"{'tau' if torque else 'qd'}_{i + 1}"}
    layout[H.axis_key("x", n)]["title"] = {"text": "t (s)"}
    layout |= {"height": 170 * n + 80, "margin": {"t": 40},
               "title": {"text": f"joint {what} of the best answer per family: {fixture}, kappa = "
                                 f"{kappa:g} (limits dashed red)"}}
    finite = vlc[np.isfinite(vlc)]
    yaxis = {"title": {"text": "s' (1/s)"}}
    if len(finite):
        yaxis["range"] = [0, 1.15 * float(finite.max())]
    return [H.figure_dict(joints, layout),
            H.figure_dict(phase, {"height": 380, "margin": {"t": 40}, "xaxis": {"title": {"text": "s"}},
                                  "yaxis": yaxis,
                                  "title": {"text": f"phase plane: {fixture}, kappa = {kappa:g}"}})]


def heat_tables(df: pd.DataFrame, robust: dict | None = None) -> tuple[str, str]:
    """Solver x (fixture, kappa): the best gap of the solver's optimal rows, and the median compute
    time of all its rows; sortable, coloured on a log scale.  `robust` ({solver: (correct, run)},
    the newest robustness suite's) adds a column to the gaps."""
    present = set(zip(df.fixture, df.kappa, strict=True))
    cols = [(fx, k) for fx in df.fixture.unique() for k in sorted(df.kappa.unique(), reverse=True)
            if (fx, k) in present]
    heads = ["solver"] + [f"{fx} k={k:g}" for fx, k in cols]
    gaps, times = [], []
    keys = ["solver", "fixture", "kappa"]  # one grouping, not a filter per cell
    best_gap = df[df.status.eq("optimal") & df.gap.notna()].groupby(keys).gap.min().to_dict()
    med_time = df.dropna(subset=["compute_s"]).groupby(keys).compute_s.median().to_dict()
    for name in df.solver.unique():
        g_row, t_row = [name], [name]
        for fx, k in cols:
            if (name, fx, k) not in best_gap:
                g_row.append(("no optimal row", "", "background:#eee"))
            else:
                gap = float(best_gap[name, fx, k])
                g_row.append((f"{gap:+.3%}", repr(gap), H.heat(max(gap, 0.0), 1e-4, 1e-1)))
            if (name, fx, k) not in med_time:
                t_row.append(("", "", "background:#eee"))
            else:
                ms = float(med_time[name, fx, k]) * 1e3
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
    recs = records(sub, ROW_COLS)
    flags = [H.flag(r) for r in recs]
    rows = [[r.solver, r.grid_label, r.status, f, H.num(r.cost), H.num(r.claimed_cost),
             (H.num(r.gap, "+.3%"), "" if pd.isna(r.gap) else repr(float(r.gap))),
             str(r.feasible), H.num(r.repair_scale, ".4f"), H.num(r.compute_s * 1e3, ".3g")]
            for r, f in zip(recs, flags, strict=True)]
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
    """`profiles(fixture, kappa)` gives best_profiles' answer (bench.report.sweep_report); `robust` the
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
    by_fixture = dict(tuple(df.groupby("fixture", sort=False)))
    for fx in df.fixture.unique():
        page.h(2, fx, anchor=f"fixture-{fx}").figure(pareto_figure(df, fx, sty))
        by_kappa = dict(tuple(by_fixture[fx].groupby("kappa", sort=False)))
        for kappa in sorted(by_kappa, reverse=True):
            page.h(3, f"{fx}, kappa = {kappa:g}")
            got = profiles(fx, kappa)
            if got is not None:
                for fig in profile_figures(got, fx, kappa):
                    page.figure(fig)
            page.add(rows_table(by_kappa[kappa]))
    return page.write(out / "report.html")
