"""What every report shares: the plotting back end, one style per solver for any number of solvers,
number formatting."""

from __future__ import annotations

import math
import os
import signal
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
    """Figures to write as PNG, drawn by `procs` forked children while the parent goes on (the
    HTML report): drawing is most of a report's time and each figure is independent.  A child that
    fails or overruns `timeout_s` has its share drawn again here; without fork, all are."""

    def __init__(self, procs: int = 2, timeout_s: float = 600.0):
        self.jobs: list[tuple] = []
        self.procs, self.timeout_s, self._pids = procs, timeout_s, {}

    def save(self, fig, file: Path, dpi: int = 110) -> None:
        self.jobs.append((fig, file, dpi))

    def start(self) -> None:
        if not hasattr(os, "fork") or self.procs < 2 or len(self.jobs) < 2:
            return
        for i in range(self.procs):
            share = self.jobs[i::self.procs]
            pid = os.fork()
            if pid == 0:  # pragma: no cover -- the child: draw, then leave without cleanup
                code = 1
                try:
                    for fig, file, dpi in share:
                        save(fig, file, dpi)
                    code = 0
                finally:
                    os._exit(code)
            self._pids[pid] = share

    def finish(self) -> None:
        """Wait for the children; draw here whatever they did not."""
        todo = [] if self._pids else list(self.jobs)
        deadline = time.monotonic() + self.timeout_s
        for pid, share in self._pids.items():
            status = None
            while status is None:
                done, st = os.waitpid(pid, os.WNOHANG)
                if done:
                    status = st
                elif time.monotonic() > deadline:
                    os.kill(pid, signal.SIGKILL)
                    status = os.waitpid(pid, 0)[1] or -1
                else:
                    time.sleep(0.02)
            if status != 0:
                todo += share
        self._pids = {}
        for fig, file, dpi in todo:
            save(fig, file, dpi)
        for fig, _, _ in self.jobs:
            plt.close(fig)
        self.jobs = []
