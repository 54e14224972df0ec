"""Where tasks run: a dask.distributed client, shared by the sweep and the criterion study."""

from __future__ import annotations

from contextlib import contextmanager


@contextmanager
def dask_client(scheduler: str | None, jobs: int):
    """A client of the cluster at `scheduler`, or of a LocalCluster of `jobs` single-threaded
    worker processes when no address is given (closed on exit)."""
    from dask.distributed import Client, LocalCluster

    cluster = None if scheduler else LocalCluster(n_workers=max(1, jobs), threads_per_worker=1,
                                                  processes=True, dashboard_address=None)
    client = Client(scheduler or cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
