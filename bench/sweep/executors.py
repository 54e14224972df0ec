"""Where tasks run, for the sweep and the criterion study alike: one child process per task on this
machine (forkserver, modules preloaded), or a dask.distributed cluster (bench.sweep.cluster).

Both yield the same events, in the order things happen:
- `Started(key)` when a task is handed out (the progress bar shows it);
- `Done(key, value)` with what `fn(*args)` returned, or `Failed(key, status, message)` when it
  raised, died, or did not answer within `timeout_s` (status `failed` or `timeout`).
A caller that stops iterating (Ctrl-C, an error) closes the generator, which kills what still runs.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import multiprocessing.connection as mp_connection
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from bench.sweep.lifeline import die_with_parent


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


def forkserver_context():
    """The forkserver context with the preload.  A process has one forkserver, started by its
    first user with that user's preload list, so every user goes through here."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["bench.sweep.preload"])
    return ctx


def _child(conn, fn, args) -> None:  # pragma: no cover -- runs in the child
    """Send (ok, value or message, the monotonic clock when it was ready): the parent holds the
    limit to that clock, not to when it got round to reading the pipe."""
    die_with_parent()
    try:
        out = (True, fn(*args))
    except BaseException as e:  # noqa: BLE001 -- reported by the parent as a failed task
        out = (False, f"{type(e).__name__}: {e}")
    try:
        conn.send((*out, time.monotonic()))
    finally:
        conn.close()


def local_map(fn: Callable, tasks: Iterable[Task], jobs: int = 1,
              timeout_s: float = math.inf) -> Iterator[Started | Done | Failed]:
    """Run fn(*args) per task in its own child process, `jobs` at a time.

    A task's limit runs from its start; the parent sleeps until the next answer or the nearest
    limit, and an answer the child finished after its limit is a timeout as well."""
    ctx = forkserver_context()
    queue, running = list(tasks), {}  # pipe -> (key, process, start)
    try:
        while queue or running:
            while queue and len(running) < max(1, jobs):
                key, args = queue.pop(0)
                rx, tx = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_child, args=(tx, fn, args), daemon=True)
                p.start()
                tx.close()
                running[rx] = (key, p, time.monotonic())
                yield Started(key)
            nearest = min(t0 for _, _, t0 in running.values()) + timeout_s
            wait_s = None if math.isinf(nearest) else max(0.0, nearest - time.monotonic())
            ready = mp_connection.wait(list(running) + [p.sentinel for _, p, _ in running.values()],
                                       timeout=wait_s)
            now = time.monotonic()
            for rx, (key, p, t0) in list(running.items()):
                event = None
                if rx in ready or p.sentinel in ready:
                    try:
                        ok, value, at = rx.recv()
                        if at - t0 > timeout_s:
                            event = Failed(key, "timeout", f"answered after {at - t0:.3g} s, over "
                                                           f"the {timeout_s:g} s limit")
                        else:
                            event = Done(key, value) if ok else Failed(key, "failed", value)
                    except (EOFError, OSError):
                        p.join(timeout=5)
                        event = Failed(key, "failed", f"worker died (exit {p.exitcode})")
                elif now - t0 >= timeout_s:
                    p.kill()
                    event = Failed(key, "timeout", f"no answer within {timeout_s:g} s")
                if event is not None:
                    p.join(timeout=5)
                    rx.close()
                    del running[rx]
                    yield event
    finally:
        for rx, (_, p, _) in running.items():
            p.kill()
            p.join(timeout=5)
            rx.close()


@contextmanager
def executor(kind: str, scheduler: str | None, jobs: int, timeout_s: float = math.inf):
    """`map(fn, tasks)` of the chosen executor, its cluster (if any) held open for the duration.
    The cluster is reached and its workers' environments checked first, so one that cannot be
    reached, or would mix environments, leaves no file behind."""
    if kind not in ("local", "dask"):
        raise ValueError(f"unknown executor {kind!r}; valid: local, dask")
    if kind == "local":
        yield lambda fn, tasks: local_map(fn, tasks, jobs, timeout_s)
        return
    # distributed's own logging would print a traceback per reconnection attempt; what goes wrong
    # reaches the user as one ExecutorError line, or as a failed row
    from bench.sweep.cluster import check_workers, dask_client, dask_map, quiet

    with quiet("distributed"), dask_client(scheduler, jobs) as client:
        check_workers(client)
        yield lambda fn, tasks: dask_map(fn, tasks, client, jobs, timeout_s)
