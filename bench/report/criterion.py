"""The criterion study's report: criterion.md with its tables, the mechanism, regret and hit-rate
plots, and the source paper's examples beside what the study finds."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from bench.criterion.analysis import SENSITIVITY_RULES, load_rows, sensitivity_table, summarise
from bench.criterion.rules import EXACT_RANDOM
from bench.report import criterion_figures, render_plotly, render_png
from bench.report import html_page as H
from bench.report.common import save
from bench.store.provenance import read_json

# The source paper's two examples (Tables 2-3, 80 x 80 and 50 x 50, time-optimal): per joint as
# i*, (sum of absolute angle differences in degrees, modified Singh cost in s)
PAPER_EXAMPLES = {1: {1: (15.2207, 0.2580), 2: (28.8829, 0.3997), 3: (19.0677, 0.2971)},
                  2: {1: (11.7408, 0.4300), 2: (11.0382, 0.3996), 3: (11.9253, 0.4367)}}


def paper_beside_us(rows: list[dict], summary: list[dict]) -> list[str]:
    """The report's section "What the source paper shows and what we find"."""
    md = ["## What the source paper shows and what we find", ""]
    for ex, joints in PAPER_EXAMPLES.items():
        low = min(joints, key=lambda j: joints[j][0])
        best = min(joints, key=lambda j: joints[j][1])
        costs = [c for _, c in joints.values()]
        md.append(f"- Paper, Example {ex}: Criterion 1's joint (lowest sum: joint {low}) is "
                  f"{'the best' if low == best else 'not the best'} reference joint; the joints' "
                  f"costs spread by {max(costs) / min(costs) - 1:.0%}.")
    spreads = []
    for r in rows:
        c = [v for v in r["joint_costs"].values() if v is not None]
        if len(c) > 1:
            spreads.append(max(c) / min(c) - 1)
    if spreads:
        md.append(f"- Here, over {len(rows)} (path, kappa, grid) rows: the joints' verified costs "
                  f"spread by a median {np.median(spreads):.1%} (p90 {np.percentile(spreads, 90):.1%}"
                  f", max {max(spreads):.1%}).")
    for s in summary:
        if s["rule"] in ("criterion-1", "criterion-1-strict", "largest-sum", EXACT_RANDOM) \
                and s["ranking"] == "verified":
            md.append(f"- kappa {s['kappa']:g}, {s['grid']}x{s['nv']}: {s['rule']} hits "
                      f"{s['hit_rate']:.1%} ({s['ci_lo']:.1%}–{s['ci_hi']:.1%}).")
    md += ["- Why no convention reproduces the paper, from what it states: it gives neither its "
           "paths' coordinates nor its velocity limits, and its example tables are two paths; its "
           "eq. 16 makes the other joints' velocities depend on the whole future and its eq. 9 "
           "lacks the 1/dt, so its DP is not fully defined; its Example 1 claims a time (0.2580 s) "
           "below its own phase-plane optimum (0.2655 s), which a DP checked only at its nodes can "
           "do and a referee that checks between nodes does not allow.", ""]
    return md


def write_criterion_report(csv_file: str | Path, report_dir: str | Path,
                           variants: dict[str, Path] | None = None) -> Path:
    rows = load_rows(csv_file)
    summary = summarise(rows)
    report_dir = Path(report_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    study = read_json(Path(csv_file).parent / "study.json", dict, "the report goes without it") or {}
    md = _summary_md(rows, summary, study)
    if variants:
        md += _sensitivity_md(rows, variants)
    mech, rate = criterion_figures.mechanism(rows)
    figs = [criterion_figures.hit_rate(summary), criterion_figures.regret_cdf(summary)]
    if mech is not None:
        figs.append(mech)
        md += [f"The mechanism (base case): the joint with the largest share of levels under the "
               f"velocity-limit curve is the best reference joint on {rate:.1%} of the paths.", "",
               "![mechanism](mechanism.png)", ""]
    md += paper_beside_us(rows, summary)
    # compute saved by solving one joint instead of all
    tp = np.array([float(r["time_pick_s"]) for r in rows])
    ta = np.array([float(r["time_all_s"]) for r in rows])
    md += ["", f"Compute: solving only Criterion 1's joint takes a median {np.median(tp) * 1e3:.2f} ms "
           f"per (path, kappa, grid) against {np.median(ta) * 1e3:.2f} ms for every joint: "
           f"ratio {np.median(tp / ta):.2f} (saves {1 - np.median(tp / ta):.0%}).", ""]
    md += ["![regret](regret_cdf.png)", "", "![hit rate](hit_rate_vs_grid.png)", ""]
    for fig in figs:  # the same figures, as PNGs here and as plots in report.html
        save(render_png.render(fig), report_dir / f"{fig.name}.png")
    (report_dir / "criterion.md").write_text("\n".join(md) + "\n")
    write_criterion_html(summary, study, report_dir, Path(csv_file), figs, md[:4])
    (report_dir / "criterion_summary.json").write_text(json.dumps(
        [{k: v for k, v in s.items() if k != "regrets"} for s in summary], indent=1))
    return report_dir / "criterion.md"


def write_criterion_html(summary: list[dict], study: dict, report_dir: Path, csv_file: Path,
                         figs: list, head: list[str]) -> Path:
    """report.html of the study: its headline, the figures of criterion.md, the summary table
    (sortable) and the study's parameters."""
    page = H.Page(head[0].lstrip("# "))
    rel = os.path.relpath(csv_file, report_dir)
    page.add(f'<p>Data: <a href="{H.esc(rel)}">{H.esc(csv_file.name)}</a> · '
             '<a href="criterion.md">criterion.md</a></p>')
    for line in head[1:]:
        if line:
            page.p(line.replace("**", ""))
    for fig in figs:
        page.h(2, fig.title).figure(render_plotly.render(fig, title=False), fig.name, fig.caption)
    cols = ["kappa", "grid", "nv", "ranking", "rule", "n", "hit_rate", "ci_lo", "ci_hi",
            "regret_median", "regret_p90", "regret_max", "gap_median", "no_profile"]
    page.h(2, "Hit rate, regret and gap per (kappa, grid, ranking, rule)")
    page.add(H.df_table(pd.DataFrame([{c: s[c] for c in cols} for s in summary]), left=5))
    page.h(2, "The study's parameters")
    page.add(H.table(["", ""], [[k, json.dumps(v)] for k, v in study.items()], left=2,
                     sortable=False))
    return page.write(report_dir / "report.html")


def _summary_md(rows: list[dict], summary: list[dict], study: dict) -> list[str]:
    """The title, the headline and the table of every (kappa, grid, ranking, rule)."""
    npaths = len({r["path"] for r in rows})
    robot = study.get("robot", "delta")
    joints = len(json.loads(rows[0]["abs_diff_sums_deg"])) if rows else 0
    md = [f"# Joint selection study: {npaths} random paths, {robot} ({joints} joints)", "",
          "Hit = the rule's joint is the best reference joint (lowest verified cost of the modified "
          "Singh DP); regret = (cost of pick - cost of best joint) / cost of best joint; 95 % Wilson "
          "intervals.", "",
          "| kappa | grid | ranking | rule | n | hit rate | 95 % CI | median regret | p90 regret | "
          "max regret | median gap to optimum |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    head = [s for s in summary if s["kappa"] == max(x["kappa"] for x in summary)
            and s["ranking"] == "verified"]
    if head:
        g = min({s["grid"] for s in head}, key=lambda x: abs(x - 80))
        by = {s["rule"]: s for s in head if s["grid"] == g}
        c1, ls = by.get("criterion-1"), by.get("largest-sum")
        if c1 and ls:
            md[2:2] = [f"**Headline** ({robot}, {joints} candidate reference joints, grid {g}x"
                       f"{c1['nv']}, kappa = {c1['kappa']:g}, {c1['n']} paths): Criterion 1 picks the "
                       f"best joint on {c1['hit_rate']:.1%} ({c1['ci_lo']:.1%}–{c1['ci_hi']:.1%}) of "
                       f"the paths, the largest-sum rule on {ls['hit_rate']:.1%} ({ls['ci_lo']:.1%}–"
                       f"{ls['ci_hi']:.1%}); a uniform random pick would hit 1/{joints} = "
                       f"{1 / joints:.1%} where every joint is usable.", ""]
    for s in summary:
        md.append(f"| {s['kappa']:g} | {s['grid']}x{s['nv']} | {s['ranking']} | {s['rule']} | {s['n']} | "
                  f"{s['hit_rate']:.1%} | {s['ci_lo']:.1%}–{s['ci_hi']:.1%} | "
                  f"{s['regret_median']:.2%} | {s['regret_p90']:.2%} | {s['regret_max']:.2%} | "
                  f"{s['gap_median']:.2%} |")
    profiles = sum(len(r["joint_costs"]) for r in rows)
    repaired = sum(int(r["repaired"]) for r in rows)
    md += ["", f"DP profiles the referee had to repair (limits broken between nodes): {repaired} of "
           f"{profiles} ({repaired / max(profiles, 1):.1%}); segment time: "
           f"{study.get('segment_time', 'eq15')} form (`path`: 2 ds / (s'_k + s'_k+1), what the "
           "referee judges; `eq15`: the paper's joint form).  Ranking `verified`: by the referee's "
           "costs; `claimed`: by the DP's own.", ""]
    return md


def _sensitivity_md(rows: list[dict], variants: dict[str, Path]) -> list[str]:
    md = ["## Sensitivity (verified ranking, hit rates with 95 % Wilson intervals)", "",
          "| variant | paths | DP profiles repaired | " + " | ".join(SENSITIVITY_RULES) + " |",
          "|---|---|---|" + "---|" * len(SENSITIVITY_RULES)]
    for v in sensitivity_table(rows, variants):
        cells = [f"{v[r][0]:.1%} ({v[r][1]:.0%}–{v[r][2]:.0%})" if r in v else ""
                 for r in SENSITIVITY_RULES]
        md.append(f"| {v['variant']} | {v['n']} | {v['repaired']:.1%} | " + " | ".join(cells) + " |")
    return md + [""]
