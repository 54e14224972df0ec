"""The criterion study's figures, each specified once (bench.report.figures) and drawn by both
criterion.md (PNG) and report.html (plotly): the mechanism, the regret CDF and the hit rate of
each rule against the grid."""

from __future__ import annotations

import json
import math

import numpy as np

from bench.criterion.analysis import BASE_GRID
from bench.criterion.rules import EXACT_RANDOM, RULES
from bench.report.common import DASHES, SYMBOLS
from bench.report.figures import Figure, Panel, Series

# one colour per rule (matplotlib's tab10): a handful of rules, always in this order
TAB10 = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
         "#bcbd22", "#17becf"]
REGRET_FLOOR = 1e-5  # a regret of 0 (the best joint) plotted at 1e-3 % on the log axes


def _style(i: int) -> dict:
    return {"color": TAB10[i % len(TAB10)], "marker": SYMBOLS[i % len(SYMBOLS)],
            "dash": DASHES[i % len(DASHES)]}


def mechanism(rows: list[dict]) -> tuple[Figure | None, float | None]:
    """Per path and joint, the share of its levels under the velocity-limit curve against its
    regret (kappa = 1 at 80 x 80, or the study's middle grid), and how often the largest-share
    joint is the best one (None, None without kappa = 1 rows)."""
    grids = sorted({int(r["grid"]) for r in rows if r["kappa"] == 1.0})
    if not grids:
        return None, None
    grid = BASE_GRID[0] if BASE_GRID[0] in grids else grids[len(grids) // 2]
    sub = [r for r in rows if r["kappa"] == 1.0 and int(r["grid"]) == grid and r["best_joint"]]
    pts = {True: ([], [], []), False: ([], [], [])}
    wins = 0
    for r in sub:
        shares = {int(k): v for k, v in json.loads(r["shares"]).items()}
        costs, b = r["joint_costs"], r["best_joint"]
        for j, c in costs.items():
            if c is not None and j in shares:
                x, y, hover = pts[j == b]
                x.append(shares[j])
                y.append(max((c - costs[b]) / costs[b], REGRET_FLOOR) * 100)
                hover.append(f"path {r['path']}, joint {j}")
        wins += max(shares, key=shares.get) == b
    rate = wins / len(sub) if sub else math.nan
    p = Panel(xlabel="share of the joint's velocity levels at or below the velocity-limit curve",
              ylabel="regret of the joint as reference (%, log)", yscale="log")
    for best, name, color in ((False, "other joints", TAB10[0]),
                              (True, "best joint (plotted at 1e-3 %)", TAB10[3])):
        x, y, hover = pts[best]
        p.series.append(Series(name, x, y, color, mode="markers", size=4, hover=hover))
    return Figure(name="mechanism", panels=[p], height=480,
                  title=f"the mechanism ({grid}x{grid}): largest share best on {rate:.0%} of "
                        f"{len(sub)} paths"), rate


def regret_cdf(summary: list[dict]) -> Figure:
    """Per kappa, the share of paths whose regret is at most x, a step line per rule."""
    kappas = sorted({s["kappa"] for s in summary}, reverse=True)
    grids = sorted({s["grid"] for s in summary})
    g = 80 if 80 in grids else grids[-1]
    rules = list(dict.fromkeys(s["rule"] for s in summary))
    panels = []
    for kappa in kappas:
        p = Panel(title=f"kappa = {kappa:g}, grid {g}", xscale="log",
                  xlabel="regret (%, log; 0 plotted at 1e-3 %)", ylabel="fraction of paths")
        for s in summary:
            if s["kappa"] == kappa and s["grid"] == g and s["regrets"] and s["ranking"] == "verified":
                x = np.sort(np.maximum(s["regrets"], REGRET_FLOOR)) * 100
                y = np.arange(1, len(x) + 1) / len(x)
                # a step after each point: (x_i, y_i-1) then (x_i, y_i)
                xs, ys = np.repeat(x, 2), np.concatenate([[0.0], np.repeat(y, 2)[:-1]])
                st = _style(rules.index(s["rule"]))
                p.series.append(Series(s["rule"], xs.tolist(), ys.tolist(), st["color"],
                                       mode="lines", dash=st["dash"], group=s["rule"]))
        panels.append(p)
    return Figure(name="regret_cdf", title="regret of each rule's joint: CDF over the paths",
                  panels=panels, columns=len(panels), height=420, legend_title="rule")


def hit_rate(summary: list[dict]) -> Figure:
    """Per kappa, each rule's hit rate against the grid with its 95 % Wilson interval."""
    kappas = sorted({s["kappa"] for s in summary}, reverse=True)
    panels = []
    for kappa in kappas:
        p = Panel(title=f"kappa = {kappa:g}", xscale="log", xlabel="Np (grid Np x Nv)",
                  ylabel="hit rate (%, verified ranking)", ylim=(-3.0, 103.0))
        for i, rule in enumerate([*RULES, EXACT_RANDOM]):
            ss = [s for s in summary if s["kappa"] == kappa and s["rule"] == rule
                  and s["ranking"] == "verified"]
            if not ss:
                continue
            st = _style(i)
            y = [100 * s["hit_rate"] for s in ss]
            p.series.append(Series(
                rule, [float(s["grid"]) for s in ss], y, st["color"], marker=st["marker"],
                dash=st["dash"], group=rule,
                err_lo=[max(0.0, v - 100 * s["ci_lo"]) for v, s in zip(y, ss, strict=True)],
                err_hi=[max(0.0, 100 * s["ci_hi"] - v) for v, s in zip(y, ss, strict=True)],
                hover=[f"{rule}: {s['hit_rate']:.1%} (95 %: {s['ci_lo']:.1%}-{s['ci_hi']:.1%}), "
                       f"n = {s['n']}" for s in ss]))
        panels.append(p)
    return Figure(name="hit_rate_vs_grid", title="hit rate of each rule against the grid",
                  panels=panels, columns=len(panels), height=440, legend_title="rule")
