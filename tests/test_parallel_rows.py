"""Rows on long-lived workers: each worker serves many rows, is pinned to a core of its own when
several run at once, runs with one BLAS thread, and a hang or a death costs only its own row (the
worker is replaced, the rows after it still run).  A sweep on two workers gives the rows of a
serial one."""

import os
import threading

import pytest

from bench.store.schema import read_rows
from bench.sweep.config import load_config
from bench.sweep.executors import THREAD_VARS, Done, Failed, core_plan, local_map
from bench.sweep.runner import run_sweep

TWO_CORES = pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two cores")


def where(task, repeat):  # a row of a test: says which process, cores and BLAS threads ran it
    if task.get("hang"):
        threading.Event().wait()  # no one sets it: only the limit ends this row
    if task.get("die"):
        os._exit(3)
    return os.getpid(), sorted(os.sched_getaffinity(0)), {v: os.environ.get(v) for v in THREAD_VARS}


def _run(tasks, jobs, timeout_s=60.0):
    return [ev for ev in local_map(where, list(enumerate((t, 1) for t in tasks)), jobs, timeout_s)
            if isinstance(ev, Done | Failed)]


@TWO_CORES
def test_two_workers_serve_every_row_each_on_its_own_core_with_one_blas_thread():
    before = {v: os.environ.get(v) for v in THREAD_VARS}
    events = _run([{}] * 8, jobs=2)
    assert all(isinstance(ev, Done) for ev in events) and len(events) == 8
    pids = {ev.value[0] for ev in events}
    assert len(pids) == 2 and os.getpid() not in pids  # two processes for eight rows
    cores = {ev.value[0]: tuple(ev.value[1]) for ev in events}
    assert sorted(cores.values()) == [(c,) for c in core_plan(2)]  # one core each, not the same
    assert all(ev.value[2] == {v: "1" for v in THREAD_VARS} for ev in events)
    assert {v: os.environ.get(v) for v in THREAD_VARS} == before  # the runner keeps its own


def test_one_worker_is_not_pinned():
    assert core_plan(1) == [None]
    [ev] = _run([{}], jobs=1)
    assert ev.value[1] == sorted(os.sched_getaffinity(0))


def test_a_hang_or_a_death_costs_only_its_own_row_and_its_worker():
    events = _run([{"hang": True}, {}, {"die": True}, {}, {}], jobs=1, timeout_s=3.0)
    by_key = {ev.key: ev for ev in events}
    assert sorted(by_key) == [0, 1, 2, 3, 4]
    assert isinstance(by_key[0], Failed) and by_key[0].status == "timeout"
    assert isinstance(by_key[2], Failed) and "worker died (exit 3)" in by_key[2].message
    done = [by_key[k] for k in (1, 3, 4)]
    assert all(isinstance(ev, Done) for ev in done)
    # the hung worker was replaced before row 1, the dead one before row 3; 3 and 4 share one
    assert done[0].value[0] != done[1].value[0] == done[2].value[0]
    for pid in {done[0].value[0], done[1].value[0]}:  # none is left behind by the map
        assert not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z"


TINY = """
fixtures = ["arch", "line"]
kappas = [1.0]
repeat = 1
[reference]
grid = 100
second_grid = 200
[solvers.copp-ra]
grids = [50, 60]
[solvers.shin]
grids = [[30, 30]]
"""


@TWO_CORES
def test_a_sweep_on_two_workers_gives_the_rows_of_a_serial_one(tmp_path):
    (tmp_path / "t.toml").write_text(TINY)
    rows = {}
    for jobs in (1, 2):
        cfg = load_config(tmp_path / "t.toml", {"jobs": jobs})
        out = run_sweep(cfg, tmp_path / f"j{jobs}", quiet=True, cache_dir=tmp_path / "cache")
        rows[jobs] = {r["key"]: r for r in read_rows(out / "results.csv")}
    assert sorted(rows[1]) == sorted(rows[2]) and len(rows[1]) == 6
    for key, r in rows[1].items():
        q = rows[2][key]
        assert (q["status"], q["feasible"]) == (r["status"], r["feasible"]), key
        assert float(q["cost"]) == pytest.approx(float(r["cost"]), rel=1e-9), key
        assert r["parallel"] in (False, "False") and q["parallel"] in (True, "True")
