"""What both executors (bench.sweep.executors on this machine, bench.sweep.dask_rows on a cluster)
say to their callers: the events of a map, the error that ends one, and the rules they share.

The events come in the order things happen:
- `Started(key)` when a task starts running on a worker (a task handed out but still queued is
  not started, and its clock does not run); a task whose worker was lost is started again;
- `Done(key, value)` with what `fn(*args)` returned, or `Failed(key, status, message)` when it
  raised, ran past `timeout_s` from its start (`timeout`), or killed every worker it ran on
  (`failed`, saying so).  Every Done or Failed is of a task that ran: one the executor never ran
  is never reported as a result, whatever happened to the workers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

# A task whose worker dies while running it is run again, at most this many more times; the next
# death records it as failed.  A worker that dies with the task is usually the task's doing (a
# segfault, memory), but not always (a node lost, the OOM killer choosing a neighbour), so one
# death is not the task's verdict, and a task that kills every worker must not kill them all.
# dask's own scheduler has the same rule and the same default (distributed.scheduler.
# allowed-failures = 3).
RERUNS_AFTER_A_DEATH = 3


class ExecutorError(ValueError):
    """The executor cannot go on (no scheduler, no worker, a worker of another environment); the
    message names the scheduler.  The rows written before it stay, and --resume continues."""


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


def late(elapsed_s: float, timeout_s: float) -> str | None:
    """Why an answer that took elapsed_s from the task's start is a timeout (however soon its
    caller read it), or None within the limit."""
    if elapsed_s <= timeout_s:
        return None
    return f"answered after {elapsed_s:.3g} s, over the {timeout_s:g} s limit"
