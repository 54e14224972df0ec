"""Progress of a long run on stderr.

On a terminal: a live tqdm bar (done / left, rate, ETA, current item).  Anywhere else (`make bench >
log 2>&1`, CI): a bar's carriage-return updates would put thousands of lines into the log, so a
plain line at most every `every_s` seconds, and one final line with the rows done, the failures and
the elapsed time.

The ETA comes from the rows after the warm-up (the first `warmup` rows of this run: each worker's
first row includes numba's compile and the imports, tens of seconds): from the first of them a
one-minute run was once estimated at 48 minutes.  Until a row after the warm-up is done, "?"."""

from __future__ import annotations

import sys
import time

FAILED = {"failed", "timeout"}  # the statuses that mean the row did not run to an answer


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def _elapsed(s: float) -> str:
    m, s = divmod(int(round(s)), 60)
    h, m = divmod(m, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else f"{m}m{s:02d}s"


class Progress:
    def __init__(self, total: int, done: int, *, stream=None, enabled: bool = True,
                 unit: str = "row", every_s: float = 10.0, clock=time.monotonic, tty=None,
                 warmup: int = 1):
        self._stream = sys.stderr if stream is None else stream
        self._total, self._unit, self._every, self._clock = total, unit, every_s, clock
        self._enabled = enabled
        self._tty = _is_tty(self._stream) if tty is None else tty
        self._start = self._last = clock()
        self._initial = done
        self._warmup = max(int(warmup), 0)
        self._warm = (self._start, done) if self._warmup == 0 else None  # (time, rows) at its end
        self._failed = None  # None until record() is used: then the final line can count them
        self._n = done
        self._current = ""
        self._bar = None
        if enabled and self._tty:
            from tqdm import tqdm

            self._bar = _bar_class(tqdm)(total=total, initial=done, file=self._stream, unit=unit,
                                         dynamic_ncols=True)
            self._bar.rate_now = self.rate

    @property
    def done(self) -> int:
        return self._n

    @done.setter
    def done(self, value: int) -> None:
        if self._bar is not None:
            self._bar.update(value - self._n)
        self._n = value
        if self._warm is None and value - self._initial >= self._warmup:
            self._warm = (self._clock(), value)
        self._tick()

    def rate(self) -> float:
        """Rows per second after the warm-up; 0 (shown as "?") until one such row is done."""
        if self._warm is None or self._n <= self._warm[1]:
            return 0.0
        return (self._n - self._warm[1]) / max(self._clock() - self._warm[0], 1e-9)

    def record(self, status: str | None) -> None:
        """One more item finished with this status (counted as a failure when it did not run to
        an answer)."""
        self._failed = (self._failed or 0) + (status in FAILED)
        self.done = self._n + 1

    def show(self, current: str) -> None:
        self._current = current
        if self._bar is not None:
            self._bar.set_postfix_str(current, refresh=True)

    def _line(self, text: str) -> None:
        print(f"trajbench: {text}", file=self._stream, flush=True)

    def _tick(self) -> None:
        if not self._enabled or self._tty:
            return
        now = self._clock()
        if now - self._last >= self._every:
            self._last = now
            rate = self.rate()
            eta = _elapsed((self._total - self._n) / rate) if rate > 0 else "? (warm-up)"
            self._line(f"{self._n}/{self._total} {self._unit}s, {_elapsed(now - self._start)} "
                       f"elapsed, ETA {eta}" + (f"; last: {self._current}" if self._current else ""))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            return
        if self._enabled and not self._tty:
            fails = "" if self._failed is None else f", {self._failed} failed"
            self._enabled = False  # one final line, however often close() is called
            self._line(f"finished {self._n}/{self._total} {self._unit}s ({self._n - self._initial} "
                       f"this run{fails}) in {_elapsed(self._clock() - self._start)}")


def _bar_class(tqdm):
    """tqdm with its rate (and so its ETA) from Progress.rate: the rows after the warm-up."""

    class Bar(tqdm):
        rate_now = None

        @property
        def format_dict(self):
            d = super().format_dict
            if self.rate_now is not None:
                d["rate"] = self.rate_now()  # 0: tqdm shows "?"
            return d

    return Bar
