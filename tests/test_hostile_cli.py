"""A hostile probe of the command line, the store and the sweep: one test per class of failure.
Each class once gave a silent wrong answer or a traceback; now each is a refusal (exit 2, one line
naming the file, option or key) before any work, or the right answer."""

import csv
import datetime as dt
import json
import resource
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from cli_check import refused

from bench.cli import main
from bench.cli import runs as cli_runs
from bench.criterion.study import _resume, run_study
from bench.store.schema import RESULTS, read_rows, task_key
from bench.store.table import ResultsError, repair_table, write_table
from bench.sweep.cluster import dask_client
from bench.sweep.config import load_config
from bench.sweep.executors import ExecutorError
from bench.sweep.runner import _finish, row_task, run_sweep
from solvers import REGISTRY

ROOT = Path(__file__).resolve().parent.parent
PY = [sys.executable, "-m", "bench"]
HANG_S = 300  # a guard against a hang, never a timing


def _no_work(monkeypatch, module: str, name: str) -> list:
    """Replace the first step of the real work with a recorder: a refusal must come before it
    (an event, where a wall-clock limit would only say the work had not got far)."""
    calls: list = []
    monkeypatch.setattr(f"{module}.{name}", lambda *a, **k: calls.append(a) or pytest.fail(
        f"{name} started before the refusal"))
    return calls
TINY = """
fixtures = ["arch"]
kappas = [1.0]
repeat = 1
[reference]
grid = {ref}
second_grid = 400
[solvers.copp-ra]
grids = {grids}
"""




def _one_line(res: subprocess.CompletedProcess, *needles) -> None:
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, (res.returncode, res.stderr)
    assert lines[0].startswith("trajbench: error:"), lines
    for n in needles:
        assert n in lines[0], lines


def _config(tmp_path: Path, name="c.toml", ref=200, grids="[50]") -> Path:
    f = tmp_path / name
    f.write_text(TINY.format(ref=ref, grids=grids))
    return f


@pytest.fixture(scope="module")
def one_row():
    """A real result row (copp-ra on arch, N = 50) and its profile, as the sweep writes them."""
    task = {"solver": "copp-ra", "fixture": "arch", "kappa": 1.0, "grid": 50, "nv": None,
            "tol": None}
    row, s, sd, _ = row_task(task, 1)
    return _finish(row, task, {}, False), s, sd


def _results_dir(path: Path, one_row, meta: dict | None = None) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    row = {k: ("" if v is None else v) for k, v in one_row[0].items()}
    write_table(path / "results.csv", RESULTS, [row])
    if meta is not None:
        (path / "meta.json").write_text(json.dumps(meta))
    return path


# --- 1. a resume under another configuration ----------------------------------------------------
def test_a_resume_with_another_configuration_is_refused_naming_the_keys(tmp_path, one_row):
    a = load_config(_config(tmp_path, "a.toml", 200, "[50]"))
    b = load_config(_config(tmp_path, "b.toml", 400, "[50, 60]"))
    out = _results_dir(tmp_path / "run", one_row, {"config_meaning": a.meaning()})
    with pytest.raises(ResultsError, match="differs in reference_grid, solvers"):
        run_sweep(b, out, resume=True, quiet=True, cache_dir=tmp_path / "cache")
    assert json.loads((out / "meta.json").read_text()) == {"config_meaning": a.meaning()}
    # how a run is run is not what its rows mean: the hash ignores repeat, jobs and timeout
    c = load_config(_config(tmp_path, "a.toml", 200, "[50]"), {"repeat": 5, "jobs": 2,
                                                                "timeout_s": 9.0})
    assert c.meaning_hash() == a.meaning_hash() != b.meaning_hash()
    (out / "meta.json").write_text(json.dumps({"config_meaning": ["tampered"]}))
    with pytest.raises(ResultsError, match="cannot be checked"):
        run_sweep(a, out, resume=True, quiet=True, cache_dir=tmp_path / "cache")
    (out / "meta.json").unlink()  # rows without the configuration they were run with
    with pytest.raises(ResultsError, match="no readable meta.json"):
        run_sweep(a, out, resume=True, quiet=True, cache_dir=tmp_path / "cache")


def test_a_study_table_without_its_study_json_or_beyond_its_paths_isrefused(tmp_path):
    out = tmp_path / "study"
    out.mkdir()
    (out / "criterion.csv").write_text("path,kappa\n0,1\n")
    with pytest.raises(ResultsError, match="study.json is missing"):
        run_study(1, 5, grids=[(20, 20)], kappas=[1.0], out_dir=out, ref_grid=100, progress=False)
    assert not (out / "study.json").exists()
    # with its study.json: a resume with fewer paths than the table holds
    study = {"paths": 2, "seed": 0, "grids": [[20, 20]], "kappas": [1.0], "reference_grid": 100,
             "robot": "delta", "segment_time": "path", "vmax": None, "level_range": "vmax",
             "format": 2}
    (out / "study.json").write_text(json.dumps(study))
    from bench.criterion.study import CRITERION
    row = {c: "1" for c in CRITERION.columns} | {"path": 4, "kappa": 1.0, "grid": 20, "nv": 20}
    row |= {c: "{}" for c in ("shares", "joint_costs", "joint_costs_claimed")}
    row["abs_diff_sums_deg"] = "[]"
    write_table(out / "criterion.csv", CRITERION, [row])
    with pytest.raises(ResultsError, match="beyond --paths 2"):
        _resume(out, study)


# --- 2. a blank key ------------------------------------------------------------------------------
def test_a_blank_key_is_rebuilt_from_its_fields_and_its_twin_dropped(tmp_path, one_row, capsys):
    row = {k: ("" if v is None else v) for k, v in one_row[0].items()}
    f = tmp_path / "results.csv"
    write_table(f, RESULTS, [row | {"key": ""}, row])
    rows = read_rows(f)
    assert [r["key"] for r in rows] == [task_key(row)]
    err = capsys.readouterr().err
    assert "line 2: the key is blank; rebuilt" in err and "line 3: repeats the row of line 2" in err
    write_table(f, RESULTS, [row | {"key": ""}])
    assert [r["key"] for r in repair_table(f, RESULTS)] == [task_key(row)]
    with open(f, newline="") as fh:  # rewritten: the next resume finds the row done
        assert [r["key"] for r in csv.DictReader(fh)] == [task_key(row)]


# --- 3. output paths ------------------------------------------------------------------------------
@pytest.mark.parametrize("where, needle", [
    ("file", "exists and is not a directory"), ("under_file", "is not a directory"),
    ("/dev/null", "is not a directory"), ("/proc/trajbench-x", "cannot write in /proc"),
    ("meta_dir", "meta.json is not a regular file"), ("lock_dir", ".lock is not a regular file"),
    ("profiles_file", "profiles is not a directory")])
def test_an_unwritable_out_is_refused_before_any_work(tmp_path, capsys, monkeypatch, where,
                                                       needle):
    cfg = _config(tmp_path)
    (tmp_path / "f").write_text("x")
    outs = {"file": tmp_path / "f", "under_file": tmp_path / "f" / "run"}
    out = outs.get(where, Path(where) if where.startswith("/") else tmp_path / "run")
    if where.endswith("_dir"):
        (out / where.replace("_dir", "").replace("meta", "meta.json").replace("lock", ".lock")
         ).mkdir(parents=True)
    if where == "profiles_file":
        out.mkdir()
        (out / "profiles").write_text("")
    started = _no_work(monkeypatch, "bench.sweep.runner", "get_reference")
    refused(capsys, ["run", "--config", str(cfg), "--out", str(out), "--quiet"], needle)
    assert not started  # refused before the references (minutes on this grid)
    assert not (tmp_path / "run" / "results.csv").exists()


def test_an_immutable_folder_a_cache_file_and_bad_write_targets_arerefused(tmp_path, capsys,
                                                                          monkeypatch):
    cfg = _config(tmp_path)
    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(["chattr", "+i", str(ro)], capture_output=True).returncode == 0:
        try:  # read-only even for root
            refused(capsys, ["run", "--config", str(cfg), "--out", str(ro / "x"), "--quiet"],
                     "cannot write in", str(ro))
        finally:
            subprocess.run(["chattr", "-i", str(ro)], check=True)
    (tmp_path / "cache").write_text("")
    with pytest.raises(ResultsError, match="reference cache .*cache: exists and is not a dir"):
        run_sweep(load_config(cfg), tmp_path / "o", quiet=True, cache_dir=tmp_path / "cache")
    assert not (tmp_path / "o").exists()
    started = _no_work(monkeypatch, "bench.sweep.runner", "run_sweep")
    refused(capsys, ["baseline", "--write", "/proc/nope/x.csv"], "--write", "/proc")
    refused(capsys, ["baseline", "--write", str(tmp_path)], "--write", "is a directory")
    assert not started  # before the baseline sweep (minutes), not after it
    refused(capsys, ["criterion", "--paths", "1", "--save-corpus", str(tmp_path / "cache"),
                      "--out", str(tmp_path / "s")], "--save-corpus", "not a directory")
    assert not (tmp_path / "s").exists()


def test_a_file_size_limit_mid_report_is_one_line_not_a_kill(tmp_path, one_row):
    src = _results_dir(tmp_path / "run", one_row)

    def limit():  # 20 kB: the table fits, a plot does not
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    # the limit is for the report's own files: no bytecode written under it (-B), and matplotlib's
    # font cache made beforehand -- either, written first under 20 kB, would be killed by the
    # limit (SIGXFSZ) before trajbench could take the signal, whatever ran before this test
    subprocess.run([sys.executable, "-c", "import matplotlib.pyplot"], check=True, timeout=120)
    res = subprocess.run([sys.executable, "-B", *PY[1:], "report", str(src), "--out", str(tmp_path / "rep")],
                         cwd=ROOT, capture_output=True, text=True, timeout=120, preexec_fn=limit)
    _one_line(res, "File too large", str(tmp_path / "rep"))


# --- 4. report input ------------------------------------------------------------------------------
def test_report_takes_damaged_side_files_and_writes_only_where_told(tmp_path, one_row, capsys):
    row, s, sd = one_row
    src = _results_dir(tmp_path / "a" / "b" / "run", one_row)
    retired = {k: ("" if v is None else v) for k, v in row.items()} | {"solver": "retired"}
    retired["key"] = task_key(retired)
    write_table(src / "results.csv", RESULTS, [row | {"nv": "", "tol": ""}, retired])
    (src / "references.json").write_text(json.dumps([{"kappa": 1.0, "cost": 1.0}, 7]))
    prof = src / "profiles"
    prof.mkdir()
    np.savez(prof / (row["key"].replace("|", "_") + ".npz"), s=s, sd=sd)
    f = prof / (row["key"].replace("|", "_") + ".npz")
    f.write_bytes(f.read_bytes()[:300])  # cut off by a kill
    capsys.readouterr()
    assert main(["report", str(src)]) == 0
    err = capsys.readouterr().err
    assert "entry 1: unusable (no fixture)" in err and "entry 2" in err
    assert "unreadable profile (BadZipFile" in err
    assert (src / "report" / "report.md").exists()  # DIR/report, never DIR/../../reports
    assert not (tmp_path / "reports").exists()
    refused(capsys, ["report", str(src), "--out", "/proc/trajbench-x"], "--out", "/proc")


# --- 5. dask addresses --------------------------------------------------------------------------
def _listener(answer: bytes | None):
    """A loopback server that accepts and stays silent (answer None) or sends `answer` at once."""
    srv = socket.create_server(("127.0.0.1", 0))
    srv.settimeout(60)
    held = []

    def serve():
        try:
            while True:
                c, _ = srv.accept()
                held.append(c)
                if answer is not None:
                    c.sendall(answer)
        except OSError:
            pass

    threading.Thread(target=serve, daemon=True).start()
    return srv, f"tcp://127.0.0.1:{srv.getsockname()[1]}"


def test_a_silent_listener_and_an_http_answer_are_one_line_within_the_connect_timeout(tmp_path):
    cfg = _config(tmp_path)
    srv, addr = _listener(None)
    try:
        # that it gives up after its connect timeout is the message's statement; the cap (HANG_S)
        # only guards against waiting on and on
        res = subprocess.run(PY + ["run", "--config", str(cfg), "--out", str(tmp_path / "o"),
                                   "--executor", "dask", "--scheduler", addr, "--quiet"],
                             cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
        _one_line(res, addr, "no answer within 10 s")
        assert not (tmp_path / "o").exists()
        res = subprocess.run(PY + ["criterion", "--paths", "1", "--out", str(tmp_path / "k"),
                                   "--executor", "dask", "--scheduler", addr, "--no-sensitivity"],
                             cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
        _one_line(res, addr, "no answer within 10 s")
        assert not (tmp_path / "k").exists()
    finally:
        srv.close()
    srv, addr = _listener(b"\x10" + bytes(7))  # a plausible length, then nothing
    try:
        with pytest.raises(ExecutorError, match="no answer within 10 s"):
            with dask_client(addr, 1):
                pass
    finally:
        srv.close()
    srv, addr = _listener(b"HTTP/1.1 407 Proxy Authentication Required\r\n\r\n")
    try:
        with pytest.raises(ExecutorError, match="not a dask scheduler"):
            with dask_client(addr, 1):
                pass
    finally:
        srv.close()
    for addr in ("tls://127.0.0.1:1", "ucx://127.0.0.1:1"):
        with pytest.raises(ExecutorError, match="protocol is not supported"):
            with dask_client(addr, 1):
                pass


# --- 6. numbers and values -----------------------------------------------------------------------
@pytest.mark.parametrize("value", ["3e6", "1e7", "1e308", "86401"])
def test_a_timeout_beyond_a_day_is_refused_before_any_file(tmp_path, capsys, value):
    cfg = _config(tmp_path)
    refused(capsys, ["run", "--config", str(cfg), "--out", str(tmp_path / "o"), "--timeout",
                      value, "--quiet"], "--timeout", "86400")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, needle", [
    (["--jobs", "100000"], "--jobs must be a whole number in 1..256"),
    (["--repeat", "1000000000"], "--repeat must be a whole number in 1..1000"),
    (["--suite", "copp-spline", "--instances", "1000000000"], "--instances must be a whole"),
    (["--suite", "copp-spline", "--seed", "18446744073709551616"], "--seed must be a whole"),
])
def test_counts_beyond_their_maximum_are_refused_before_any_file(tmp_path, capsys, argv, needle):
    cfg = [] if "--suite" in argv else ["--config", str(_config(tmp_path))]
    refused(capsys, ["run", *cfg, "--out", str(tmp_path / "o"), "--quiet", *argv], needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, needle", [
    (["--solver", "singh", "--param", "ref_joint=9"], "ref_joint must be 1..3"),
    (["--solver", "singh", "--param", "ref_joint=2.7"], "ref_joint must be a whole number"),
    (["--solver", "singh-modified", "--param", "ref_joint=-1"], "ref_joint must be a whole"),
    (["--solver", "singh", "--param", "check=bogus"], "check must be one of interior, nodes"),
    (["--solver", "shin", "--param", "check=node"], "check must be one of"),
    (["--solver", "singh", "--param", "segment_time=eq16"], "segment_time must be one of"),
    (["--solver", "singh", "--param", "level_top=1,2"], "level_top needs 3"),
    (["--solver", "singh", "--param", "level_top=1,-2,3"], "level_top must be positive"),
    (["--solver", "singh", "--param", "turn_floor=1"], "turn_floor must be a number in [0, 1)"),
    (["--solver", "idp", "--param", "shrink=abc"], "--param shrink=abc: idp: shrink must be"),
    (["--solver", "idp", "--param", "passes=2.5"], "passes must be a whole number"),
    (["--solver", "idp", "--param", "tol=nan"], "tol must be a number"),
    (["--solver", "toppra", "--param", "discretization=exact"], "discretization must be one"),
])
def test_a_bad_solver_parameter_is_an_input_error_not_a_failed_row(capsys, argv, needle):
    refused(capsys, ["solve", "--fixture", "arch", "--grid", "20", "--nv", "10", *argv]
             if REGISTRY[argv[1]].family == "dp" else ["solve", "--fixture", "arch", "--grid",
                                                        "20", *argv], needle)


def test_the_parameter_rules_name_the_solvers_own_choices_and_take_a_one_grid_schedule(capsys):
    from solvers.base import PARAM_RULES
    from solvers.dp.interior import CHECKS
    from solvers.dp.singh import SEGMENT_TIMES

    for good in CHECKS:
        assert PARAM_RULES["check"](good) == good
    for good in SEGMENT_TIMES:
        assert PARAM_RULES["segment_time"](good) == good
    assert PARAM_RULES["grid_schedule"](1) == (1,) == PARAM_RULES["grid_schedule"]("1")
    capsys.readouterr()
    assert main(["solve", "--fixture", "arch", "--solver", "idp", "--grid", "20", "--nv", "6",
                 "--param", "grid_schedule=1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] in ("optimal", "inaccurate", "infeasible")


# --- 7. and 8. the criterion's options -----------------------------------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["--kappa", "1,1.0"], "--kappa: 1 is listed twice"),
    (["--kappa", "0.5,1,0.50"], "--kappa: 0.5 is listed twice"),
    (["--grid", "20,20", "--nv", "20,20"], "--grid/--nv: the pair 20 x 20 is listed twice"),
    (["--seed", "-1"], "--seed must be at least 0"),
    (["--seed", str(2**64)], "--seed must be at most"),
    (["--paths", "1000000000"], "--paths must be at most 100000"),
    (["--jobs", "5000"], "--jobs must be at most 256"),
    (["--ref-grid", "0"], "--ref-grid must be at least 2"),
    (["--ref-grid", "1"], "--ref-grid"),
    (["--grid", "14000", "--nv", "14000"], "--grid 14000 --nv 14000: singh-all"),
    (["--grid", "20", "--nv", "20", "--ref-grid", "2000000000"], "--ref-grid 2000000000: copp-ra"),
])
def test_criterion_options_are_refused_before_any_file(tmp_path, capsys, monkeypatch, argv,
                                                        needle):
    started = _no_work(monkeypatch, "bench.criterion.study", "run_study")
    paths = [] if "--paths" in argv else ["--paths", "1"]
    refused(capsys, ["criterion", *paths, "--out", str(tmp_path / "k"), *argv], needle)
    assert not started and not (tmp_path / "k").exists()


# --- 9. a closed pipe ---------------------------------------------------------------------------
def test_a_closed_pipe_ends_list_quietly():
    p = subprocess.Popen(PY + ["list"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the first line, as `| head -0` would be
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 141 and err == "", err


# --- 10. two runs in one second ----------------------------------------------------------------
def test_runs_started_in_the_same_second_get_distinct_folders(tmp_path, monkeypatch):
    class Frozen(dt.datetime):
        @classmethod
        def now(cls, tz=None):
            return dt.datetime(2026, 1, 2, 3, 4, 5)

    monkeypatch.setattr(cli_runs.dt, "datetime", Frozen)
    got = []
    threads = [threading.Thread(target=lambda: got.append(cli_runs.new_run_dir(tmp_path)))
               for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(got)) == 8 and all(d.is_dir() for d in got)
    assert tmp_path / "20260102-030405" in got and tmp_path / "20260102-030405-8" in got


# --- 11. values with a leading minus ----------------------------------------------------------
def test_negative_limit_values_are_taken_as_values(capsys):
    def cost(*extra):
        capsys.readouterr()
        assert main(["solve", "--fixture", "arch", "--solver", "copp-ra", "--grid", "40",
                     "--tau-max", "30", "--json", *extra]) == 0
        return json.loads(capsys.readouterr().out)["cost"]

    same = cost("--tau-min", "-30,-30,-30")  # what the default -tau_max is
    assert same == pytest.approx(cost(), rel=1e-9)
    assert cost("--tau-min", "-3e0") > same * (1 + 1e-3)  # the value arrives and binds
    assert cost("--vmin", "-1e-3") == pytest.approx(cost("--vmin=-1e-3"), rel=1e-12)
