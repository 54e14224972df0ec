"""A figure defined once, as data: panels of series, reference lines and labels.  Two renderers draw
the same specification -- render_png (matplotlib: report.md's PNGs) and render_plotly (report.html's
interactive plots) -- so both reports show the same figures with the same points.

A series' points keep the results row they draw (`keys`), so a test can hold a figure against the
results table without drawing it."""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field

# Gaps to the reference span 1e-5 (a fine SOCP) to 1 (a DP twice the optimum), and a few are
# slightly negative: a symmetric log axis, linear within +-SYMLOG_LIN (in the axis' own unit, %),
# shows them all with the reference at 0.
SYMLOG_LIN = 1e-3

FILLS = ("filled", "rim", "hollow", "hollow-dot")  # ok, repaired, inaccurate, any other status


@dataclass
class Series:
    name: str  # the legend entry
    x: list[float]
    y: list[float]
    color: str  # "#rrggbb"
    _: KW_ONLY  # the rest by name: a series has many
    marker: str = "circle"  # plotly's symbol name; render_png maps it to matplotlib's
    mode: str = "lines+markers"  # "lines", "markers", "lines+markers", or "box" (of y; x unused)
    dash: str = "solid"  # solid, dash, dot, dashdot
    fills: list[str] | None = None  # per point, one of FILLS (None: all filled)
    keys: list[str] | None = None  # per point: the results row it draws
    hover: list[str] | None = None  # per point: what report.html shows on hover
    group: str | None = None  # one legend entry for the group: a click hides all of it
    legend: bool = True
    size: float = 7.0
    width: float = 1.2
    err_lo: list[float] | None = None  # per point: error bar below y, above y (distances)
    err_hi: list[float] | None = None

    def fill(self, i: int) -> str:
        return "filled" if self.fills is None else self.fills[i]


@dataclass
class HLine:
    y: float
    color: str = "black"
    dash: str = "dot"
    width: float = 1.0
    name: str = ""  # a legend entry when set


@dataclass
class Label:
    """Text at a point, drawn towards the inside of its axes."""

    x: float
    y: float
    text: str


@dataclass
class Panel:
    _: KW_ONLY
    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    xscale: str = "linear"  # linear, log
    yscale: str = "linear"  # linear, log, symlog (SYMLOG_LIN)
    series: list[Series] = field(default_factory=list)
    hlines: list[HLine] = field(default_factory=list)
    labels: list[Label] = field(default_factory=list)
    ylim: tuple[float, float] | None = None
    yticks: list[tuple[float, str]] | None = None  # (value, text)


@dataclass
class Figure:
    name: str  # the PNG's file name without .png; the HTML div's id
    title: str
    panels: list[Panel]
    _: KW_ONLY
    columns: int = 1  # panels side by side; 1: stacked, sharing the x axis
    height: int = 460  # in the HTML, px; the PNG's height follows from it
    caption: str = ""  # a line under the figure, in both reports
    legend_title: str = ""

    @property
    def rows(self) -> int:
        return math.ceil(len(self.panels) / self.columns)


def symlog(y: float) -> float:
    """The symmetric log axis' coordinate of y: linear within SYMLOG_LIN, log beyond."""
    return math.copysign(math.log10(1.0 + abs(y) / SYMLOG_LIN), y)


def symlog_inv(v: float) -> float:
    return math.copysign(SYMLOG_LIN * (10.0 ** abs(v) - 1.0), v)


def pct(v: float) -> str:
    """A tick's text on a % axis: 0, 0.001 %, ..., 100 %."""
    return "0" if v == 0 else f"{v:g} %"


def symlog_ticks(lo: float, hi: float) -> list[tuple[float, str]]:
    """0 and the decades from 10 SYMLOG_LIN on (one nearer 0 would crowd 0's), of both signs,
    within [lo, hi]."""
    out = [(0.0, "0")] if lo <= 0 <= hi else []
    d = 10 * SYMLOG_LIN
    while d <= max(abs(lo), abs(hi)) * 1.0001:
        out += [(s * d, pct(s * d)) for s in (-1, 1) if lo <= s * d <= hi]
        d *= 10
    return sorted(out)
