"""`dask_map`: tasks on a dask.distributed cluster, yielding the events of the local executor
(bench.sweep.executor_types) under the same rules.

- A task's clock starts when it starts on a worker: the task itself says so (a dask event, heard
  by the driver), so a task queued on the scheduler or behind another on its worker, or waiting
  for a worker at all, is never timed.  Its answer carries its own duration, measured on the
  worker, so an answer the driver reads late is not a timeout either.
- A worker that dies (SIGKILL, a lost node) costs its tasks nothing: the scheduler runs them again
  on the others (or on the next one to join), and their clocks wait for that start.  A task on the
  workers that died more than the scheduler's `allowed-failures` times is `failed`, saying so --
  when the driver saw it running; a task that never started is submitted again (bounded), never
  written as a result.
- A task past its limit is cancelled, recorded as `timeout`, and its worker restarted through its
  nanny (dask cannot stop a running task); a worker without a nanny stays busy, and is not
  counted as one that can take a task.
- No worker that can take a task for NO_WORKER_KEY's seconds (dask's configuration) is an
  ExecutorError naming the scheduler, as is a lost scheduler: the rows written stay, --resume
  continues.
"""

from __future__ import annotations

import math
import queue
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from bench.sweep.cluster import address_of, alive, call, check_workers, lost
from bench.sweep.executor_types import RERUNS_AFTER_A_DEATH, Done, ExecutorError, Failed, Started, Task, late

# How long the driver waits for a worker that can take a task (none joined yet, all died, all
# held by hung tasks that could not be stopped) before it gives up.  A nanny restarts a killed
# worker in seconds; a batch queue may take longer to send new ones, and a run stopped here loses
# nothing (--resume).  Set it in dask's configuration, e.g. DASK_TRAJBENCH__NO_WORKER_TIMEOUT=600.
NO_WORKER_KEY = "trajbench.no-worker-timeout"
NO_WORKER_S = 60.0
RESTART_S = 60  # a nanny's restart of a worker holding a hung task: kill, start, register
# A finished task's answer is fetched from its worker, which may die in between: the answer is
# then computed again (or never, with no worker left), so the fetch is bounded and retried on the
# next turn of the loop, never waited on for ever.
FETCH_S = 5.0
AGAIN = "submit again"  # _outcome's word for a task that never started and was given up on


def run_task(fn: Callable, topic: str, args: tuple):  # pragma: no cover -- runs on a worker
    """fn(*args) on a worker: (ok, value or message, seconds it took), after telling the driver
    (an event on `topic`) that this task has started here."""
    from distributed import get_worker

    t0 = time.monotonic()
    w = get_worker()
    w.log_event(topic, {"task": w.get_current_task(), "worker": w.address})
    try:
        out = (True, fn(*args))
    except Exception as e:  # noqa: BLE001 -- the task's failure, reported as its row
        out = (False, f"{type(e).__name__}: {e}")
    return (*out, time.monotonic() - t0)


def no_worker_s() -> float:
    import dask.config

    v = dask.config.get(NO_WORKER_KEY, NO_WORKER_S)
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v <= 86400:
        raise ExecutorError(f"dask configuration {NO_WORKER_KEY} (DASK_TRAJBENCH__NO_WORKER_TIMEOUT)"
                            f": {v!r} is not a number of seconds in (0, 86400]")
    return float(v)


@dataclass
class _Row:
    key: Any
    args: tuple
    t0: float | None = None  # the driver's clock when it heard the task start
    worker: str | None = None  # where it was last heard starting
    ran: bool = False  # heard starting at least once
    resubmits: int = 0


class _Workers:
    """The cluster's workers as the driver sees them, polled once per turn of the loop: which are
    there, which of them can take a task, and how long there has been none."""

    def __init__(self, client, address: str, grace_s: float):
        self.client, self.address, self.grace_s = client, address, grace_s
        self.live: dict[str, int] = {}  # address -> threads
        self.seen: set[str] = set()
        self.stuck: set[str] = set()  # holding a hung task that could not be stopped
        self.since: float | None = None

    def poll(self) -> None:
        self.live = dict(call(self.client.nthreads, self.address))
        self.seen |= set(self.live)
        self.stuck &= set(self.live)
        if self.threads():
            self.since = None
            return
        now = time.monotonic()
        self.since = self.since if self.since is not None else now
        if now - self.since > self.grace_s:
            held = (f"; {len(self.stuck)} held by tasks past their limit that could not be "
                    "stopped (start workers with a nanny)") if self.stuck else ""
            raise ExecutorError(f"--scheduler {self.address}: no dask worker to run a row for "
                                f"{self.grace_s:g} s{held}; the rows written so far are kept, "
                                "--resume continues the run")

    def threads(self) -> int:
        return sum(n for w, n in self.live.items() if w not in self.stuck)

    def gone(self, worker: str | None) -> bool:
        return worker is not None and worker in self.seen and worker not in self.live

    def stop(self, worker: str | None) -> None:
        """Restart the worker running a task past its limit, which dask cannot cancel."""
        if worker is None or worker not in self.live:
            return
        status = call(self.client.restart_workers, self.address, [worker], timeout=RESTART_S,
                      raise_for_error=False)
        if status.get(worker) != "OK":
            self.stuck.add(worker)


def dask_map(fn: Callable, tasks: Iterable[Task], client, jobs: int = 1,
             timeout_s: float = math.inf) -> Iterator[Started | Done | Failed]:
    """Run fn(*args) per task on the cluster, with at most max(jobs, 2 x the threads of the workers
    that can take one) tasks submitted at once, so a long study never floods the scheduler.
    A result computed by a worker whose environment differs from this process's is refused before
    it is yielded (`check_workers`)."""
    from dask.distributed import wait

    address = address_of(client)
    workers = _Workers(client, address, no_worker_s())
    checked = check_workers(client)
    topic = f"trajbench-started-{uuid.uuid4().hex}"  # this map's own: others may share the cluster
    heard: queue.SimpleQueue = queue.SimpleQueue()
    client.subscribe_topic(topic, lambda ev: heard.put((ev[1]["task"], ev[1]["worker"],
                                                        time.monotonic())))
    todo, running = deque(_Row(k, a) for k, a in tasks), {}  # future -> _Row
    try:
        while todo or running:
            workers.poll()
            while todo and len(running) < max(jobs, 2 * workers.threads(), 1):
                row = todo.popleft()
                running[call(client.submit, address, run_task, fn, topic, row.args,
                             pure=False)] = row
            try:
                call(wait, address, list(running), timeout=0.5, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished in this half second: check the limits
                pass
            alive(client, address)
            yield from _starts(heard, running)
            for fut, row in list(running.items()):
                if workers.gone(row.worker):  # the scheduler runs it again; its clock waits
                    row.t0 = row.worker = None
                if fut.done():
                    event = _outcome(client, address, fut, row, checked, timeout_s)
                elif row.t0 is not None and time.monotonic() - row.t0 > timeout_s:
                    fut.cancel()
                    workers.stop(row.worker)
                    event = Failed(row.key, "timeout", f"no answer within {timeout_s:g} s")
                else:
                    continue
                if event is None:  # its answer went with its worker: the scheduler runs it again
                    continue
                del running[fut]
                if event is AGAIN:
                    todo.appendleft(row)
                else:
                    yield event
    finally:
        if client.status == "running":  # a lost scheduler cannot be asked to cancel
            client.unsubscribe_topic(topic)
            for fut in running:
                fut.cancel()


def _starts(heard: queue.SimpleQueue, running: dict) -> Iterator[Started]:
    """A Started per task heard starting since the last turn (a task run again: once more)."""
    by_key = {fut.key: (fut, row) for fut, row in running.items()}
    while not heard.empty():
        task, worker, at = heard.get()
        fut, row = by_key.get(task, (None, None))
        if row is not None:  # done already, perhaps: it did start, and says so first
            row.t0, row.worker, row.ran = at, worker, True
            yield Started(row.key)


def _outcome(client, address: str, fut, row: _Row, checked: set,
             timeout_s: float) -> Done | Failed | str | None:
    """A finished future's event, AGAIN (submit the row again) or None (not finished after all:
    its answer was lost with its worker); its value only when the worker holding it passed the
    check.  What fn raised (an OSError among them) is the task's failure, not a lost
    connection."""
    from distributed.scheduler import KilledWorker

    if fut.status == "cancelled":  # the client cancels every future when it loses the scheduler
        raise lost(address, "connection closed")
    if fut.status != "finished":  # the task could not run: it killed, or sat on, dying workers
        try:
            e = call(fut.exception, address, timeout=FETCH_S)
        except TimeoutError:
            return None
        if not isinstance(e, KilledWorker):
            return Failed(row.key, "failed", f"{type(e).__name__}: {e}")
        if row.ran:
            return Failed(row.key, "failed", f"the workers it was on died {e.allowed_failures + 1} "
                                             "times, at least once while running it (the "
                                             "scheduler's allowed-failures); not run again")
        row.resubmits += 1  # it sat on workers that died under another task
        if row.resubmits > RERUNS_AFTER_A_DEATH:
            raise ExecutorError(f"--scheduler {address}: a row was lost with its workers "
                                f"{row.resubmits} times before it could start; the workers keep "
                                "dying; the rows written so far are kept, --resume continues")
        return AGAIN
    holders = call(client.who_has, address, [fut]).get(fut.key, ())
    if not holders:  # its worker died with it, and the client has not heard yet
        return None
    new = [w for w in holders if w not in checked]
    if new:
        checked |= check_workers(client, new)
    try:
        ok, value, took = call(fut.result, address, timeout=FETCH_S)
    except TimeoutError:
        return None
    why = late(took, timeout_s)
    if why:
        return Failed(row.key, "timeout", why)
    return Done(row.key, value) if ok else Failed(row.key, "failed", value)
