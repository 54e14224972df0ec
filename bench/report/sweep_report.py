"""report.md and its plots from a results directory (rebuildable: `trajbench report DIR`)."""

from __future__ import annotations

import csv
import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from bench import ROOT
from bench.judge.referee import dense_profile
from bench.report import render_png, sweep_figures
from bench.report.common import DeferredSaves, family, records, solver_styles, timing_note
from bench.report.common import fmt as _fmt
from bench.report.robustness import latest_robustness, robustness_text, write_robustness_report
from bench.report.suite import write_suite_report
from bench.report.summary import summary_md
from bench.report.sweep_figures import ROW_COLS
from bench.report.sweep_html import heat_rows, write_sweep_html
from bench.store.provenance import read_json
from bench.store.schema import COLUMNS, profile_file, read_results, results_file, write_parquet
from bench.store.table import ResultsError, warn, writable_dir
from bench.sweep.runner import make_problem


def _load(results_dir: Path) -> pd.DataFrame:
    rows = read_results(results_dir)  # validated: a bad CSV row is named and left out
    if not rows:
        raise ResultsError(f"{results_file(results_dir)}: no valid result rows to report")
    if results_file(results_dir).suffix == ".csv":  # the parquet is derived from the CSV: refresh it
        try:
            write_parquet(rows, results_dir / "results.parquet")
        except OSError as e:  # a read-only copy of a run still gets its report
            warn(f"{results_dir / 'results.parquet'}: not written ({e.strerror or e})")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS)
    w.writeheader()
    w.writerows(rows)
    buf.seek(0)
    df = pd.read_csv(buf)  # read back as pandas types it (numbers, booleans, empty = NaN)
    df["nv"] = df["nv"].astype("Int64")
    df["grid_label"] = [(f"{g}x{n}" if pd.notna(n) else f"{g}") + (f" tol={t:g}" if pd.notna(t) else "")
                        for g, n, t in zip(df.grid, df.nv, df.tol, strict=True)]
    # a solver run at several stopping tolerances draws a line per tolerance
    df["line"] = [s if pd.isna(t) else f"{s} tol={t:g}" for s, t in zip(df.solver, df.tol, strict=True)]
    return df


def _best_rows(df: pd.DataFrame) -> pd.DataFrame:
    ok = df[df.status.eq("optimal") & df.cost.notna()]
    fam = ok.solver.map(family)
    return ok.assign(family=fam).sort_values("cost").groupby(["fixture", "kappa", "family"]).head(1)


def _profile(results_dir: Path, key: str):
    f = profile_file(results_dir, key)
    if not f.exists():
        return None
    try:  # a profile cut off by a kill or a full disk: named, and the plot goes without it
        with np.load(f) as d:
            s, sd = np.asarray(d["s"], float), np.asarray(d["sd"], float)
            sdd = np.asarray(d["sdd"], float) if "sdd" in d else None  # third order keeps its s''
        if s.ndim != 1 or s.shape != sd.shape or len(s) < 2:
            raise ValueError(f"arrays of shapes {s.shape} and {sd.shape}")
        if not (np.isfinite(s).all() and np.isfinite(sd).all()):
            raise ValueError("values that are not finite")
        if sdd is not None and (sdd.shape != s.shape or not np.isfinite(sdd).all()):
            raise ValueError("an s'' that does not match the nodes")
        return s, sd, sdd
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        warn(f"{f}: unreadable profile ({type(e).__name__}: {e}); the plots go without it")
        return None


def best_profiles(df, results_dir, fixture, kappa, best=None, problems=None):
    """(problem, [(row, (s, s', s'' or None), dense samples)]) of the best optimal row per family,
    or None when there is none or the run kept no profiles; the PNG and the HTML plots both draw
    these (write_report makes them once).  `best`: _best_rows(df), when already known;
    `problems`: meta.json's, each problem's limits and [[paths]] spec (the fixture alone without)."""
    best = _best_rows(df) if best is None else best
    best = best[(best.fixture == fixture) & (best.kappa == kappa)]
    if best.empty:
        return None
    profiles = [(r, _profile(results_dir, r.key)) for _, r in best.iterrows()]
    profiles = [(r, p) for r, p in profiles if p is not None]
    if not profiles:  # a sweep run without saving profiles
        return None
    spec = (problems or {}).get(fixture)
    try:
        pr = make_problem(fixture, kappa, **spec) if isinstance(spec, dict) else \
            make_problem(fixture, kappa)
    except (ValueError, TypeError) as e:  # a [[paths]] entry of a meta.json without its spec
        warn(f"{results_dir / 'meta.json'}: no problem for {fixture} ({e}); its plots go without it")
        return None
    return pr, [(r, p, dense_profile(pr, p[0], p[1], sdd=p[2])) for r, p in profiles]


def default_report_dir(results_dir: str | Path) -> Path:
    """reports/<run> for a run in the checkout's results/ (where `run` puts it), else DIR/report:
    a report is never written outside the results folder or the --out given."""
    results_dir = Path(results_dir)
    if results_dir.resolve().parent == (ROOT / "results").resolve():
        return ROOT / "reports" / results_dir.name
    return results_dir / "report"


REF_NUMBERS = ("cost", "second_cost", "disagreement", "richardson", "spread")


def _references(results_dir: Path, gone: str) -> list[dict]:
    """references.json's entries; one without a fixture and a kappa is named and left out."""
    refs = read_json(results_dir / "references.json", list, gone) or []
    keep = []
    for i, r in enumerate(refs):
        try:
            if not isinstance(r, dict) or not isinstance(r.get("fixture"), str):
                raise ValueError("no fixture")
            for k in ("kappa", *REF_NUMBERS):
                v = r.get(k)
                if not (v is None and k != "kappa" or isinstance(v, int | float)
                        and not isinstance(v, bool)):
                    raise ValueError(f"{k} = {str(v)[:40]!r} is not a number")
            if not isinstance(r.get("flags", []), list):
                raise ValueError("flags is not a list")
            keep.append(r)
        except (KeyError, TypeError, ValueError) as e:
            warn(f"{results_dir / 'references.json'}: entry {i + 1}: unusable ({e}); left out")
    return keep


def _suite_report(df: pd.DataFrame, out: Path, results_dir: Path, meta: dict) -> Path:
    """The robustness suite's case x solver report, or a generated suite's statistics."""
    if df.suite.eq("robustness").any():
        return write_robustness_report(df[df.suite.eq("robustness")], out, results_dir.name,
                                       html_header=(meta, results_dir))
    return write_suite_report(df[df.suite.notna()], out, results_dir.name,
                              html_header=(meta, results_dir))


def figures(df: pd.DataFrame, profs: dict) -> dict:
    """{fixture: [its figures], None: [the run's]}: the specifications both reports draw."""
    styles = solver_styles(df.solver.unique())
    kappas = sorted(df.kappa.unique(), reverse=True)
    out = {None: [sweep_figures.gap_vs_grid(df, styles)]}
    for fx in df.fixture.unique():
        out[fx] = [sweep_figures.pareto(df, fx, styles)]
        for kappa in kappas:
            if profs.get((fx, kappa)) is not None:
                out[fx] += sweep_figures.profiles(profs[fx, kappa], fx, kappa, styles)
    return out


def _md_figure(fig, out: Path, pngs: DeferredSaves) -> list[str]:
    """The figure's PNG, drawn by `pngs` (in a child, beside the HTML report); the costliest
    (rough seconds, measured on the 168-row run) go first."""
    cost = 1.0 + 0.1 * len(fig.panels)
    pngs.later(lambda: [render_png.render(fig)], [out / f"{fig.name}.png"], cost=cost)
    return [f"![{fig.title}]({fig.name}.png)", ""] + ([f"*{fig.caption}*", ""] if fig.caption else [])


def _md_fixtures(df: pd.DataFrame, figs: dict, out: Path, pngs: DeferredSaves) -> list[str]:
    """Per fixture its figures, then its rows per kappa."""
    md = []
    kappas = sorted(df.kappa.unique(), reverse=True)
    groups = dict(tuple(df.groupby(["fixture", "kappa"], sort=False)))
    for fx in df.fixture.unique():
        md += [f"## {fx}", ""]
        for fig in figs.get(fx, []):
            md += _md_figure(fig, out, pngs)
        for kappa in kappas:
            md += [f"### {fx}, kappa = {kappa:g}: every row", "", "| solver | grid | status | "
                   "verified J | claimed J | gap | feasible | repair | compute (ms) |",
                   "|---|---|---|---|---|---|---|---|---|"]
            sub = groups.get((fx, kappa), df.iloc[:0])
            for r in records(sub, ROW_COLS):
                md.append(f"| {r.solver} | {r.grid_label} | {r.status} | {_fmt(r.cost)} | "
                          f"{_fmt(r.claimed_cost)} | {_fmt(r.gap, '+.3%')} | {r.feasible} | "
                          f"{_fmt(r.repair_scale, '.4f')} | {_fmt(r.compute_s * 1e3, '.2f')} |")
            md.append("")
    return md


def _md_heat(df: pd.DataFrame) -> list[str]:
    """The gap table of report.html: each solver at its grid nearest the common one."""
    n, cols, rows = heat_rows(df)
    md = [f"## Best gap per solver and fixture, at each solver's grid nearest N = {n}", "",
          "Rows by family, then by median gap; a cell: the best optimal row at the row's grid, "
          "and its median compute time.", "",
          "| solver (its grid) | family | " + " | ".join(f"{fx} k={k:g}" for fx, k in cols) + " |",
          "|---|---|" + "---|" * len(cols)]
    for r in rows:
        cells = [(f"{r['gaps'][c]:+.3%}" if c in r["gaps"] else r["status"].get(c, "no optimal row"))
                 + (f", {r['times'][c] * 1e3:.3g} ms" if c in r["times"] else "") for c in cols]
        md.append(f"| {r['label']} | {r['family']} | " + " | ".join(cells) + " |")
    return md + [""]


def _md_joint_selection(df: pd.DataFrame) -> list[str]:
    md = ["## Joint selection (Criterion 1, eq. 18)", "",
          "| fixture | kappa | grid | sums of abs. differences (deg) | verified J per reference joint "
          "| criterion's pick | best joint | agree |", "|---|---|---|---|---|---|---|---|"]
    sa = df[df.solver.eq("singh-all") & df.joint_costs_verified.notna()]
    for _, r in sa.iterrows():
        costs = {int(k): v for k, v in json.loads(r.joint_costs_verified).items()}
        finite = {k: v for k, v in costs.items() if v is not None}
        best = min(finite, key=finite.get) if finite else None
        sums = json.loads(r.abs_diff_sums_deg)
        pick = int(r.criterion_joint)
        md.append(f"| {r.fixture} | {r.kappa:g} | {r.grid_label} | "
                  f"{', '.join(f'{x:.2f}' for x in sums)} | "
                  f"{', '.join(f'{k}: {_fmt(v)}' for k, v in sorted(costs.items()))} | "
                  f"{pick} | {best} | {'yes' if best == pick else 'no'} |")
    return md


def _md_head(df, results_dir: Path, meta: dict, refs: list, robust) -> list[str]:
    md = [f"# trajbench report: {results_dir.name}", ""] + summary_md(df)
    md += [robustness_text(robust, results_dir, df.solver.unique()), ""]
    md += ["The interactive report (hover, zoom, sortable tables, offline): "
           "[report.html](report.html).", ""]
    m = meta.get("machine") if isinstance(meta.get("machine"), dict) else {}
    md += [f"Machine: {m.get('cpu', '?')}, {m.get('cores', '?')} cores; commit "
           f"`{str(meta.get('git_commit') or '?')[:10]}`; {meta.get('start', '?')} to {meta.get('end', '?')}."
           + (f" Timings: {timing_note(meta)}" if timing_note(meta) else ""), ""]
    md += ["Cost is the referee's verified cost (the repaired cost where the profile broke a limit "
           "between nodes); gap = (cost - reference) / reference.", ""]
    md += ["## Reference optima", "", "| fixture | kappa | reference J | second method | its J | "
           "disagreement | Richardson | spread | flag |", "|---|---|---|---|---|---|---|---|---|"]
    for r in refs:
        flag = "**FLAGGED** " + "; ".join(map(str, r.get("flags") or [])) if r.get("flagged") else "ok"
        md.append(f"| {r['fixture']} | {r['kappa']:g} | {_fmt(r.get('cost'), '.6f')} | "
                  f"{r.get('second_method', '')} | {_fmt(r.get('second_cost'), '.6f')} | "
                  f"{_fmt(r.get('disagreement'), '.2e')} | {_fmt(r.get('richardson'), '.6f')} | "
                  f"{_fmt(r.get('spread'), '.3%')} | {flag} |")
    return md + [""]


def write_report(results_dir: str | Path, reports_dir: str | Path | None = None) -> Path:
    results_dir = Path(results_dir)
    if not results_file(results_dir).is_file():
        raise ResultsError(f"{results_dir}: no results.csv (nor results.parquet)")
    out = Path(reports_dir) if reports_dir else default_report_dir(results_dir)
    writable_dir(out, "--out" if reports_dir else "report")
    df = _load(results_dir)
    gone = "the report goes without it"
    meta = read_json(results_dir / "meta.json", dict, gone) or {}
    refs = _references(results_dir, gone)
    out.mkdir(parents=True, exist_ok=True)
    if df.suite.notna().any():  # a suite has a report of its own
        return _suite_report(df, out, results_dir, meta)
    robust = latest_robustness(results_dir.parent)
    best = _best_rows(df)  # the profiles of the best rows, once for the PNGs and the HTML
    pairs = list(dict.fromkeys(zip(best.fixture, best.kappa, strict=True)))
    problems = meta.get("problems") if isinstance(meta.get("problems"), dict) else None
    profs = {(fx, k): best_profiles(df, results_dir, fx, k, best, problems) for fx, k in pairs}
    figs = figures(df, profs)  # each figure once: a PNG for report.md, a plot in report.html
    pngs = DeferredSaves()  # the PNGs are built and drawn beside the HTML report
    md = _md_head(df, results_dir, meta, refs, robust) + _md_heat(df)
    for fig in figs[None]:
        md += [f"## {fig.title}", ""] + _md_figure(fig, out, pngs)
    md += _md_fixtures(df, figs, out, pngs) + _md_joint_selection(df)
    pngs.start()
    try:
        write_sweep_html(df, results_dir, out, meta=meta, refs=refs, figures=figs, robust=robust)
    finally:
        pngs.finish()
    (out / "report.md").write_text("\n".join(md) + "\n")
    return out / "report.md"
