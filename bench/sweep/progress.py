"""Progress of a long run on stderr: a live tqdm bar (done / left, rate, ETA, current item)."""

from __future__ import annotations

import sys


class Progress:
    def __init__(self, total: int, done: int, stream=sys.stderr, enabled: bool = True,
                 unit: str = "row"):
        from tqdm import tqdm

        self._bar = tqdm(total=total, initial=done, file=stream, disable=not enabled,
                         unit=unit, dynamic_ncols=True, smoothing=0.1)

    @property
    def done(self) -> int:
        return self._bar.n

    @done.setter
    def done(self, value: int) -> None:
        self._bar.update(value - self._bar.n)

    def show(self, current: str) -> None:
        self._bar.set_postfix_str(current, refresh=True)

    def close(self) -> None:
        self._bar.close()
