"""What every report shares: the plotting back end, one style per solver for any number of solvers,
number formatting."""

from __future__ import annotations

import collections
import contextlib
import functools
import math
import os
import select
import signal
import struct
import time
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")  # reports are files: no display, the same plots on every machine
import matplotlib.pyplot as plt  # noqa: E402

from solvers import REGISTRY  # noqa: E402

# a report holds its figures open until they are drawn side by side (DeferredSaves): dozens, each
# closed once written
plt.rcParams["figure.max_open_warning"] = 0

# plotly's symbol names and matplotlib's for the same shapes, in the order solvers take them
SYMBOLS = ["circle", "square", "triangle-up", "diamond", "triangle-down", "cross", "x", "star",
           "pentagon", "hexagon", "triangle-left", "triangle-right", "octagon", "hexagon2",
           "diamond-wide"]
MPL_MARKERS = dict(zip(SYMBOLS, "os^DvPX*ph<>8Hd", strict=True))
DASHES = ("solid", "dash", "dot", "dashdot")  # a solver's parameter sets (tolerances), in turn


@functools.cache
def _palette(n: int) -> tuple[str, ...]:
    """n colours, each as far (CIELAB distance) from the ones before it as the sRGB cube allows,
    of a lightness readable on white: a prefix of the same greedy sequence whatever n is."""
    g = np.linspace(0, 1, 13)
    rgb = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    lab = _lab(rgb)
    keep = (lab[:, 0] > 30) & (lab[:, 0] < 75)  # not too light on white, not black
    rgb, lab = rgb[keep], lab[keep]
    first = int(np.argmin(np.abs(rgb - [0.12, 0.47, 0.71]).sum(1)))  # matplotlib's blue
    chosen, dist = [first], np.linalg.norm(lab - lab[first], axis=1)
    while len(chosen) < n:
        i = int(np.argmax(dist))
        chosen.append(i)
        dist = np.minimum(dist, np.linalg.norm(lab - lab[i], axis=1))
    return tuple("#" + "".join(f"{round(255 * v):02x}" for v in rgb[i]) for i in chosen)


def _lab(rgb: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of sRGB rows in [0, 1]."""
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    xyz = lin @ np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                          [0.0193, 0.1192, 0.9505]]).T / [0.95047, 1.0, 1.08883]
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])], 1)


def solver_styles(names) -> dict[str, dict]:
    """{solver: {"color": "#rrggbb", "marker": plotly symbol}}, from the solver's place in the
    registry (a name it does not know comes after it, in sorted order): a solver keeps its style
    from run to run, and no two solvers share a colour, however many there are."""
    extra = sorted(set(names) - set(REGISTRY))
    index = {n: i for i, n in enumerate([*REGISTRY, *extra])}
    colors = _palette(len(index))
    return {n: {"color": colors[index[n]], "marker": SYMBOLS[index[n] % len(SYMBOLS)]}
            for n in sorted(set(names), key=index.get)}


def line_style(style: dict, k: int) -> tuple[str, str]:
    """(marker, dash) of a solver's k-th parameter set: its own marker and solid first, then
    another marker and dash each, so the sets differ by more than their colour."""
    i = SYMBOLS.index(style["marker"])
    return SYMBOLS[(i + 7 * k) % len(SYMBOLS)], DASHES[k % len(DASHES)]


def family(solver: str) -> str:
    """A solver's family ("dp", "socp", ...); a name the registry does not know (a results table
    from another version) is its own family."""
    cls = REGISTRY.get(solver)
    return cls.family if cls is not None else solver


def timing_note(meta: dict) -> str:
    """What a run's timings are worth, from how they were taken.  Two rows at a time (one per
    core) was measured against serial runs on a quiet machine (docs/benchmarks.md): the medians
    moved 0.95-1.13x, against 0.97-1.06x between two serial runs -- the machine's own drift,
    the SOCPs up to 5-9 % slower beside a second worker -- so it is no warning, only a fact."""
    if not meta.get("timings_parallel"):
        return ""
    return (f"{meta.get('jobs', 'several')} rows at a time (one per core). Measured on a quiet "
            "machine, that moves the medians by 0.95-1.13x of a serial run's (two serial runs: "
            "0.97-1.06x), the SOCPs up to 5-9 % slower; compare within this run, as ratios. "
            "Serial timings: `make bench JOBS=1`.")


def fmt(x, spec=".5f") -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def legend_outside(fig, axes, fontsize: int = 7) -> None:
    """One legend for the figure, right of every axes, so it covers no point and no label; an
    entry drawn on several axes is listed once.  The figure needs layout="constrained"."""
    seen = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="outside right upper", fontsize=fontsize)


def save(fig, file: Path, dpi: int = 110) -> None:
    if fig.get_layout_engine() is None:  # a constrained layout (outside legends) places itself
        fig.tight_layout()
    fig.savefig(file, dpi=dpi)
    plt.close(fig)


class DeferredSaves:
    """Figures to write as PNG, built and drawn by `procs` forked children while the parent goes on
    (the HTML report), the parent joining in when it is done: drawing is most of a report's time
    and each figure is independent.  The children take the next job from a pipe (no fixed shares:
    whoever is free draws), and say on a second pipe which they finished; a job a child did not
    finish (it failed, or overran `timeout_s`) is drawn again by the parent.  Without fork, the
    parent draws all."""

    def __init__(self, procs: int = 2, timeout_s: float = 600.0):
        self.jobs: list[tuple] = []
        self.procs, self.timeout_s, self._pids = procs, timeout_s, []
        self._todo = self._done = None
        self._cost: list[float] = []
        self._made: list = []  # figures made here, to close once drawn (wherever that was)

    def save(self, fig, file: Path, dpi: int = 110) -> None:
        self._made.append(fig)
        self.later(lambda: [fig], [file], dpi)

    def later(self, build, files: list[Path], dpi: int = 110, cost: float = 1.0) -> None:
        """`build()` makes one figure per file; it runs where the figures are drawn.  The costliest
        jobs go first (`cost`, a rough guess), so the last to finish is a short one."""
        self.jobs.append((build, list(files), dpi))
        self._cost.append(cost)

    def _draw(self, i: int) -> None:
        build, files, dpi = self.jobs[i]
        figs = build()
        for fig, file in zip(figs, files, strict=True):
            save(fig, file, dpi)

    def _take(self) -> int | None:
        got = os.read(self._todo, 4)
        return struct.unpack("<i", got)[0] if len(got) == 4 else None

    def start(self) -> None:
        if not hasattr(os, "fork") or self.procs < 1 or len(self.jobs) < 2:
            return
        todo_r, todo_w = os.pipe()
        done_r, done_w = os.pipe()
        # every index is in the pipe before a child reads: a 4-byte read takes exactly one
        order = sorted(range(len(self.jobs)), key=lambda i: -self._cost[i])
        os.write(todo_w, b"".join(struct.pack("<i", i) for i in order))
        os.close(todo_w)
        self._todo = todo_r
        for _ in range(self.procs):
            pid = os.fork()
            if pid == 0:  # pragma: no cover -- the child: draw, then leave without cleanup
                code = 1
                try:
                    os.close(done_r)
                    while (i := self._take()) is not None:
                        self._draw(i)
                        os.write(done_w, struct.pack("<i", i))
                    code = 0
                finally:
                    os._exit(code)
            self._pids.append(pid)
        os.close(done_w)  # the children hold it: the pipe ends when the last one exits
        self._done = done_r

    def finish(self) -> None:
        """Draw what the children have not taken, wait for them (no polling: the done pipe wakes
        the parent), then draw again whatever they did not finish."""
        done = set()
        try:
            if self._pids:
                while (i := self._take()) is not None:
                    self._draw(i)
                    done.add(i)
                done |= self._wait()
            for i in range(len(self.jobs)):
                if i not in done:
                    self._draw(i)
        finally:
            self._reap(kill=True)  # only after a failure here: _wait reaps them otherwise
            for fd in (self._todo, self._done):
                if fd is not None:
                    os.close(fd)
            self._todo = self._done = None
            for fig in self._made:
                plt.close(fig)
            self.jobs, self._made, self._cost = [], [], []

    def _wait(self) -> set[int]:
        """The jobs the children finished; a child past the deadline is killed."""
        done, buf = set(), b""
        deadline = time.monotonic() + self.timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._done], [], [], left)[0]:
                break
            chunk = os.read(self._done, 4096)
            if not chunk:  # every child has exited
                break
            buf += chunk
            while len(buf) >= 4:
                done.add(struct.unpack("<i", buf[:4])[0])
                buf = buf[4:]
        self._reap(kill=time.monotonic() >= deadline)
        return done

    def _reap(self, kill: bool) -> None:
        for pid in self._pids:
            if kill:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        self._pids = []


def records(df, cols: list[str]) -> list:
    """`df`'s rows as named tuples of `cols` (what itertuples gives, Python values, without taking
    every column of a wide table apart for each call)."""
    row = collections.namedtuple("Row", cols)
    return [row._make(v) for v in zip(*(df[c].tolist() for c in cols), strict=True)]
