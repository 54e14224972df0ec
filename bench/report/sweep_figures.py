"""A sweep's figures, each specified once (bench.report.figures) and drawn by both reports: per
fixture the Pareto plot (gap to the reference against compute time), the torques and the phase
plane of the best answer per family, and the gap against the grid."""

from __future__ import annotations

import functools
import math

import numpy as np
import pandas as pd

from bench.report.common import line_style, records
from bench.report.figures import Figure, HLine, Label, Panel, Series, symlog, symlog_inv, symlog_ticks
from bench.report.html_page import flags, num

ROW_COLS = ["key", "solver", "line", "grid_label", "status", "cost", "claimed_cost", "gap",
            "feasible", "repair_scale", "compute_s"]  # what the hovers and the tables show
MAX_POINTS = 600  # per profile trace: the page and the PNG stay small, the curve's shape stays
CAP = 1000.0  # %: a gap beyond it (or none: no verified cost) is drawn off scale, at the top
FILL = {"ok": "filled", "repaired": "rim", "inaccurate": "hollow-dot"}  # anything else: hollow


def line_styles(df: pd.DataFrame, styles: dict) -> dict[str, tuple[str, str, str]]:
    """{line: (colour, marker, dash)}: a line is a solver's parameter set (its tolerance); the
    solver's colour, a marker and a dash per set."""
    out, seen = {}, {}
    rank = {name: i for i, name in enumerate(styles)}  # the registry's order: the legend's
    pairs = sorted(dict.fromkeys(zip(df.line, df.solver, strict=True)),
                   key=lambda p: (rank[p[1]], p[0] != p[1], p[0]))
    for line, solver in pairs:
        k = seen[solver] = seen.get(solver, -1) + 1
        out[line] = (styles[solver]["color"], *line_style(styles[solver], k))
    return out


def _hover(r, f: str, gap: float) -> str:
    return (f"<b>{r.solver}</b> {r.grid_label}<br>status {r.status} ({f})<br>verified J "
            f"{num(r.cost, '.6f')}<br>claimed J {num(r.claimed_cost, '.6f')}<br>gap "
            f"{num(gap, '+.4g')} %<br>repair {num(r.repair_scale, '.4f')}<br>compute "
            f"{num(r.compute_s * 1e3, '.3g')} ms")


def plotted_gap(sub: pd.DataFrame) -> tuple[pd.Series, str]:
    """The y of each row (%) and what it is: the gap to the reference, or where the run has no
    reference for this (fixture, kappa), to the best optimal row."""
    if sub.reference_cost.notna().any():
        return sub.gap * 100, "reference"
    best = sub[sub.status.eq("optimal")].cost.min()
    return (sub.cost / best - 1) * 100, "best optimal row (no reference)"


def _pareto_panel(sub: pd.DataFrame, kappa: float, lines: dict) -> tuple[Panel, list[str]]:
    """One kappa: a line per parameter set through its answers (ok, repaired), its other rows as
    marks; a row off the scale at the top, labelled; rows without a time named in the caption."""
    timed = sub[sub.compute_s.notna() & (sub.compute_s > 0)]
    untimed = [f"{r.solver} {r.grid_label} ({r.status})" for r in records(sub[~sub.index.isin(
        timed.index)], ["solver", "grid_label", "status"])]
    gap, what = plotted_gap(timed)
    fl = flags(timed)
    on = gap.notna() & (gap <= CAP)
    top = 10.0 ** math.ceil(math.log10(max(gap[on].max() if on.any() else 1.0, 10 * 1e-3)))
    low = gap[on].min() if on.any() else 0.0
    lo = -(10.0 ** math.ceil(math.log10(-low))) if low < -1e-3 else symlog_inv(-0.25)
    band = symlog_inv(symlog(top) + 0.45)
    p = Panel(title=f"kappa = {kappa:g}", xlabel="compute time per solve (ms, log)",
              ylabel=f"gap to the {what} (%, symmetric log)", xscale="log", yscale="symlog",
              ylim=(lo, symlog_inv(symlog(top) + 0.8)),
              yticks=[*symlog_ticks(lo, top), (band, "off scale")],
              hlines=[HLine(0.0, "black", "dot", 1.0, "reference (gap 0)"),
                      HLine(top, "#999999", "dash", 0.8)])
    groups = dict(tuple(timed.groupby("line", sort=False)))
    for line in [x for x in lines if x in groups]:  # in the legend's order
        g = groups[line]
        color, marker, dash = lines[line]
        g = g.sort_values("compute_s")
        parts = {"answers": g[on[g.index] & fl[g.index].isin(["ok", "repaired"])],
                 "other": g[on[g.index] & ~fl[g.index].isin(["ok", "repaired"])],
                 "off": g[~on[g.index]]}
        for kind, part in parts.items():
            if part.empty:
                continue
            recs, f = records(part, ROW_COLS), fl[part.index].tolist()
            ys = [band] * len(part) if kind == "off" else gap[part.index].tolist()
            p.series.append(Series(
                name=line, x=(part.compute_s * 1e3).tolist(), y=ys, color=color,
                marker="triangle-up" if kind == "off" else marker, dash=dash,
                mode="lines+markers" if kind == "answers" else "markers",
                fills=["hollow" if kind == "off" else FILL.get(x, "hollow") for x in f],
                keys=[r.key for r in recs], group=line, legend=kind == "answers",
                hover=[_hover(r, x, v) for r, x, v in zip(recs, f, gap[part.index], strict=True)]))
            if kind == "off":
                p.labels += [Label(r.compute_s * 1e3, band, f"{r.line}: {r.status}" if pd.isna(v)
                                   else f"{r.line}: {v:+.3g} %")
                             for r, v in zip(recs, gap[part.index], strict=True)]
    # a parameter set with no answer still gets its legend entry (on its first drawn series)
    shown = {s.group for s in p.series if s.legend}
    for s in p.series:
        if s.group not in shown:
            s.legend = True
            shown.add(s.group)
    return p, untimed


def pareto(df: pd.DataFrame, fixture: str, styles: dict) -> Figure:
    """Gap to the reference against compute time, a panel per kappa."""
    kappas = sorted(df.kappa.unique(), reverse=True)
    here = df[df.fixture == fixture]
    lines = line_styles(df, styles)
    panels, untimed = [], []
    for kappa in kappas:
        p, u = _pareto_panel(here[here.kappa == kappa], kappa, lines)
        panels.append(p)
        untimed += [f"{x} at kappa {kappa:g}" for x in u]
    caption = ("Filled: optimal; black rim: repaired by the referee; hollow: not optimal "
               "(with a dot: inaccurate); a triangle in the top band: off scale (its gap, or no "
               "verified cost, in its label).")
    if untimed:
        caption += " Not drawn (no compute time): " + ", ".join(untimed) + "."
    return Figure(name=f"pareto_{fixture}", title=f"{fixture}: gap to the reference against "
                  "compute time", panels=panels, columns=len(panels), height=460,
                  caption=caption, legend_title="solver (click: hide)")


def gap_vs_grid(df: pd.DataFrame, styles: dict) -> Figure:
    """The median gap over the fixtures against the grid, a line per parameter set."""
    lines = line_styles(df, styles)
    panels = []
    for kappa in sorted(df.kappa.unique(), reverse=True):
        sub = df[(df.kappa == kappa) & df.gap.notna() & df.status.eq("optimal")]
        p = Panel(title=f"kappa = {kappa:g}", xlabel="path segments N (DP: Np)", xscale="log",
                  ylabel="median gap over fixtures (%, symmetric log)", yscale="symlog",
                  hlines=[HLine(0.0, "black", "dot", 1.0, "reference (gap 0)")])
        hi = max(float(sub.gap.max() * 100) if len(sub) else 1.0, 1e-2)
        lo = min(float(sub.gap.min() * 100) if len(sub) else 0.0, 0.0)
        p.ylim = (lo * 1.5 if lo < -1e-3 else symlog_inv(-0.25), symlog_inv(symlog(hi) + 0.3))
        p.yticks = symlog_ticks(*p.ylim)
        groups = dict(tuple(sub.groupby("line", sort=False)))
        for line in [x for x in lines if x in groups]:
            med = groups[line].groupby("grid").gap.median()
            color, marker, dash = lines[line]
            p.series.append(Series(name=line, x=[float(v) for v in med.index],
                                   y=(med.to_numpy() * 100).tolist(), color=color, marker=marker,
                                   dash=dash, group=line))
        panels.append(p)
    return Figure(name="gap_vs_grid", title="optimality gap against the grid", panels=panels,
                  columns=len(panels), height=420, legend_title="solver")


@functools.lru_cache(maxsize=64)  # the report draws the same problem's curve more than once
def velocity_limit_curve(pr, points: int = 1001):
    """(s, the largest s' the velocity limits allow at s), sampled on [0, 1]."""
    s_f = np.linspace(0, 1, points)
    return s_f, pr.speed_limit(pr.dynamics(s_f))


def decimate(*arrays):
    n = len(arrays[0])
    idx = np.unique(np.linspace(0, n - 1, min(n, MAX_POINTS)).round().astype(int))
    return [a[idx] for a in arrays]


def profiles(got, fixture: str, kappa: float, styles: dict) -> list[Figure]:
    """The joint torques (a robot without dynamics: velocities) of the best answer per family
    against time, the limits dashed red, and the phase plane under the velocity-limit curve."""
    pr, best = got
    n = pr.robot.n_joints
    torque = pr.tau_lo is not None
    lo, hi = (pr.tau_lo, pr.tau_hi) if torque else (pr.v_lo, pr.v_hi)
    sym, unit = ("tau", "Nm") if torque else ("qd", "rad/s")
    joints = [Panel(ylabel=f"{sym}_{i + 1} ({unit})", xlabel="t (s)" if i == n - 1 else "",
                    hlines=[] if lo is None else [HLine(float(v), "red", "dash")
                                                  for v in (lo[i], hi[i])]) for i in range(n)]
    s_f, vlc = velocity_limit_curve(pr)
    finite = vlc[np.isfinite(vlc)]
    phase = Panel(xlabel="s", ylabel="s' (1/s)", ylim=(0.0, 1.15 * float(finite.max()))
                  if len(finite) else None,
                  series=[Series("velocity-limit curve", s_f.tolist(), vlc.tolist(), "#000000",
                                 mode="lines", width=1.5)])
    for r, prof, smp in best:
        lab, color = f"{r.family}: {r.solver} {r.grid_label}", styles[r.solver]["color"]
        t, y = decimate(smp.t, smp.tau if torque else smp.qd)
        for i in range(n):
            joints[i].series.append(Series(lab, t.tolist(), y[:, i].tolist(), color, mode="lines",
                                           group=lab, legend=i == 0))
        s, sd = decimate(prof[0], prof[1])
        phase.series.append(Series(lab, s.tolist(), sd.tolist(), color, mode="lines"))
    what = "torques" if torque else "velocities"
    return [Figure(name=f"torque_{fixture}_k{kappa:g}", panels=joints, height=170 * n + 80,
                   title=f"joint {what} of the best answer per family: {fixture}, kappa = "
                         f"{kappa:g} (limits dashed red)"),
            Figure(name=f"phase_{fixture}_k{kappa:g}", panels=[phase], height=380,
                   title=f"phase plane: {fixture}, kappa = {kappa:g}")]
