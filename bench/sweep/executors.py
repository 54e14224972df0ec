"""Where tasks run, for the sweep and the criterion study alike: on this machine, `jobs` long-lived
worker processes (forked from a forkserver with the modules preloaded), each taking one task at a
time; or a dask.distributed cluster (bench.sweep.cluster).

Both yield the same events, in the order things happen:
- `Started(key)` when a task is handed out (the progress bar shows it);
- `Done(key, value)` with what `fn(*args)` returned, or `Failed(key, status, message)` when it
  raised, died, or did not answer within `timeout_s` (status `failed` or `timeout`).
A worker that dies or runs past its limit is killed and replaced; the tasks after it go on.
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
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from bench.sweep.lifeline import die_with_parent

# set in the forkserver's environment before it imports numpy: one BLAS thread per worker
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class ExecutorError(ValueError):
    """The cluster cannot be used; the message names the scheduler."""


@dataclass(frozen=True)
class Started:
    key: Any


@dataclass(frozen=True)
class Done:
    key: Any
    value: Any


@dataclass(frozen=True)
class Failed:
    key: Any
    status: str  # "failed" or "timeout"
    message: str


Task = tuple[Any, tuple]  # (key, arguments of fn)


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
    """Serve (fn, args) requests until the pipe closes; answer (ok, value or message, the monotonic
    clock when it was ready): the parent holds the limit to that clock, not to when it got round
    to reading the pipe."""
    die_with_parent()
    if core is not None:
        os.sched_setaffinity(0, {core})
    while True:
        try:
            request = conn.recv()
        except (EOFError, OSError):
            return
        try:
            fn, args = request
            out = (True, fn(*args))
        except BaseException as e:  # noqa: BLE001 -- reported by the parent as a failed task
            out = (False, f"{type(e).__name__}: {e}")
        try:
            conn.send((*out, time.monotonic()))
        except (TypeError, AttributeError, ValueError) as e:  # an answer that does not pickle
            conn.send((False, f"unpicklable answer: {type(e).__name__}: {e}", time.monotonic()))


class _Worker:
    def __init__(self, ctx, core):
        self.core = core
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker, args=(child, core), daemon=True)
        self.proc.start()
        child.close()
        self.key, self.t0 = None, None

    def give(self, fn, key, args) -> None:
        self.key, self.t0 = key, time.monotonic()
        self.conn.send((fn, args))

    def answer(self, timeout_s: float):
        """The event for the task this worker holds, and whether the worker can take another."""
        try:
            ok, value, at = self.conn.recv()
        except (EOFError, OSError):
            self.proc.join(timeout=5)
            return Failed(self.key, "failed", f"worker died (exit {self.proc.exitcode})"), False
        if at - self.t0 > timeout_s:
            return Failed(self.key, "timeout", f"answered after {at - self.t0:.3g} s, over the "
                                               f"{timeout_s:g} s limit"), True
        return (Done(self.key, value) if ok else Failed(self.key, "failed", value)), True

    def stop(self, kill: bool) -> None:
        self.conn.close()  # an idle worker exits at the end of its pipe
        if kill:
            self.proc.kill()
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=5)


def local_map(fn: Callable, tasks: Iterable[Task], jobs: int = 1,
              timeout_s: float = math.inf) -> Iterator[Started | Done | Failed]:
    """Run fn(*args) per task on `jobs` long-lived workers, one task per worker at a time.

    A task's limit runs from when it is handed out; the parent sleeps until the next answer or the
    nearest limit, and an answer the worker finished after its limit is a timeout as well."""
    ctx = forkserver_context()
    queue = list(tasks)
    idle = [_Worker(ctx, core) for core in core_plan(max(1, jobs))[:len(queue)]]
    busy: list[_Worker] = []
    try:
        while queue or busy:
            while queue and idle:
                w = idle.pop(0)
                key, args = queue.pop(0)
                w.give(fn, key, args)
                busy.append(w)
                yield Started(key)
            nearest = min(w.t0 for w in busy) + timeout_s
            wait_s = None if math.isinf(nearest) else max(0.0, nearest - time.monotonic())
            ready = mp_connection.wait([w.conn for w in busy] + [w.proc.sentinel for w in busy],
                                       timeout=wait_s)
            now = time.monotonic()
            for w in list(busy):
                if w.conn in ready or w.proc.sentinel in ready:
                    event, reusable = w.answer(timeout_s)
                elif now - w.t0 >= timeout_s:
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
    # distributed's own logging would print a traceback per reconnection attempt; what goes wrong
    # reaches the user as one ExecutorError line, or as a failed row
    from bench.sweep.cluster import check_workers, dask_client, dask_map, quiet

    with quiet("distributed"), dask_client(scheduler, jobs) as client:
        check_workers(client)
        yield lambda fn, tasks: dask_map(fn, tasks, client, jobs, timeout_s)
