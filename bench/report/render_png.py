"""A figure specification (bench.report.figures) drawn by matplotlib, for report.md: the same
panels, points, lines and labels as report.html's plot of it, one legend outside the axes."""

from __future__ import annotations

import numpy as np

from bench.report.common import MPL_MARKERS, legend_outside, plt
from bench.report.figures import SYMLOG_LIN, Figure, Panel

LS = {"solid": "-", "dash": "--", "dot": ":", "dashdot": "-."}


def _fwd(y):
    y = np.asarray(y, float)
    return np.sign(y) * np.log10(1.0 + np.abs(y) / SYMLOG_LIN)


def _inv(v):
    v = np.asarray(v, float)
    return np.sign(v) * SYMLOG_LIN * (10.0 ** np.abs(v) - 1.0)


def _series(ax, s) -> None:
    x, y = np.asarray(s.x, float), np.asarray(s.y, float)
    m = MPL_MARKERS.get(s.marker, "o")
    if "lines" in s.mode:
        ax.plot(x, y, color=s.color, ls=LS[s.dash], lw=s.width, label="_nolegend_")
    if "markers" in s.mode:
        fills = np.array([s.fill(i) for i in range(len(x))])
        for f in dict.fromkeys(fills):
            i = fills == f
            ax.plot(x[i], y[i], ls="", marker=m, ms=s.size, color=s.color, clip_on=False,
                    mfc="none" if f.startswith("hollow") else s.color,
                    mec="black" if f == "rim" else s.color, mew=1.6 if f == "rim" else 1.0,
                    label="_nolegend_")
            if f == "hollow-dot":
                ax.plot(x[i], y[i], ls="", marker=".", ms=3, color=s.color, label="_nolegend_")
    if s.err_lo is not None:
        ax.errorbar(x, y, yerr=[s.err_lo, s.err_hi], fmt="none", ecolor=s.color, capsize=3,
                    lw=0.8, label="_nolegend_")
    if s.legend:  # a handle with no data: the legend shows the line and its marker
        ax.plot([], [], color=s.color, ls=LS[s.dash] if "lines" in s.mode else "",
                marker=m if "markers" in s.mode else "", ms=s.size, label=s.name)


def _panel(ax, p: Panel) -> None:
    boxes = [s for s in p.series if s.mode == "box"]
    if boxes:  # one box per series, side by side, named on the x axis
        ax.boxplot([np.asarray(s.y, float) if len(s.y) else np.array([np.nan]) for s in boxes],
                   tick_labels=[s.name.replace(" ", "\n", 1) for s in boxes])
    for s in p.series:
        if s.mode != "box":
            _series(ax, s)
    for h in p.hlines:
        ax.axhline(h.y, color=h.color, ls=LS[h.dash], lw=h.width, label=h.name or "_nolegend_")
    for lab in p.labels:
        ax.annotate(lab.text, (lab.x, lab.y), textcoords="offset points", xytext=(6, -11),
                    fontsize=7, gid="off-scale")
    if p.xscale == "log":
        ax.set_xscale("log")
    if p.yscale == "log":
        ax.set_yscale("log")
    elif p.yscale == "symlog":
        ax.set_yscale("function", functions=(_fwd, _inv))
        ax.yaxis.set_minor_locator(plt.NullLocator())
    if p.ylim is not None:
        ax.set_ylim(*p.ylim)
    if p.yticks is not None:
        ax.set_yticks([v for v, _ in p.yticks], [t for _, t in p.yticks])
    ax.set_xlabel(p.xlabel)
    ax.set_ylabel(p.ylabel)
    if p.title:
        ax.set_title(p.title, fontsize=10)
    ax.grid(alpha=0.3)
    _labels_inside(ax)


def _labels_inside(ax) -> None:
    """A label right of the middle runs leftwards, so it stays inside its axes (and off the legend
    beside them)."""
    ax.get_xlim()  # applies the pending autoscale, so transData is the one drawn
    to_axes = ax.transData + ax.transAxes.inverted()  # data -> [0, 1] across the axes
    for t in ax.texts:
        if to_axes.transform(t.xy)[0] > 0.5:
            t.set_horizontalalignment("right")
            t.xyann = (-6, t.xyann[1])


def render(fig: Figure):
    stacked = fig.columns == 1 and fig.rows > 1
    width = 5.5 * fig.columns + 2.5 if fig.columns > 1 else 10.5
    mfig, axes = plt.subplots(fig.rows, fig.columns, figsize=(width, fig.height / 110),
                              squeeze=False, sharex=stacked, layout="constrained")
    axes = list(axes.flat)
    for ax, p in zip(axes, fig.panels, strict=False):
        _panel(ax, p)
    for ax in axes[len(fig.panels):]:
        ax.set_visible(False)
    if any(s.mode != "box" for p in fig.panels for s in p.series):
        legend_outside(mfig, axes[:len(fig.panels)])
    mfig.suptitle(fig.title, fontsize=11)
    return mfig
