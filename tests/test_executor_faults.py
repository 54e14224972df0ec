"""An executor never blames a solver: real dask workers (tests/dask_deployment.py) killed before,
during and after rows, a row that hangs and one that kills its worker.  No row the executor did
not run may come back as a result, a row is timed from its start, and a cluster with no worker
is an ExecutorError naming the scheduler.

Each limit below is short and each wait for a worker longer than it by construction (a timer
started after the kill, never a race with the machine's speed): under the old rule (the clock
from submission) each of these tests records timeouts."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import dask.config
import pytest
from dask_deployment import HANG_S, ROOT, deployer
from faulty_rows import answer, hang_or_answer, kill_own_worker_or_answer

from bench.store.schema import RESULTS
from bench.store.table import read_table
from bench.sweep.dask_rows import NO_WORKER_KEY, dask_map
from bench.sweep.executor_types import Done, ExecutorError, Failed, Started

LIMIT_S = 2.0  # each task's limit; the tasks that should answer do so at once
LATE_S = LIMIT_S + 1.0  # a new worker is started this long after the old one is killed


@pytest.fixture
def deploy(tmp_path_factory, request):
    return deployer(tmp_path_factory, request)


def _events(d, fn, tasks, on=None, timeout_s=LIMIT_S):
    """dask_map's events through a client of deployment d; on(event) is called for each as it
    comes (the moment to kill a worker)."""
    got = []
    with d.client() as c, dask.config.set({NO_WORKER_KEY: HANG_S}):
        for ev in dask_map(fn, tasks, c, jobs=1, timeout_s=timeout_s):
            got.append(ev)
            if on is not None:
                on(ev)
    return got


def _answers(events) -> dict:
    """key -> value of every Done; no task answered twice, none failed."""
    assert not [e for e in events if isinstance(e, Failed)], events
    done = [e for e in events if isinstance(e, Done)]
    assert len(done) == len({e.key for e in done}), "a task answered twice"
    return {e.key: e.value for e in done}


def _later(seconds, f, *args):
    t = threading.Timer(seconds, f, args)
    t.daemon = True
    t.start()


def test_rows_wait_for_a_worker_killed_before_them_and_are_timed_from_their_start(deploy):
    d = deploy(1)
    d.kill(d.workers["w0"])  # the only worker, before any row
    _later(LATE_S, d.add_worker, "w1")
    events = _events(d, answer, [(k, (k,)) for k in range(4)])
    assert _answers(events) == {k: k for k in range(4)}


def test_a_worker_killed_during_a_row_costs_the_row_nothing(deploy, tmp_path):
    """Its row starts again on the next worker, and is timed from that start."""
    d = deploy(1)
    killed = []

    def kill_mid_row(ev):
        if ev == Started(0) and not killed:
            f, deadline = tmp_path / "started", time.monotonic() + HANG_S
            while not f.exists():  # the row itself, not just its start event
                assert time.monotonic() < deadline
                time.sleep(0.02)
            d.kill(d.workers["w0"])
            killed.append(ev)
            _later(LATE_S, d.add_worker, "w1")

    events = _events(d, answer, [(k, (k, str(tmp_path))) for k in range(3)], on=kill_mid_row)
    assert _answers(events) == {0: 0, 1: 1, 2: 2}
    assert events.count(Started(0)) == 2  # it ran twice: on w0, killed, and on w1


def test_no_worker_after_a_row_is_an_executor_error_and_no_row_is_blamed(deploy):
    """The worker dies once the next row's answer sits on it, not yet fetched: that answer is lost
    with it (the old executor waited for it for ever), and no row after the first is written."""
    d = deploy(1)
    after, killed = [], []

    def kill_after_first(ev, c):
        if isinstance(ev, Done) and not killed:
            deadline = time.monotonic() + 30  # the first's future and the next one's, finished
            while sum(st.status == "finished" for st in c.futures.values()) < 2:
                if time.monotonic() > deadline:
                    break
                time.sleep(0.02)
            d.kill(d.workers["w0"])
            killed.append(ev)
        after.append(ev)

    with d.client() as c, dask.config.set({NO_WORKER_KEY: 3}):
        with pytest.raises(ExecutorError) as e:
            for ev in dask_map(answer, [(k, (k,)) for k in range(6)], c, timeout_s=1.0):
                kill_after_first(ev, c)
    msg = str(e.value)
    assert d.address in msg and "no dask worker" in msg and "--resume" in msg, msg
    assert "\n" not in msg
    done = [ev for ev in after if isinstance(ev, Done | Failed)]
    assert done == [Done(0, 0)], after  # nothing blamed on a row, nothing written that did not run


@pytest.mark.slow  # the hung worker's restart: a fresh interpreter, and its imports again
def test_a_hung_row_is_a_timeout_and_the_rows_after_it_run(deploy):
    """One worker: the hung row's worker is restarted (dask cannot stop the task), the rest go
    on; before, every row queued behind the hung one was timed out with it."""
    d = deploy(1)
    events = _events(d, hang_or_answer, [(k, (k,)) for k in range(3)], timeout_s=3.0)
    [failed] = [e for e in events if isinstance(e, Failed)]
    assert failed.key == 0 and failed.status == "timeout"
    assert {e.key: e.value for e in events if isinstance(e, Done)} == {1: 1, 2: 2}


@pytest.mark.slow  # two nanny restarts of the worker, each a fresh interpreter
def test_a_row_that_kills_every_worker_is_failed_saying_so_and_its_neighbours_run(deploy):
    """The scheduler allows one death (allowed-failures = 1): the row that kills its worker is
    `failed` after the second, naming why, not a timeout; the row that sat beside it on the same
    worker (the scheduler counts it too) is submitted again and answers."""
    d = deploy(1, env={"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"})
    events = _events(d, kill_own_worker_or_answer, [(k, (k,)) for k in range(3)])
    [failed] = [e for e in events if isinstance(e, Failed)]
    assert failed.key == 0 and failed.status == "failed", failed
    assert "died 2 times" in failed.message and "while running it" in failed.message
    assert {e.key: e.value for e in events if isinstance(e, Done)} == {1: 1, 2: 2}


TINY = """
fixtures = ["arch"]
kappas = [1.0]
repeat = 1
[reference]
grid = 100
second_grid = 200
[solvers.toppra]
grids = [40, 50, 60, 70, 80, 90, 100, 110]
"""


@pytest.mark.slow  # a sweep, its resume and a deployment: about a minute on a loaded machine
def test_a_run_that_loses_its_only_worker_exits_2_and_resume_runs_the_rest(deploy, tmp_path):
    """The run as a user sees it: one line naming the scheduler, exit 2, the rows written all
    answers of toppra (none a timeout), and --resume, locally, runs the rows that never ran."""
    cfg, out = tmp_path / "tiny.toml", tmp_path / "r"
    cfg.write_text(TINY)
    d = deploy(1)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "DASK_TRAJBENCH__NO_WORKER_TIMEOUT": "5"}
    run = subprocess.Popen([sys.executable, "-m", "bench", "run", "--config", str(cfg), "--out",
                            str(out), "--executor", "dask", "--scheduler", d.address, "--timeout",
                            "30", "--quiet"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + HANG_S
        while not _rows(out):
            assert run.poll() is None and time.monotonic() < deadline, run.communicate()
            time.sleep(0.02)
        d.kill(d.workers["w0"])
        _, err = run.communicate(timeout=HANG_S)
    finally:
        run.kill()
    lines = err.strip().splitlines()
    assert run.returncode == 2 and len(lines) == 1, err
    assert d.address in lines[0] and "no dask worker" in lines[0], lines[0]
    kept = read_table(out / "results.csv", RESULTS, strict=True)
    assert 1 <= len(kept) < 8 and {r["status"] for r in kept} == {"optimal"}, kept
    res = subprocess.run([sys.executable, "-m", "bench", "run", "--config", str(cfg), "--out",
                          str(out), "--resume", "--quiet"], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=HANG_S)
    assert res.returncode == 0, res.stderr
    rows = read_table(out / "results.csv", RESULTS, strict=True)
    assert len(rows) == 8 and {r["status"] for r in rows} == {"optimal"}


def _rows(out: Path) -> int:
    f = out / "results.csv"
    return max(0, len(f.read_text().splitlines()) - 1) if f.exists() else 0
