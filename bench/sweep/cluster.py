"""Reaching a dask.distributed scheduler (one line for every way it can fail), checking that every
worker runs the driver's environment, and turning a lost scheduler into one line: what
bench.sweep.dask_rows needs to run tasks on a cluster."""

from __future__ import annotations

import socket
import struct
import time
from contextlib import contextmanager

from bench.store import provenance
from bench.sweep.executor_types import ExecutorError

CONNECT_TIMEOUT_S = 10  # a live scheduler answers in milliseconds; a remote one may be slow


# A client that lost its scheduler says "connecting" while it retries; one that has not found it
# again within this grace is reported, not waited on for ever.
SCHEDULER_GRACE_S = 10.0


def address_of(client) -> str:
    return getattr(client.scheduler, "address", None) or str(client.scheduler)


def lost(address: str, why: str) -> ExecutorError:
    return ExecutorError(f"--scheduler {address}: lost the dask scheduler mid-run ({why}); the rows "
                         "written so far are kept, --resume continues the run")


def call(f, address: str, *args, **kw):
    """f(*args, **kw), a broken connection to the scheduler being an ExecutorError."""
    from asyncio import CancelledError

    from distributed.comm import CommClosedError

    try:
        from distributed.client import FuturesCancelledError
    except ImportError:  # older distributed: wait() raised CancelledError itself
        FuturesCancelledError = CancelledError  # noqa: N806
    try:
        return f(*args, **kw)
    except TimeoutError:  # an OSError, but wait()'s "nothing finished yet"
        raise
    except (CancelledError, FuturesCancelledError):  # the client cancels every future when it
        raise lost(address, "connection closed") from None  # loses the scheduler
    except (CommClosedError, ConnectionError, BrokenPipeError) as e:
        raise lost(address, type(e).__name__) from None
    except OSError as e:
        raise lost(address, str(e).splitlines()[0] if str(e) else type(e).__name__) from None


def alive(client, address: str) -> None:
    """Raise when the client has been without its scheduler for SCHEDULER_GRACE_S."""
    deadline = time.monotonic() + SCHEDULER_GRACE_S
    while client.status != "running":
        if client.status in ("closing", "closed", "failed") or time.monotonic() > deadline:
            raise lost(address, f"client {client.status}")
        time.sleep(0.2)


def environment() -> dict:
    """What must be the same on the driver and every worker for their rows to share one table:
    the trajbench commit, the lock it was installed from, the installed versions."""
    return {"git_commit": provenance.git_commit(), "lock_sha256": provenance.lock_hash(),
            "versions": provenance.versions()}


def check_workers(client, workers: list[str] | None = None) -> set[str]:
    """The addresses of `workers` (all: None) once each has shown the driver's environment; one
    that differs, or cannot tell, is an ExecutorError naming it and what differs.  Each piece is
    asked through bench.store.provenance's own functions, which any trajbench checkout has."""
    address = address_of(client)
    mine = environment()
    theirs: dict[str, dict] = {}
    for field, f in (("git_commit", provenance.git_commit), ("lock_sha256", provenance.lock_hash),
                     ("versions", provenance.versions)):
        try:
            got = call(client.run, address, f, workers=workers)
        except ExecutorError:
            raise
        except Exception as e:  # noqa: BLE001 -- its checkout lacks what this one has
            raise ExecutorError(f"--scheduler {address}: a worker cannot report its environment "
                                f"({type(e).__name__}: {e}); refused") from None
        for w, v in got.items():
            theirs.setdefault(w, {})[field] = v
    for w, env in sorted(theirs.items()):
        for field, value in mine.items():
            if env.get(field) != value:
                raise ExecutorError(f"--scheduler {address}: worker {w} runs another environment "
                                    f"({_differs(field, env.get(field), value)}); refused, rows of "
                                    "two environments are never mixed in one table")
    return set(theirs)


def _differs(field: str, theirs, mine) -> str:
    if field == "versions":
        pkg = next(k for k in sorted(set(theirs or {}) | set(mine)) if (theirs or {}).get(k) != mine.get(k))
        return f"{pkg} {(theirs or {}).get(pkg)} there, {mine.get(pkg)} here"
    return f"{field} {theirs} there, {mine} here"


SCHEMES = ("tcp",)  # tls:// needs certificates and ucx:// a package trajbench does not take
MAX_HANDSHAKE_BYTES = 64 * 2**20  # a dask handshake is a few hundred bytes


def _probe(scheduler: str) -> None:
    """Reach the scheduler's socket ourselves first, each step bounded by CONNECT_TIMEOUT_S: a
    dask scheduler speaks first (its handshake: an 8-byte length, then that many bytes), so a
    listener that stays silent, or answers something else (an HTTP proxy), is refused here, not
    left to a Client that waits forever or allocates the length it read from an HTTP header."""
    where = f"--scheduler {scheduler}"
    scheme, _, loc = scheduler.rpartition("://")
    scheme = scheme or "tcp"
    if loc.startswith("["):  # [IPv6]:port
        if "]" not in loc:
            raise ExecutorError(f"{where}: not a scheduler address (an IPv6 host needs its ])")
        host, _, rest = loc[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else ("" if not rest else None)
    else:
        host, _, port = loc.partition(":")
    try:
        port = int(port) if port else 8786  # dask's default port
    except (TypeError, ValueError):
        raise ExecutorError(f"{where}: not a scheduler address (HOST:PORT)") from None
    if not host:
        raise ExecutorError(f"{where}: not a scheduler address (no host)")
    if not isinstance(port, int) or not 0 < port < 65536:
        raise ExecutorError(f"{where}: port {port} is not in 1..65535")
    if scheme not in SCHEMES:
        raise ExecutorError(f"{where}: the {scheme}:// protocol is not supported; "
                            "use tcp://HOST:PORT (an SSH tunnel for a remote cluster)")
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S) as sock:
            end = time.monotonic() + CONNECT_TIMEOUT_S
            head = _receive(sock, 8, end, where)
            size = struct.unpack("<Q", head)[0]
            if size > MAX_HANDSHAKE_BYTES:
                raise ExecutorError(f"{where}: answered {head!r}..., not a dask scheduler "
                                    "(an HTTP server or proxy?)")
            _receive(sock, size, end, where)  # the whole handshake, within the same bound
    except ExecutorError:
        raise
    except TimeoutError:
        raise ExecutorError(f"{where}: no answer within {CONNECT_TIMEOUT_S} s (a listener that "
                            "is not a dask scheduler, or one that hangs)") from None
    except OSError as e:
        raise ExecutorError(f"{where}: cannot connect ({e.strerror or e})") from None
    except (OverflowError, ValueError, UnicodeError) as e:  # a port past 65535, a bad host name
        raise ExecutorError(f"{where}: not a scheduler address ({e})") from None


def _receive(sock, n: int, end: float, where: str) -> bytes:
    """n bytes, or TimeoutError past the monotonic clock `end`."""
    data = b""
    while len(data) < n:
        left = end - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        chunk = sock.recv(min(n - len(data), 1 << 16))
        if not chunk:
            raise ExecutorError(f"{where}: closed the connection mid-handshake; not a dask "
                                "scheduler")
        data += chunk
    return data


def _drop_all_exit(loop, context) -> None:
    """distributed ends its own pending gathers with AllExit when the client closes while they wait
    (the run stopping on an ExecutorError mid-wait); asyncio then logs "Task exception was never
    retrieved" with a traceback at exit, six lines after the run's one-line error.  AllExit is
    distributed's internal stop signal, not news about the run; anything else goes to asyncio's
    own handler, as before."""
    from distributed.client import AllExit  # lazily: dask loads only for a dask run

    if not isinstance(context.get("exception"), AllExit):
        loop.default_exception_handler(context)


@contextmanager
def dask_client(scheduler: str | None, jobs: int):
    """A client of the cluster at `scheduler`, or of a LocalCluster of `jobs` single-threaded
    worker processes when no address is given (closed on exit).  A scheduler that cannot be used
    (no answer within CONNECT_TIMEOUT_S, not a dask scheduler, another protocol) is an
    ExecutorError of one line: every way Client() fails is mapped to one."""
    if scheduler:  # before dask is imported: a bad address is refused at once
        _probe(scheduler)
    from dask.distributed import Client, LocalCluster

    cluster = None if scheduler else LocalCluster(n_workers=max(1, jobs), threads_per_worker=1,
                                                  processes=True, dashboard_address=None)
    try:
        client = Client(scheduler or cluster, timeout=CONNECT_TIMEOUT_S)
    except (Exception, MemoryError) as e:  # noqa: BLE001 -- any failure to connect is one line
        if cluster is not None:
            cluster.close()
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ExecutorError(f"--scheduler {scheduler}: cannot use it as a dask scheduler within "
                            f"{CONNECT_TIMEOUT_S} s ({type(e).__name__}: {first})") from None
    client.loop.asyncio_loop.set_exception_handler(_drop_all_exit)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@contextmanager
def quiet(prefix: str):
    """Loggers `prefix` and below at CRITICAL for the duration (dask's configuration gives some of
    them levels of their own, set when it is imported: so after the import)."""
    import importlib
    import logging

    importlib.import_module(prefix)

    logs = [logging.getLogger(prefix)] + [logging.getLogger(n) for n in
                                          list(logging.root.manager.loggerDict)
                                          if n.startswith(prefix + ".")]
    levels = [log.level for log in logs]
    for log in logs:
        log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for log, level in zip(logs, levels, strict=True):
            log.setLevel(level)
