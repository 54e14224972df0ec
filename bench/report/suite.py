"""The report of a generated suite (copp-spline): per solver, success with its 95 % interval,
travel times over the instances, compute times against copp-ra's, and the gap of every instance to
the best verified answer of that instance -- beside the rows copp's README publishes.

A row is *solved* when its status is `optimal` and the referee finds it feasible.  Tf is the
referee's time of the profile as the solver gave it (what copp publishes); the verified Tf is
after the referee's repair where the profile broke a limit between stations.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from bench.judge.row import solve_and_judge
from bench.report import html_page as H
from bench.report import render_plotly, render_png
from bench.report.common import save
from bench.report.figures import Figure, Panel, Series
from bench.report.stats import wilson
from bench.sweep.runner import make_problem
from paths import copp_spline


def _ms(x) -> str:
    return "" if x is None or not math.isfinite(x) else f"{1000 * x:.3g}"


def suite_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (solver, grid) with the suite's statistics."""
    df = df.copy()
    has = df.status.isin(["optimal", "inaccurate"]) & df.cost.notna()
    best = df[has].groupby("instance").cost.min()
    df["gap_best"] = df.cost / df.instance.map(best) - 1
    ref_t = df[df.solver.eq("copp-ra") & has].groupby("grid_label").compute_s.median()
    ref_t = float(ref_t.iloc[0]) if len(ref_t) else math.nan
    out = []
    for (solver, grid), g in df.groupby(["solver", "grid_label"], sort=False):
        n = len(g)
        solved = g.status.eq("optimal") & g.feasible.astype(bool)
        opt = g[g.status.eq("optimal") & g.travel_time.notna()]
        lo, hi = wilson(int(solved.sum()), n)
        t = g.compute_s.dropna()
        gaps = g.gap_best.dropna()
        out.append({
            "solver": solver, "grid": grid, "instances": n, "optimal": int(g.status.eq("optimal").sum()),
            "solved": int(solved.sum()), "rate": solved.mean(), "rate_lo": lo, "rate_hi": hi,
            "tf_mean": opt.travel_time.mean(), "tf_std": opt.travel_time.std(),
            "tf_verified_mean": opt.cost.mean(),
            "repair_median": opt.repair_scale.median(),
            "t_median": t.median() if len(t) else math.nan,
            "t_p90": t.quantile(0.9) if len(t) else math.nan,
            "t_ratio": (t.median() / ref_t) if len(t) and ref_t > 0 else math.nan,
            "gap_median": gaps.median() if len(gaps) else math.nan,
            "gap_p90": gaps.quantile(0.9) if len(gaps) else math.nan,
            "gap_max": gaps.max() if len(gaps) else math.nan,
            "jerk_max": g.max_jerk_ratio.max() if "max_jerk_ratio" in g else math.nan,
            "failures": "; ".join(sorted({f"{s}: {m[:60]}" for s, m in zip(
                g.status, g.message.fillna(""), strict=True) if s != "optimal"}))[:200],
        })
    return pd.DataFrame(out), df


def figures(df: pd.DataFrame) -> list[Figure]:
    """Box plots over the instances per (solver, grid): the gap to the best verified answer of
    each instance, and the compute time (log)."""
    out = []
    for name, col, what, log in (("suite_gaps", "gap_best", "gap to the best verified answer", False),
                                 ("suite_times", "compute_s", "compute time (s)", True)):
        boxes = [Series(f"{solver} {grid}", [], g[col].dropna().tolist(), "#1f77b4", mode="box",
                        hover=[f"instance {i}, {s}" for i, s in zip(
                            g.dropna(subset=[col]).instance, g.dropna(subset=[col]).status,
                            strict=True)])
                 for (solver, grid), g in df.groupby(["solver", "grid_label"], sort=False)]
        out.append(Figure(name=name, title=what, height=420, panels=[Panel(
            ylabel=what, yscale="log" if log else "linear", series=boxes)]))
    return out


def write_suite_html(table: pd.DataFrame, df: pd.DataFrame, out: Path, title: str,
                     meta: dict, results_dir: Path) -> Path:
    """report.html of a suite: provenance, the statistics table (sortable), the rows copp
    publishes, and box plots of gaps and compute times (hover: the instance)."""
    page = H.Page(f"trajbench suite report: {title}")
    H.header(page, meta, out, results_dir)
    page.p("Solved = status optimal and feasible between stations as well; Tf is the referee's "
           "time of the profile as given, verified Tf after its repair; gap to the best verified "
           "answer of the same instance.", "note")
    page.h(2, "Per solver and grid").add(H.df_table(table.drop(columns=["failures"]), left=2))
    page.h(2, "Published by copp's README (another machine: compare as ratios)")
    page.add(H.df_table(pd.DataFrame(copp_spline.PUBLISHED), left=2))
    for fig in figures(df):
        page.h(2, fig.title).figure(render_plotly.render(fig, title=False), fig.name)
    return page.write(out / "report.html")


def write_suite_report(df: pd.DataFrame, out: Path, title: str,
                       html_header: tuple[dict, Path] | None = None) -> Path:
    """report.md (and report.html, given the run's (meta, results directory))."""
    table, df = suite_table(df)
    if html_header is not None:
        write_suite_html(table, df, out, title, *html_header)
    seed = int(df.seed.dropna().iloc[0]) if df.seed.notna().any() else None
    md = [f"# trajbench suite report: {title}", "",
          f"Suite `{df.suite.dropna().iloc[0]}`, seed {seed}, {df.instance.nunique()} instances, "
          "7 joints, kinematic limits only, 1001 stations.  *Solved* = status `optimal` and the "
          "referee finds the profile feasible between stations as well (limits within 0.1 %).  "
          "Tf is the referee's time of the profile as given; verified Tf is after its repair.  "
          "Gap: to the best verified answer of the same instance.", "",
          "| solver | grid | solved | 95 % CI | optimal | Tf mean ± std (s) | verified Tf (s) | "
          "median repair | t median (ms) | t p90 (ms) | t / copp-ra | gap median | gap p90 | "
          "gap max |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in table.itertuples():
        md.append(f"| {r.solver} | {r.grid} | {r.solved}/{r.instances} ({r.rate:.0%}) | "
                  f"{r.rate_lo:.0%}–{r.rate_hi:.0%} | {r.optimal} | {r.tf_mean:.4f} ± {r.tf_std:.4f} | "
                  f"{r.tf_verified_mean:.4f} | {r.repair_median:.4f} | {_ms(r.t_median)} | "
                  f"{_ms(r.t_p90)} | {r.t_ratio:.3g} | {r.gap_median:+.3%} | {r.gap_p90:+.3%} | "
                  f"{r.gap_max:+.3%} |")
    md += ["", "Published by copp's README (Intel Ultra 9 285K, 100 instances of copp's own "
           "generator; compare travel times as distributions and compute times as a ratio):", "",
           "| copp solver | as here | time (ms) | Tf (s) | time / TOPP2-RA |", "|---|---|---|---|---|"]
    ra = copp_spline.PUBLISHED[0]["time_ms"]
    for p in copp_spline.PUBLISHED:
        sd = f" ± {p['time_ms_std']}" if p["time_ms_std"] else ""
        tsd = f" ± {p['tf_std']}" if p["tf_std"] else ""
        md.append(f"| {p['as']} | {p['solver']} | {p['time_ms']}{sd} | {p['tf_mean']}{tsd} | "
                  f"{p['time_ms'] / ra:.3g} |")
    if df.suite.eq(copp_spline.NAME3).any():
        md += third_order_md(df, table)
    bad = table[table.failures != ""]
    if len(bad):
        md += ["", "Not optimal (status: first words of the message):", ""]
        md += [f"- {r.solver} {r.grid}: {r.failures}" for r in bad.itertuples()]
    for fig in figures(df):  # the same figures as report.html's
        save(render_png.render(fig), out / f"{fig.name}.png")
        md += ["", f"![{fig.title}]({fig.name}.png)"]
    f = out / "report.md"
    f.write_text("\n".join(md) + "\n")
    return f


def second_order_times(seed: int, instances, grid: int) -> dict[int, tuple[float, float]]:
    """copp-ra's time on each instance without its jerk limits, as given and verified: Tf3/Tf2's
    denominators, solved here (a millisecond each) so a third-order run needs no second-order
    rows."""
    out = {}
    for i in instances:
        name = copp_spline.fixture_name(seed, int(i))
        row, _ = solve_and_judge(make_problem(name, 1.0), "copp-ra", name, grid=grid, warmup=False)
        ok = row["status"] == "optimal"
        out[int(i)] = (row["travel_time"], row["cost"]) if ok else (math.nan, math.nan)
    return out


def third_order_md(df: pd.DataFrame, table: pd.DataFrame) -> list[str]:
    """Tf3/Tf2 per solver (verified and as given) beside copp's published ratio, and the worst
    jerk the referee finds between stations."""
    seed = int(df.seed.dropna().iloc[0])
    md = ["", "Third order: Tf3 / Tf2 = the solver's time with the jerk limits over copp-ra's "
          "time on the same instance without them, both as given or both verified (mean over the "
          "instances it solved); "
          "max jerk ratio = the worst joint jerk between stations over its limit.", "",
          "| solver | grid | Tf3/Tf2 as given | Tf3/Tf2 verified | max jerk ratio |",
          "|---|---|---|---|---|"]
    for (solver, grid), g in df.groupby(["solver", "grid"], sort=False):
        tf2 = second_order_times(seed, sorted(g.instance.dropna().unique()), int(grid))
        ok = g[g.status.isin(["optimal", "inaccurate"]) & g.cost.notna()]
        den = np.array([tf2.get(int(i), (math.nan, math.nan)) for i in ok.instance]).reshape(-1, 2)
        given = float(np.mean(ok.travel_time.to_numpy() / den[:, 0]))
        verified = float(np.mean(ok.cost.to_numpy() / den[:, 1]))
        jerk = g.max_jerk_ratio.max()
        md.append(f"| {solver} | {grid} | {given:.4f} | {verified:.4f} | {jerk:.3f} |")
    tf2 = copp_spline.PUBLISHED[0]["tf_mean"]  # copp's TOPP2-RA
    md += ["", "copp's README publishes, on its own instances: " + ", ".join(
        f"{p['as']} Tf {p['tf_mean']} ({p['tf_mean'] / tf2:.4f} of TOPP2-RA's {tf2})"
        for p in copp_spline.PUBLISHED3) + "."]
    return md

