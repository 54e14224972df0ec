"""Where tasks run, for the sweep and the criterion study alike: on this machine, `jobs` long-lived
worker processes (forked from a forkserver with the modules preloaded), each taking one task at a
time; or a dask.distributed cluster (bench.sweep.dask_rows).  Both yield the events of
bench.sweep.executor_types, with the same rules.

A task's clock starts when its worker starts it, told by the worker itself, not when it is handed
out: a worker still starting up (forked, importing) or a parent slow to read its pipe does not
count against the row.  A worker that runs past its limit is killed and replaced, and its task is
a `timeout`; one that dies while running a task is replaced and the task run again
(RERUNS_AFTER_A_DEATH times at most, then `failed`, saying so).  Workers that die before they
start any task are the executor's failure, not a row's: an ExecutorError.
A caller that stops iterating (Ctrl-C, an error) closes the generator, which kills what still runs.

A worker serves many tasks because a fresh process per task cost about 0.2 s of forking, page
faults and first calls per row, for solves of milliseconds.  Each worker runs with single-threaded
BLAS and, when several run at once on a machine with as many cores, is pinned to a core of its own,
so rows timed side by side do not share or migrate between cores.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import multiprocessing.connection as mp_connection
import multiprocessing.forkserver as mp_forkserver
import os
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager

from bench.sweep import cluster, dask_rows
from bench.sweep.executor_types import (  # noqa: F401 -- ExecutorError: this module's callers' too
    RERUNS_AFTER_A_DEATH,
    Done,
    ExecutorError,
    Failed,
    Started,
    Task,
    late,
)
from bench.sweep.lifeline import die_with_parent

# set in the forkserver's environment before it imports numpy: one BLAS thread per worker
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _single_threaded_blas():
    saved = {v: os.environ.get(v) for v in THREAD_VARS}
    os.environ.update({v: "1" for v in THREAD_VARS})
    try:
        yield
    finally:
        for v, old in saved.items():
            if old is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = old


def forkserver_context():
    """The forkserver context with the preload, started here with single-threaded BLAS (this
    process keeps its own settings).  A process has one forkserver, started by its first user with
    that user's preload list and environment, so every user goes through here."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["bench.sweep.preload"])
    with _single_threaded_blas():
        mp_forkserver.ensure_running()
    return ctx


def core_plan(jobs: int) -> list[int | None]:
    """The core each worker slot is pinned to: one each when there are cores enough for all, else
    none (the scheduler's choice)."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return [None] * jobs
    return cpus[:jobs] if 1 < jobs <= len(cpus) else [None] * jobs


def _worker(conn, core) -> None:  # pragma: no cover -- runs in the child
    """Serve (fn, args) requests until the pipe closes.  For each: ("start", the monotonic clock
    once it holds the task), then ("answer", ok, value or message, the clock when it was ready).
    The parent holds the limit to these two clocks (one clock for the whole machine), not to when
    it handed the task out or got round to reading the pipe."""
    die_with_parent()
    if core is not None:
        os.sched_setaffinity(0, {core})
    while True:
        try:
            request = conn.recv()
        except (EOFError, OSError):
            return
        conn.send(("start", time.monotonic()))
        try:
            fn, args = request
            out = (True, fn(*args))
        except BaseException as e:  # noqa: BLE001 -- reported by the parent as a failed task
            out = (False, f"{type(e).__name__}: {e}")
        try:
            conn.send(("answer", *out, time.monotonic()))
        except (TypeError, AttributeError, ValueError) as e:  # an answer that does not pickle
            conn.send(("answer", False, f"unpicklable answer: {type(e).__name__}: {e}",
                       time.monotonic()))


class _Worker:
    def __init__(self, ctx, core):
        self.core = core
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker, args=(child, core), daemon=True)
        self.proc.start()
        child.close()
        self.task, self.t0 = None, None  # t0: the worker's clock when it started the task

    @property
    def key(self):
        return self.task[0]

    def give(self, fn, task: Task) -> None:
        self.task, self.t0 = task, None
        self.conn.send((fn, task[1]))

    def receive(self):
        """The worker's next message, or None when it died."""
        try:
            return self.conn.recv()
        except (EOFError, OSError):
            self.proc.join(timeout=5)
            return None

    def stop(self, kill: bool) -> None:
        self.conn.close()  # an idle worker exits at the end of its pipe
        if kill:
            self.proc.kill()
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=5)


def _answer(w: _Worker, msg, timeout_s: float) -> Done | Failed:
    _, ok, value, at = msg
    why = late(at - w.t0, timeout_s)
    if why:
        return Failed(w.key, "timeout", why)
    return Done(w.key, value) if ok else Failed(w.key, "failed", value)


class _Deaths:
    """Who pays for a dead worker: the task it was running (run again, then `failed`), or, when it
    died before starting one, the executor (an ExecutorError once that keeps happening)."""

    def __init__(self):
        self.of_task, self.before_start = Counter(), 0

    def verdict(self, w: _Worker) -> Failed | None:
        code = w.proc.exitcode
        if w.t0 is None:
            self.before_start += 1
            if self.before_start > RERUNS_AFTER_A_DEATH:
                raise ExecutorError(f"the local executor: {self.before_start} workers died before "
                                    f"starting a task (the last: exit {code}); cannot run")
            return None
        self.before_start = 0
        self.of_task[w.key] += 1
        n = self.of_task[w.key]
        if n <= RERUNS_AFTER_A_DEATH:
            return None
        return Failed(w.key, "failed", f"worker died (exit {code}) running it, {n} times on "
                                       f"{n} workers; not run again")


def local_map(fn: Callable, tasks: Iterable[Task], jobs: int = 1,
              timeout_s: float = math.inf) -> Iterator[Started | Done | Failed]:
    """Run fn(*args) per task on `jobs` long-lived workers, one task per worker at a time.

    A task's limit runs from when its worker starts it; the parent sleeps until the next message
    or the nearest limit, and an answer the worker finished after its limit is a timeout as well.
    A task whose worker died goes back to the head of the queue (until _Deaths says otherwise)."""
    ctx = forkserver_context()
    queue = deque(tasks)
    idle = [_Worker(ctx, core) for core in core_plan(max(1, jobs))[:len(queue)]]
    busy: list[_Worker] = []
    deaths = _Deaths()
    try:
        while queue or busy:
            while queue and idle:
                w = idle.pop(0)
                w.give(fn, queue.popleft())
                busy.append(w)
            clocks = [w.t0 for w in busy if w.t0 is not None]
            nearest = min(clocks, default=math.inf) + timeout_s
            wait_s = None if math.isinf(nearest) else max(0.0, nearest - time.monotonic())
            ready = mp_connection.wait([w.conn for w in busy] + [w.proc.sentinel for w in busy],
                                       timeout=wait_s)
            now = time.monotonic()
            for w in list(busy):
                if w.conn in ready or w.proc.sentinel in ready:
                    msg = w.receive()
                    if msg is not None and msg[0] == "start":
                        w.t0 = msg[1]
                        yield Started(w.key)
                        continue
                    reusable = msg is not None
                    event = _answer(w, msg, timeout_s) if reusable else deaths.verdict(w)
                    if not reusable and event is None:
                        queue.appendleft(w.task)
                elif w.t0 is not None and now - w.t0 >= timeout_s:
                    event, reusable = Failed(w.key, "timeout", f"no answer within {timeout_s:g} s"), False
                else:
                    continue
                busy.remove(w)
                if reusable:
                    idle.append(w)
                else:  # killed (a hang) or dead: a fresh worker takes its core
                    w.stop(kill=True)
                    if queue:
                        idle.append(_Worker(ctx, w.core))
                if event is not None:
                    yield event
    finally:
        for w in busy:
            w.stop(kill=True)
        for w in idle:
            w.stop(kill=False)


@contextmanager
def executor(kind: str, scheduler: str | None, jobs: int, timeout_s: float = math.inf):
    """`map(fn, tasks)` of the chosen executor, its cluster (if any) held open for the duration.
    The cluster is reached and its workers' environments checked first, so one that cannot be
    reached, or would mix environments, leaves no file behind."""
    if kind not in ("local", "dask"):
        raise ValueError(f"unknown executor {kind!r}; valid: local, dask")
    if kind == "local":
        forkserver_context()  # its preload (seconds) runs while the caller reads its references
        yield lambda fn, tasks: local_map(fn, tasks, jobs, timeout_s)
        return
    # distributed's own logging would print a traceback per reconnection attempt, and asyncio's
    # one for each fetch given up on (an answer lost with its worker); what goes wrong reaches the
    # user as one ExecutorError line, or as a failed row
    with cluster.quiet("distributed"), cluster.quiet("asyncio"), \
            cluster.dask_client(scheduler, jobs) as client:
        cluster.check_workers(client)
        yield lambda fn, tasks: dask_rows.dask_map(fn, tasks, client, jobs, timeout_s)
