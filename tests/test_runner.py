"""The sweep runner: baseline regression gate, compare, resume after a kill, timeouts, bad configs."""

import csv
import select
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bench.store.compare import compare
from bench.store.schema import read_rows
from bench.sweep.config import ConfigError, load_config
from bench.sweep.runner import run_sweep

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "results" / "baseline.csv"


@pytest.fixture(scope="module")
def baseline_run(tmp_path_factory):
    cfg = load_config(ROOT / "bench" / "configs" / "baseline.toml")
    return run_sweep(cfg, tmp_path_factory.mktemp("b") / "run", quiet=True, save_profiles=False)


def test_no_solver_is_less_optimal_than_the_committed_baseline(baseline_run):
    rows, worse = compare(BASELINE, baseline_run, tol_gap=0.002)
    assert len(rows) == len(read_rows(BASELINE)) and len(rows) > 20
    assert worse == []


def _rewrite(src: Path, dst: Path, key: str, **changes) -> None:
    """A copy of `src` with one row changed as a run would have written it: a gap moves the
    verified cost with it (an empty gap: a row without a cost), for the reader recomputes the
    gap and refuses a row whose stored one differs."""
    rows = read_rows(src)
    for r in rows:
        if r["key"] == key:
            r.update({k: str(v) for k, v in changes.items()})
            if changes.get("gap", None) == "":
                r["cost"] = ""
            elif "gap" in changes:
                ref = float(r["reference_cost"])
                r["cost"] = repr(ref * (1 + float(changes["gap"])))
                r["gap"] = repr((float(r["cost"]) - ref) / ref)
    with open(dst, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def test_a_worsened_gap_fails_the_comparison(baseline_run, tmp_path):
    src = baseline_run / "results.csv"
    key = "shin|arch|1|40|40"
    gap = float(next(r for r in read_rows(src) if r["key"] == key)["gap"])
    _rewrite(src, tmp_path / "worse.csv", key, gap=gap + 0.005)
    _, worse = compare(src, tmp_path / "worse.csv")
    assert len(worse) == 1 and key in worse[0] and "gap" in worse[0]
    _rewrite(src, tmp_path / "small.csv", key, gap=gap + 0.001)  # within tolerance
    assert compare(src, tmp_path / "small.csv")[1] == []
    _rewrite(src, tmp_path / "broken.csv", key, status="failed", feasible="False", gap="")
    _, worse = compare(src, tmp_path / "broken.csv")
    assert "failed" in worse[0] and "infeasible" in worse[0]


def test_compare_command_exit_codes(baseline_run, tmp_path):
    src = baseline_run / "results.csv"
    _rewrite(src, tmp_path / "worse.csv", "toppra|arch|1|100|", gap=0.5)
    cmd = [sys.executable, "-m", "bench", "compare"]
    ok = subprocess.run(cmd + [str(src), str(src)], capture_output=True, text=True, cwd=ROOT)
    bad = subprocess.run(cmd + [str(src), str(tmp_path / "worse.csv")], capture_output=True,
                         text=True, cwd=ROOT)
    assert ok.returncode == 0 and "no row worse" in ok.stdout
    assert bad.returncode == 1 and "toppra|arch|1|100|" in bad.stdout and "WORSE" in bad.stdout


SMALL = """
fixtures = ["arch", "line"]
kappas = [1.0]
repeat = 1
[reference]
grid = 400
second_grid = 800
[solvers.shin]
grids = [[40, 40], [60, 60], [80, 80]]
[solvers.socp-casadi]
grids = [100, 150]
[solvers.copp-ra]
grids = [100]
"""


# The run to be killed, held after its `n`-th row: the row is fsynced, then the writer waits on an
# event nobody sets, so the kill lands between two rows however fast or loaded the machine is.
_HELD = """
import contextlib, sys, threading
import bench.sweep.runner as runner
from bench.cli import main

real = runner.appender


@contextlib.contextmanager
def held(file, table):
    with real(file, table) as add:
        written = []

        def add_then_hold(rows):
            add(rows)
            written.extend(rows)
            if len(written) >= int(sys.argv[1]):
                print("held", flush=True)
                threading.Event().wait()
        yield add_then_hold


runner.appender = held
sys.exit(main(sys.argv[2:]))
"""
HANG_S = 300  # a guard against a hung run, not a timing


def test_interrupted_sweep_resumes_without_losing_rows(tmp_path):
    cfg_file = tmp_path / "small.toml"
    cfg_file.write_text(SMALL)
    out = tmp_path / "run"
    argv = ["run", "--config", str(cfg_file), "--out", str(out), "--quiet"]
    cmd = [sys.executable, "-m", "bench", *argv]
    proc = subprocess.Popen([sys.executable, "-c", _HELD, "3", *argv], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], HANG_S)
        line = proc.stdout.readline() if ready else ""
    finally:
        proc.kill()
        proc.wait()
    assert line == "held\n", proc.stderr.read()
    before = read_rows(out / "results.csv")
    total = len(load_config(cfg_file).tasks())
    assert len(before) == 3 < total
    with open(out / "results.csv", "a") as f:  # as if the kill had come in the middle of a write
        f.write("copp-ra|line|1|100|,copp-ra,li")
    res = subprocess.run(cmd + ["--resume"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    after = read_rows(out / "results.csv")
    keys = [r["key"] for r in after]
    assert len(keys) == len(set(keys)) == total
    assert after[: len(before)] == before  # finished rows kept as they were, not recomputed
    assert (out / "report" / "report.md").exists()


def answer_or_hang(task, repeat):  # a row's work in its child: answer at once, or never
    if task["hang"]:
        import threading

        threading.Event().wait()  # no one sets it: only the runner's limit ends this row
    return {"status": "optimal", "message": ""}, None, None, None


def test_a_hanging_run_is_recorded_as_timeout_and_the_sweep_goes_on():
    """One row never answers, the next answers at once: the first is a timeout, the second is
    still run and recorded.  No work is timed: the limit (5 s) only has to outlast a child that
    answers immediately, and nothing waits for anything but the runner's own events."""
    from bench.sweep.executors import Done, Failed, local_map

    tasks = [(0, ({"hang": True}, 1)), (1, ({"hang": False}, 1))]
    # one after the other (jobs 1): the second row starts only once the first is given up
    done = [ev for ev in local_map(answer_or_hang, tasks, jobs=1, timeout_s=5.0)
            if isinstance(ev, Done | Failed)]
    assert [ev.key for ev in done] == [0, 1]
    assert isinstance(done[0], Failed) and done[0].status == "timeout"
    assert "no answer within 5 s" in done[0].message
    assert isinstance(done[1], Done) and done[1].value[0]["status"] == "optimal"


@pytest.mark.parametrize("text, needle", [
    ('[solvers.simplex]\ngrids = [10]', "unknown solver 'simplex'"),
    ('fixtures = ["moon"]\n[solvers.shin]\ngrids = [[40, 40]]', "unknown fixture 'moon'"),
    ('kappas = [2.0]\n[solvers.shin]\ngrids = [[40, 40]]', "kappas: 2.0 is not a number in [0, 1]"),
    ('[solvers.shin]\ngrids = [40]', "solvers.shin.grids: 40 is not [Np, Nv]"),
    ('[solvers.toppra]\ngrids = [0]', "solvers.toppra.grids: 0 is not an integer"),
    ('[solvers.shin\ngrids = 1', "bad.toml"),
    ('[solvers.shin]\ngrids = [[40, 40]]\ntols = [1e-3]', "solvers.shin.tols: shin has no stopping"),
    ('[solvers.idp]\ngrids = [[40, 8]]\ntols = [1e-3, 1e-3]', "solvers.idp.tols"),
    ('[solvers.idp]\ngrids = [[40, 8]]\ntols = [-1]', "tols: -1 is not a number in [0, 1)"),
])
def test_bad_config_is_rejected_naming_the_entry(tmp_path, text, needle):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(f)
    assert needle in str(e.value)


def test_run_refuses_to_overwrite_without_resume(baseline_run):
    with pytest.raises(ValueError, match="--resume"):
        run_sweep(load_config(ROOT / "bench" / "configs" / "baseline.toml"), baseline_run, quiet=True)


def test_report_is_rebuilt_from_a_results_directory(baseline_run, tmp_path):
    from bench.report.sweep_report import write_report

    shutil.copytree(baseline_run, tmp_path / "r")
    md = write_report(tmp_path / "r", tmp_path / "rep").read_text()
    assert "## Joint selection" in md and "| singh-all |" in md and "pareto_arch.png" in md
    assert (tmp_path / "rep" / "gap_vs_grid.png").exists()
    assert (tmp_path / "rep" / "report.html").exists() and (tmp_path / "r" / "results.parquet").exists()
    assert md.startswith("# trajbench report: r\n\nSummary")
    # the report of a directory holding only the parquet is the same
    (tmp_path / "r" / "results.csv").unlink()
    assert write_report(tmp_path / "r", tmp_path / "rep2").read_text() == md


def test_dask_executor_gives_the_same_rows_as_the_local_one(baseline_run, tmp_path):
    cfg = load_config(ROOT / "bench" / "configs" / "baseline.toml")
    cfg.jobs = 2
    out = run_sweep(cfg, tmp_path / "dask", quiet=True, save_profiles=False, executor="dask")
    local = {r["key"]: r for r in read_rows(baseline_run / "results.csv")}
    dask = {r["key"]: r for r in read_rows(out / "results.csv")}
    assert local.keys() == dask.keys()
    for k, r in local.items():  # the two run in processes with other BLAS threads: rounding apart
        assert r["status"] == dask[k]["status"] and r["feasible"] == dask[k]["feasible"], k
        for col in ("cost", "gap"):
            if r[col]:
                assert float(dask[k][col]) == pytest.approx(float(r[col]), rel=1e-9, abs=1e-12), k
        assert dask[k]["parallel"] == "True"


def _compiled_sweeps(conn):  # runs in a row's child process
    from solvers.dp import core as dp_core
    from solvers.dp import idp

    # the entry points (their callees compile inside them and record no signature of their own)
    conn.send([len(k.signatures) for k in (dp_core._sweep, idp._reach)])
    conn.close()


def test_row_children_start_with_the_dp_already_compiled():
    """The forkserver preloads the DP's and idp's machine code, so no row pays numba's cache load
    (nor, on a fresh clone, its compilation)."""
    from bench.sweep.executors import forkserver_context

    ctx = forkserver_context()
    rx, tx = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_compiled_sweeps, args=(tx,))
    p.start()
    tx.close()
    assert min(rx.recv()) >= 1
    p.join()


def test_a_row_per_stopping_tolerance_with_its_own_key_and_pareto_line(tmp_path):
    """`tols` gives idp a row per tolerance (key ...|tol=0.01), run at that tolerance: the looser
    one stops after fewer passes and costs no less; a resumed run recomputes neither; the report
    draws them as two lines."""
    from bench.report.sweep_report import write_report

    cfg_file = tmp_path / "tols.toml"
    cfg_file.write_text("""
fixtures = ["arch"]
kappas = [1.0]
repeat = 1
[reference]
grid = 400
second_grid = 400
[solvers.idp]
grids = [[200, 8]]
tols = [0.01, 1e-5]
""")
    cfg = load_config(cfg_file)
    out = run_sweep(cfg, tmp_path / "run", quiet=True)
    rows = {r["key"]: r for r in read_rows(out / "results.csv")}
    loose, tight = rows["idp|arch|1|200|8|tol=0.01"], rows["idp|arch|1|200|8|tol=1e-05"]
    assert float(loose["tol"]) == 0.01 and loose["status"] == tight["status"] == "optimal"
    assert float(loose["cost"]) >= float(tight["cost"]) * (1 - 1e-12)
    assert float(loose["cost"]) > float(tight["cost"])  # the tolerance reached the solver
    run_sweep(cfg, out, resume=True, quiet=True)
    assert len(read_rows(out / "results.csv")) == 2
    md = write_report(out, tmp_path / "rep").read_text()
    assert "200x8 tol=0.01" in md


def test_every_row_has_its_own_warm_up_solve(monkeypatch):
    """Every row times `repeat` solves after one untimed warm-up solve of its own, whatever the
    worker ran before: rows are timed alike (docs/results.md states this rule)."""
    import bench.sweep.runner as runner
    from solvers import get_solver

    calls = []
    cls = type(get_solver("copp-ra"))
    real = cls._solve

    def counted(self, problem, dyn, **params):
        calls.append(len(dyn.s))
        return real(self, problem, dyn, **params)

    monkeypatch.setattr(cls, "_solve", counted)
    for fixture, grid in (("line", 20), ("arch", 30), ("line", 40)):
        row, *_ = runner.row_task({"solver": "copp-ra", "fixture": fixture, "kappa": 1.0,
                                   "grid": grid}, repeat=3)
        assert row["status"] == "optimal" and row["repeats"] == 3
    assert calls == [21] * 4 + [31] * 4 + [41] * 4
