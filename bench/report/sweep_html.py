"""report.html of a sweep: the run's provenance and reference optima, the summary, the heat
tables of gaps and compute times (each solver at its grid nearest the run's common one), and per
fixture the figures of bench.report.sweep_figures (drawn by plotly) and every row."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from bench.report import html_page as H
from bench.report import render_plotly
from bench.report.common import family, records
from bench.report.robustness import robustness_text
from bench.report.summary import best_and_fastest
from bench.report.sweep_figures import ROW_COLS

FAMILY_ORDER = ("dp", "phase-plane", "socp", "third-order")


def matched_grid(df: pd.DataFrame) -> int:
    """The grid most rows share: the heat tables compare each solver there (or nearest it)."""
    return int(df.grid.mode().iloc[0])


def heat_rows(df: pd.DataFrame) -> tuple[int, list, list[dict]]:
    """(the matched grid N, the columns (fixture, kappa), one dict per parameter set: its label
    with its grid, its best gap and median compute time per column, at its grid nearest N),
    ordered by family, then by median gap."""
    n_match = matched_grid(df)
    present = set(zip(df.fixture, df.kappa, strict=True))
    cols = [(fx, k) for fx in df.fixture.unique() for k in sorted(df.kappa.unique(), reverse=True)
            if (fx, k) in present]
    out = []
    for line, g in df.groupby("line", sort=False):
        grids = sorted(g.grid.unique())
        grid = min(grids, key=lambda x: (abs(math.log(x / n_match)), -x))
        at = g[g.grid == grid]
        ok = at[at.status.eq("optimal") & at.gap.notna()]
        gaps = ok.groupby(["fixture", "kappa"]).gap.min().to_dict()
        times = at.dropna(subset=["compute_s"]).groupby(["fixture", "kappa"]).compute_s.median()
        label = at.grid_label.iloc[0].split(" tol=")[0]
        # a column without an optimal row: its rows' one status (say "unsupported"), if one
        status = {c: st.iloc[0] for c, st in at.groupby(["fixture", "kappa"]).status
                  if st.nunique() == 1 and st.iloc[0] != "optimal"}
        out.append({"line": line, "solver": g.solver.iloc[0], "family": family(g.solver.iloc[0]),
                    "label": f"{line} (N = {label})", "gaps": gaps, "times": times.to_dict(),
                    "status": status,
                    "median_gap": float(np.median(list(gaps.values()))) if gaps else math.inf})
    rank = {f: i for i, f in enumerate(FAMILY_ORDER)}
    out.sort(key=lambda r: (rank.get(r["family"], len(rank)), r["family"], r["median_gap"]))
    return n_match, cols, out


def heat_tables(df: pd.DataFrame, robust: dict | None = None) -> tuple[str, str, int]:
    """Parameter set x (fixture, kappa): the best gap of its optimal rows and the median compute
    time of its rows, at its grid nearest the matched one; sortable, coloured on a log scale.
    `robust` ({solver: (correct, run)}, the newest robustness suite's) adds a column."""
    n_match, cols, rows = heat_rows(df)
    heads = ["solver (its grid)", "family"] + [f"{fx} k={k:g}" for fx, k in cols]
    gaps, times = [], []
    for r in rows:
        g_row, t_row = [r["label"], r["family"]], [r["label"], r["family"]]
        for c in cols:
            if c not in r["gaps"]:
                g_row.append((r["status"].get(c, "no optimal row"), "", "background:#eee"))
            else:
                gap = float(r["gaps"][c])
                g_row.append((f"{gap:+.3%}", repr(gap), H.heat(max(gap, 0.0), 1e-4, 1e-1)))
            if c not in r["times"]:
                t_row.append(("", "", "background:#eee"))
            else:
                ms = float(r["times"][c]) * 1e3
                t_row.append((f"{ms:.3g}", repr(ms), H.heat(ms, 1.0, 1e4)))
        if robust is not None:
            k, n = robust.get(r["solver"], (0, 0))
            g_row.append((f"{k}/{n}" if n else "not run", repr(k / n) if n else "",
                          H.heat(1 - k / n, 0.01, 1.0) if n else "background:#eee"))
        gaps.append(g_row)
        times.append(t_row)
    rob = ["robustness (cases correct)"] if robust is not None else []
    return H.table(heads + rob, gaps, left=2), H.table(heads, times, left=2), n_match


def rows_table(sub: pd.DataFrame) -> str:
    recs = records(sub, ROW_COLS)
    flags = H.flags(sub).tolist()
    rows = [[r.solver, r.grid_label, r.status, f, H.num(r.cost), H.num(r.claimed_cost),
             (H.num(r.gap, "+.3%"), "" if pd.isna(r.gap) else repr(float(r.gap))),
             str(r.feasible), H.num(r.repair_scale, ".4f"), H.num(r.compute_s * 1e3, ".3g")]
            for r, f in zip(recs, flags, strict=True)]
    return H.table(["solver", "grid", "status", "flag", "verified J", "claimed J", "gap", "feasible",
                    "repair", "compute (ms)"], rows, [H._row_class(f) for f in flags], left=4)


def _summary(df: pd.DataFrame) -> str:
    summ = []
    for b in best_and_fastest(df):
        best, fast = b["best"], b["fastest"]
        summ.append([b["fixture"], H.num(b["kappa"], "g"),
                     H.num(best.cost, ".6f") if best is not None else "no optimal row",
                     f"{best.solver} {best.grid_label}" if best is not None else "",
                     f"{fast.solver} {fast.grid_label}" if fast is not None else "",
                     H.num(fast.compute_s * 1e3, ".3g") if fast is not None else ""])
    return H.table(["fixture", "kappa", "best verified J", "reached by", "fastest within 0.1 %",
                    "its compute (ms)"], summ, left=2)


def write_sweep_html(df: pd.DataFrame, results_dir: Path, out: Path, *, meta: dict, refs: list,
                     figures: dict, robust: tuple[dict, str] | None = None) -> Path:
    """`figures`: {fixture: [figure specification, ...]} and {None: [...]} for the run's own (the
    ones report.md draws as PNGs); `robust` the newest robustness run's counts and where they
    come from (bench.report.robustness)."""
    page = H.Page(f"trajbench report: {results_dir.name}")
    H.header(page, meta, out, results_dir)
    page.p("Cost is the referee's verified cost (the repaired cost where the profile broke a limit "
           "between nodes); gap = (cost - reference) / reference.", "note")
    page.h(2, "Summary").add(_summary(df))
    page.h(2, "Reference optima").add(H.references_table(refs))
    gaps, times, n = heat_tables(df, robust[0] if robust else None)
    page.h(2, f"Best gap per solver and fixture, at each solver's grid nearest N = {n}")
    page.p("Rows: by family, then by median gap; a cell is the best optimal row at the grid in "
           "the row's name. Click a header to sort.", "note").add(gaps)
    page.p(robustness_text(robust, results_dir), "note")
    page.h(2, "Median compute time per solver and fixture (ms), at the same grids").add(times)
    for fig in figures.get(None, []):
        page.h(2, "All fixtures").figure(render_plotly.render(fig), fig.name, fig.caption)
    by_fixture = dict(tuple(df.groupby("fixture", sort=False)))
    for fx in df.fixture.unique():
        page.h(2, fx, anchor=f"fixture-{fx}")
        for fig in figures.get(fx, []):
            page.figure(render_plotly.render(fig), fig.name, fig.caption)
        by_kappa = dict(tuple(by_fixture[fx].groupby("kappa", sort=False)))
        for kappa in sorted(by_kappa, reverse=True):
            page.h(3, f"{fx}, kappa = {kappa:g}: every row").add(rows_table(by_kappa[kappa]))
    return page.write(out / "report.html")
