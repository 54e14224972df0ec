"""The local executor's share of "an executor never blames a solver": a row is timed from when its
worker starts it, not from when it was handed out, and a row whose worker dies under it is run
again on a fresh one (bench.sweep.executors)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from bench.sweep.executor_types import RERUNS_AFTER_A_DEATH, Done, Failed, Started
from bench.sweep.executors import local_map

SLOW_LOAD_S = 3.0  # how long a task's arguments take to arrive in its worker
LIMIT_S = 2.0  # under it: the task's own work is a return


class SlowToLoad:
    """An argument that takes SLOW_LOAD_S to unpickle: a worker that is slow to take its row
    (forked under load, importing), before the row has started."""

    def __reduce__(self):
        return (_slow_load, ())


def _slow_load():
    time.sleep(SLOW_LOAD_S)
    return "loaded"


def at_once(arg):
    return arg


def test_a_row_is_timed_from_its_start_not_from_when_it_was_handed_out():
    events = list(local_map(at_once, [(0, (SlowToLoad(),))], timeout_s=LIMIT_S))
    assert events == [Started(0), Done(0, "loaded")], events


def die_the_first_time(marker: str, code: int):
    f = Path(marker)
    if not f.exists():
        f.write_text("died here once")
        os._exit(code)
    return "answered"


def die_always(code: int):
    os._exit(code)


def test_a_row_whose_worker_dies_runs_again_and_one_that_always_kills_it_fails_saying_so(tmp_path):
    events = list(local_map(die_the_first_time, [(0, (str(tmp_path / "m"), 3))], timeout_s=60))
    assert events == [Started(0), Started(0), Done(0, "answered")], events
    events = list(local_map(die_always, [(1, (4,))], timeout_s=60))
    runs = RERUNS_AFTER_A_DEATH + 1
    assert events[:-1] == [Started(1)] * runs
    assert isinstance(events[-1], Failed) and events[-1].status == "failed"
    assert f"worker died (exit 4) running it, {runs} times" in events[-1].message
