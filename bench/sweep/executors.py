"""Where tasks run: a dask.distributed client, shared by the sweep and the criterion study."""

from __future__ import annotations

from contextlib import contextmanager

CONNECT_TIMEOUT_S = 5  # a live scheduler answers in milliseconds


class ExecutorError(ValueError):
    """The cluster cannot be used; the message names the scheduler."""


@contextmanager
def dask_client(scheduler: str | None, jobs: int):
    """A client of the cluster at `scheduler`, or of a LocalCluster of `jobs` single-threaded
    worker processes when no address is given (closed on exit).  A scheduler that does not answer
    within CONNECT_TIMEOUT_S is an ExecutorError."""
    from dask.distributed import Client, LocalCluster

    cluster = None if scheduler else LocalCluster(n_workers=max(1, jobs), threads_per_worker=1,
                                                  processes=True, dashboard_address=None)
    try:
        client = Client(scheduler or cluster, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as e:
        if cluster is not None:
            cluster.close()
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ExecutorError(f"--scheduler {scheduler}: cannot reach a dask scheduler within "
                            f"{CONNECT_TIMEOUT_S} s ({first})") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
