"""Sweeps and studies on a real dask.distributed deployment: a `dask scheduler` and `dask worker`
processes on 127.0.0.1, started from this venv, and the faults a cluster has -- a worker killed
mid-run, the scheduler killed mid-run, a worker of another trajbench commit."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from dask_deployment import HANG_S, ROOT, deployer

from bench.criterion.study import CRITERION, TIMING_COLUMNS
from bench.store.schema import RESULTS
from bench.store.table import read_table
from bench.sweep.config import load_config
from bench.sweep.dask_rows import dask_map
from bench.sweep.executor_types import Done, ExecutorError, Failed, Started
from bench.sweep.runner import run_sweep

CONFIG = """
fixtures = ["arch", "spring"]
kappas = [1.0]
repeat = 1
jobs = 2
[reference]
grid = 200
second_grid = 400
[solvers.copp-ra]
grids = [50, 60, 80, 100]
[solvers.toppra]
grids = [50, 60, 80, 100]
"""
N_ROWS = 2 * 8
STUDY = ["--paths", "4", "--seed", "3", "--grid", "20", "--nv", "20", "--kappa", "1", "--ref-grid",
         "100", "--no-sensitivity", "--quiet"]
TIMING = {"setup_s", "compute_s", "compute_std_s", "wall_s", "peak_rss_mb", "peak_mem_mb",
          "parallel"} | TIMING_COLUMNS


@pytest.fixture
def deploy(tmp_path_factory, request):
    return deployer(tmp_path_factory, request)


@pytest.fixture(scope="module")
def cfg_file(tmp_path_factory):
    f = tmp_path_factory.mktemp("cfg") / "deploy.toml"
    f.write_text(CONFIG)
    return f


@pytest.fixture(scope="module")
def local_rows(cfg_file, tmp_path_factory):
    out = run_sweep(load_config(cfg_file), tmp_path_factory.mktemp("local") / "run", quiet=True,
                    save_profiles=False)
    return _keyed(out / "results.csv")


def _keyed(csv_file: Path) -> dict:
    rows = read_table(csv_file, RESULTS, strict=True)
    keys = [r["key"] for r in rows]
    assert len(keys) == len(set(keys)), "a row written twice"
    return {r["key"]: r for r in rows}


def _trajbench(*argv, wait=True):
    cmd = [sys.executable, "-m", "bench", *map(str, argv)]
    kw = dict(cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.PIPE,
              stderr=subprocess.PIPE, text=True)
    if wait:
        return subprocess.run(cmd, timeout=HANG_S * 2, **kw)
    return subprocess.Popen(cmd, **kw)


def _same(a: dict, b: dict) -> None:
    """Every row of a in b alike: statuses exactly, numbers to 1e-9 relative, timings aside."""
    assert a.keys() == b.keys()
    for k, r in a.items():
        for col, v in r.items():
            if col in TIMING or v == b[k][col]:
                continue
            try:
                assert float(b[k][col]) == pytest.approx(float(v), rel=1e-9, abs=1e-12), (k, col)
            except ValueError:
                assert _json_close(json.loads(v), json.loads(b[k][col])), (k, col, v, b[k][col])


def _json_close(x, y) -> bool:
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(_json_close(x[k], y[k]) for k in x)
    if isinstance(x, list):
        return isinstance(y, list) and len(x) == len(y) and all(map(_json_close, x, y))
    if isinstance(x, float) and isinstance(y, (int, float)):
        return y == pytest.approx(x, rel=1e-9, abs=1e-12)
    return x == y


def _rows_written(csv_file: Path) -> int:
    if not csv_file.exists():
        return 0
    with open(csv_file, newline="") as f:
        return max(0, sum(1 for _ in csv.reader(f)) - 1)


def _when_rows_written(proc, csv_file: Path, n: int = 1) -> int:
    """Block until the run has written n rows (the event the faults wait for); its count."""
    deadline = time.monotonic() + HANG_S
    while _rows_written(csv_file) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no row written"
        time.sleep(0.05)
    return _rows_written(csv_file)


def test_a_sweep_on_the_deployment_gives_the_local_rows(deploy, cfg_file, local_rows, tmp_path):
    d = deploy(2)
    res = _trajbench("run", "--config", cfg_file, "--out", tmp_path / "r", "--executor", "dask",
                     "--scheduler", d.address, "--quiet")
    assert res.returncode == 0, res.stderr
    rows = _keyed(tmp_path / "r" / "results.csv")
    assert len(rows) == N_ROWS
    _same(local_rows, rows)
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["executor"] == "dask" and meta["scheduler"] == d.address

    # the criterion study through the same deployment, against a local one
    res = _trajbench("criterion", *STUDY, "--executor", "dask", "--scheduler", d.address, "--out",
                     tmp_path / "kd")
    assert res.returncode == 0, res.stderr
    res = _trajbench("criterion", *STUDY, "--jobs", "2", "--out", tmp_path / "kl")
    assert res.returncode == 0, res.stderr
    on_dask, local = (read_table(tmp_path / k / "criterion.csv", CRITERION, strict=True)
                      for k in ("kd", "kl"))
    assert len(local) == 4
    _same({r["path"]: r for r in local}, {r["path"]: r for r in on_dask})


def test_a_worker_killed_mid_run_loses_and_repeats_nothing(deploy, cfg_file, local_rows, tmp_path):
    d = deploy(2)
    csv_file = tmp_path / "r" / "results.csv"
    run = _trajbench("run", "--config", cfg_file, "--out", tmp_path / "r", "--executor", "dask",
                     "--scheduler", d.address, "--quiet", wait=False)
    try:
        _when_rows_written(run, csv_file)
        with d.client() as c:  # the worker to kill holds a task right now
            deadline = time.monotonic() + HANG_S
            while True:
                busy = {c.scheduler_info()["workers"][w]["name"] for w, ts in c.processing().items()
                        if ts}
                if busy or time.monotonic() > deadline:
                    break
                time.sleep(0.02)
        at_kill = _rows_written(csv_file)
        assert busy and at_kill < N_ROWS, "the run ended before a worker could be killed"
        d.kill(d.workers[sorted(busy)[0]])
        out, err = run.communicate(timeout=HANG_S * 2)
    finally:
        run.kill()
    assert run.returncode == 0, err
    rows = _keyed(csv_file)  # each row exactly once: the lost task re-ran on the other worker
    assert len(rows) == N_ROWS
    _same(local_rows, rows)
    assert all(r["status"] != "failed" for r in rows.values())


def test_a_lost_scheduler_stops_the_run_and_resume_finishes_it(deploy, cfg_file, local_rows,
                                                               tmp_path):
    d = deploy(2)
    out = tmp_path / "r"
    run = _trajbench("run", "--config", cfg_file, "--out", out, "--executor", "dask",
                     "--scheduler", d.address, "--quiet", wait=False)
    try:
        _when_rows_written(run, out / "results.csv")
        d.kill(d.scheduler)
        # the event is the run's own exit (HANG_S only guards a hang): that it stopped because the
        # scheduler was lost, not by finishing, is the exit status, its message and the rows left
        _, err = run.communicate(timeout=HANG_S)
    finally:
        run.kill()
    assert run.returncode == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and d.address in lines[0] and "lost" in lines[0], err
    kept = _keyed(out / "results.csv")  # whole rows only, each once
    assert 1 <= len(kept) < N_ROWS
    res = _trajbench("run", "--config", cfg_file, "--out", out, "--resume", "--quiet")
    assert res.returncode == 0, res.stderr
    rows = _keyed(out / "results.csv")
    assert len(rows) == N_ROWS and all(rows[k] == r for k, r in kept.items())
    _same(local_rows, rows)


def test_a_worker_of_another_commit_is_refused(deploy, cfg_file, tmp_path):
    """The worker runs from a clone of this checkout with one more (empty) commit: the same code,
    another git_commit -- a genuine other checkout, as a node with a stale install would be."""
    other = tmp_path / "other"
    subprocess.run(["git", "clone", "-q", "--shared", str(ROOT), str(other)], check=True)
    subprocess.run(["git", "-C", str(other), "-c", "user.name=t", "-c", "user.email=t@t", "commit",
                    "-q", "--allow-empty", "-m", "another commit"], check=True)
    theirs = subprocess.run(["git", "-C", str(other), "rev-parse", "HEAD"], capture_output=True,
                            text=True, check=True).stdout.strip()
    if (ROOT / "requirements.lock").exists():  # an untracked lock would be missing in the clone
        (other / "requirements.lock").write_bytes((ROOT / "requirements.lock").read_bytes())
    d = deploy(1)
    d.add_worker("stale", root=other)
    d.wait(2)
    res = _trajbench("run", "--config", cfg_file, "--out", tmp_path / "r", "--executor", "dask",
                     "--scheduler", d.address, "--quiet")
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert d.address in lines[0] and "git_commit" in lines[0] and theirs in lines[0], lines[0]
    assert not (tmp_path / "r").exists()


def _identity(x):
    return x


class _Fut:
    """A task the fake ran at submission: run_task's (ok, value or message, seconds)."""

    def __init__(self, c, key, out, task):
        self.c, self.key, self.out, self.task = c, key, out, task
        self.status = "finished"

    def done(self):
        return True

    def result(self, timeout=None):
        self.c.live -= 1
        return self.out

    def cancel(self):
        pass


class _FakeClient:
    """Counts what is submitted and not yet collected; workers a and b share this process's
    environment, a late joiner c (holding results from task `late_from` on) reports another
    commit.  It runs each task at once, as a worker would (run_task, its start event included)."""
    status, scheduler, live, peak = "running", "tcp://fake:1", 0, 0

    def __init__(self, late_from=None):
        self.late_from, self.handlers, self.current = late_from, {}, None

    def nthreads(self):
        return {"a": 1, "b": 2}

    def run(self, f, workers=None):
        from bench.store import provenance

        return {w: ("another" if w == "c" and f is provenance.git_commit else f())
                for w in workers or ("a", "b")}

    def who_has(self, futs):
        return {f.key: ("c" if self.late_from is not None and f.task >= self.late_from else "a",)
                for f in futs}

    def subscribe_topic(self, topic, handler):
        self.handlers[topic] = handler

    def unsubscribe_topic(self, topic):
        del self.handlers[topic]

    # what run_task asks of its worker
    address = "a"

    def log_event(self, topic, msg):
        self.handlers[topic]((0.0, msg))

    def get_current_task(self):
        return self.current

    def submit(self, run, fn, topic, args, pure):
        self.live += 1
        self.peak = max(self.peak, self.live)
        self.current = f"k{args[0]}"
        return _Fut(self, self.current, run(fn, topic, args), args[0])


@pytest.fixture
def fake(monkeypatch):
    """A _FakeClient, dask's wait() not waiting and run_task's get_worker() answering with it."""
    import dask.distributed
    import distributed

    c = _FakeClient()
    monkeypatch.setattr(dask.distributed, "wait", lambda *a, **k: None)
    monkeypatch.setattr(distributed, "get_worker", lambda: c)
    return c


def test_dask_map_bounds_the_tasks_in_flight(fake):
    """dask_map keeps what is submitted and not collected at max(jobs, 2 x threads) however many
    tasks there are (a long study must not flood the scheduler)."""
    got = [e.value for e in dask_map(_identity, [(i, (i,)) for i in range(50)], fake, jobs=1)
           if isinstance(e, Done)]
    assert sorted(got) == list(range(50)) and fake.peak == 6


def _no_file(x):
    if x % 2:
        raise FileNotFoundError(f"no file {x}")
    return x


def test_a_task_raising_oserror_is_a_failed_row_not_a_lost_scheduler(fake):
    events = [e for e in dask_map(_no_file, [(i, (i,)) for i in range(6)], fake)
              if not isinstance(e, Started)]
    assert sorted(e.key for e in events if isinstance(e, Done)) == [0, 2, 4]
    assert sorted(e.key for e in events if isinstance(e, Failed)) == [1, 3, 5]
    assert all("FileNotFoundError: no file" in e.message for e in events if isinstance(e, Failed))


def test_a_late_worker_of_another_commit_yields_no_row(fake):
    """A worker that joins after the start is checked before the first result it holds is
    yielded: the results before it come through, its own never does."""
    got = []
    fake.late_from = 9
    with pytest.raises(ExecutorError, match="worker c runs another environment.*git_commit another"):
        for e in dask_map(_identity, [(i, (i,)) for i in range(20)], fake):
            if isinstance(e, Done):
                got.append(e.value)
    assert sorted(got) == list(range(9))


@pytest.mark.parametrize("value", ["soon", 0, -5, True, 1e9])
def test_a_bad_no_worker_wait_is_refused_naming_its_key(fake, value):
    import dask.config

    from bench.sweep.dask_rows import NO_WORKER_KEY

    with dask.config.set({NO_WORKER_KEY: value}), pytest.raises(ExecutorError, match=NO_WORKER_KEY):
        list(dask_map(_identity, [(0, (0,))], fake))
