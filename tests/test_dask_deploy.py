"""Sweeps and studies on a real dask.distributed deployment: a `dask scheduler` and `dask worker`
processes on 127.0.0.1, started from this venv, and the faults a cluster has -- a worker killed
mid-run, the scheduler killed mid-run, a worker of another trajbench commit."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.criterion.study import CRITERION, TIMING_COLUMNS
from bench.store.schema import RESULTS
from bench.store.table import read_table
from bench.sweep.cluster import dask_map
from bench.sweep.config import load_config
from bench.sweep.executors import Done, ExecutorError, Failed, Started
from bench.sweep.runner import run_sweep

ROOT = Path(__file__).resolve().parent.parent
HANG_S = 240  # a guard against a hung deployment, not a timing: the machine may be very loaded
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


def _dask(sub: str) -> list[str]:
    script = Path(sys.executable).with_name("dask")
    return [str(script), sub] if script.exists() else [sys.executable, "-m",
                                                        f"distributed.cli.dask_{sub}"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Deployment:
    """A scheduler and its workers, each in its own process group so a kill takes the nanny and
    its worker process together; `stop` kills whatever is left."""

    def __init__(self, tmp: Path):
        self.tmp, self.procs, self.workers = tmp, [], {}
        self.address = f"tcp://127.0.0.1:{_free_port()}"
        self.scheduler = self._start("scheduler", _dask("scheduler") + [
            "--host", "127.0.0.1", "--port", self.address.rsplit(":", 1)[1], "--no-dashboard"])

    def _start(self, name: str, cmd: list[str], root: Path = ROOT) -> subprocess.Popen:
        env = {**os.environ, "PYTHONPATH": str(root), "OMP_NUM_THREADS": "1"}
        log = open(self.tmp / f"{name}.log", "w")
        p = subprocess.Popen(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT,
                             start_new_session=True)
        log.close()
        self.procs.append(p)
        return p

    def add_worker(self, name: str, root: Path = ROOT) -> None:
        self.workers[name] = self._start(name, _dask("worker") + [
            self.address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard", "--host",
            "127.0.0.1", "--name", name], root)

    def client(self):
        from dask.distributed import Client

        return Client(self.address, timeout=HANG_S)

    def wait(self, n: int) -> None:
        with self.client() as c:
            c.wait_for_workers(n, timeout=HANG_S)

    @staticmethod
    def kill(p: subprocess.Popen) -> None:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(timeout=30)

    def stop(self) -> None:
        for p in self.procs:
            self.kill(p)


@pytest.fixture
def deploy(tmp_path_factory, request):
    """deploy(n_workers) -> a ready Deployment, stopped after the test whatever happens."""
    def make(n: int = 2) -> Deployment:
        d = Deployment(tmp_path_factory.mktemp("dask"))
        request.addfinalizer(d.stop)
        for i in range(n):
            d.add_worker(f"w{i}")
        d.wait(n)
        return d
    return make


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
    def __init__(self, c, v):
        self.c, self.v, self.key = c, v, f"k{v}"
        self.status = "error" if isinstance(v, Exception) else "finished"

    def done(self):
        return True

    def exception(self):
        self.c.live -= 1
        return self.v

    def result(self):  # as distributed's: what the task raised is raised here
        self.c.live -= 1
        if self.status == "error":
            raise self.v
        return self.v

    def cancel(self):
        pass


class _FakeClient:
    """Counts what is submitted and not yet collected; workers a and b share this process's
    environment, a late joiner c (holding results from task `late_from` on) reports another
    commit."""
    status, scheduler, live, peak = "running", "tcp://fake:1", 0, 0

    def __init__(self, late_from=None):
        self.late_from = late_from

    def scheduler_info(self):
        return {"workers": {"a": {"nthreads": 1}, "b": {"nthreads": 2}}}

    def run(self, f, workers=None):
        from bench.store import provenance

        return {w: ("another" if w == "c" and f is provenance.git_commit else f())
                for w in workers or ("a", "b")}

    def who_has(self, futs):
        return {f.key: ("c" if self.late_from is not None and f.v >= self.late_from else "a",)
                for f in futs}

    def submit(self, fn, *args, pure):
        self.live += 1
        self.peak = max(self.peak, self.live)
        try:
            return _Fut(self, fn(*args))
        except Exception as e:  # noqa: BLE001 -- what a worker would report
            return _Fut(self, e)


def test_dask_map_bounds_the_tasks_in_flight(monkeypatch):
    """dask_map keeps what is submitted and not collected at max(jobs, 2 x threads) however many
    tasks there are (a long study must not flood the scheduler)."""
    import dask.distributed

    monkeypatch.setattr(dask.distributed, "wait", lambda *a, **k: None)
    c = _FakeClient()
    got = [e.value for e in dask_map(_identity, [(i, (i,)) for i in range(50)], c, jobs=1)
           if isinstance(e, Done)]
    assert sorted(got) == list(range(50)) and c.peak == 6


def _no_file(x):
    if x % 2:
        raise FileNotFoundError(f"no file {x}")
    return x


def test_a_task_raising_oserror_is_a_failed_row_not_a_lost_scheduler(monkeypatch):
    import dask.distributed

    monkeypatch.setattr(dask.distributed, "wait", lambda *a, **k: None)
    events = [e for e in dask_map(_no_file, [(i, (i,)) for i in range(6)], _FakeClient())
              if not isinstance(e, Started)]
    assert sorted(e.key for e in events if isinstance(e, Done)) == [0, 2, 4]
    assert sorted(e.key for e in events if isinstance(e, Failed)) == [1, 3, 5]
    assert all("FileNotFoundError: no file" in e.message for e in events if isinstance(e, Failed))


def test_a_late_worker_of_another_commit_yields_no_row(monkeypatch):
    """A worker that joins after the start is checked before the first result it holds is
    yielded: the results before it come through, its own never does."""
    import dask.distributed

    monkeypatch.setattr(dask.distributed, "wait", lambda *a, **k: None)
    got = []
    with pytest.raises(ExecutorError, match="worker c runs another environment.*git_commit another"):
        for e in dask_map(_identity, [(i, (i,)) for i in range(20)], _FakeClient(late_from=9)):
            if isinstance(e, Done):
                got.append(e.value)
    assert sorted(got) == list(range(9))
