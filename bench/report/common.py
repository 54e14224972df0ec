"""What every report shares: the plotting back end, one style per solver for any number of solvers,
number formatting."""

from __future__ import annotations

import collections
import contextlib
import math
import os
import select
import signal
import struct
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # reports are files: no display, the same plots on every machine
import matplotlib.pyplot as plt  # noqa: E402

from solvers import REGISTRY  # noqa: E402

# a report holds its figures open until they are drawn side by side (DeferredSaves): dozens, each
# closed once written
plt.rcParams["figure.max_open_warning"] = 0

MARKERS = "os^vDPX*<h>dp8H"


def solver_styles(names) -> dict[str, dict]:
    """{solver: {"color", "marker"}}: registry order first, so a solver keeps its style from run to
    run; tab10 while it lasts, then evenly spaced hues, so any number of solvers differ."""
    order = [n for n in REGISTRY if n in set(names)] + sorted(set(names) - set(REGISTRY))
    n = len(order)
    colors = (list(plt.get_cmap("tab10").colors) if n <= 10
              else [plt.get_cmap("hsv")(i / n) for i in range(n)])
    return {name: {"color": colors[i], "marker": MARKERS[i % len(MARKERS)]}
            for i, name in enumerate(order)}


def family(solver: str) -> str:
    """A solver's family ("dp", "socp", ...); a name the registry does not know (a results table
    from another version) is its own family."""
    cls = REGISTRY.get(solver)
    return cls.family if cls is not None else solver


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
