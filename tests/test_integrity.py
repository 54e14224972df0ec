"""Results that cannot be silently corrupted (issue 9, items 1-7 and 10): the directory lock, header
and row validation on resume, checksummed reference cache entries, a strict compare, timeouts held
to the clock, children that die with the runner, Ctrl-C, and an unreachable dask scheduler."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.cli import main
from bench.criterion.study import CRITERION, run_study
from bench.judge.optimum import get_reference, reference_key
from bench.store import table as store
from bench.store.schema import COLUMNS, RESULTS, read_rows
from bench.store.table import ResultsError, exclusive
from bench.sweep.config import load_config
from bench.sweep.executors import Done, Started, local_map
from bench.sweep.runner import run_sweep
from paths import get_fixture
from solvers.problem import Problem

ROOT = Path(__file__).resolve().parent.parent
TINY = """
fixtures = ["arch"]
kappas = [1.0]
repeat = 1
[reference]
grid = 200
second_grid = 400
[solvers.copp-ra]
grids = [50, 60]
[solvers.toppra]
grids = [50]
"""
STUDY = dict(grids=[(20, 20)], kappas=[1.0], ref_grid=100)


@pytest.fixture(scope="module")
def tiny_cfg(tmp_path_factory):
    f = tmp_path_factory.mktemp("cfg") / "tiny.toml"
    f.write_text(TINY)
    return f


@pytest.fixture(scope="module")
def tiny_run(tiny_cfg, tmp_path_factory):
    return run_sweep(load_config(tiny_cfg), tmp_path_factory.mktemp("t") / "run", quiet=True,
                     save_profiles=False)


def _copy(run: Path, dst: Path) -> Path:
    dst.mkdir()
    for name in ("results.csv", "meta.json", "references.json"):
        (dst / name).write_bytes((run / name).read_bytes())
    return dst


def _resume(tiny_cfg, out: Path):
    return run_sweep(load_config(tiny_cfg), out, resume=True, quiet=True, save_profiles=False)


# --- 1. one writer per directory ----------------------------------------------------------------
def test_a_locked_directory_refuses_a_second_writer_naming_the_holder(tmp_path, tiny_cfg, capsys):
    out = tmp_path / "run"
    with exclusive(out):
        holder = f"in use by another trajbench process \\(PID {os.getpid()}\\)"
        with pytest.raises(ResultsError, match=holder):
            run_sweep(load_config(tiny_cfg), out, quiet=True)
        assert main(["run", "--config", str(tiny_cfg), "--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(out) in err and str(os.getpid()) in err
        with pytest.raises(ResultsError, match="in use"):
            run_study(2, 0, out_dir=out, progress=False, **STUDY)
        assert not (out / "results.csv").exists() and not (out / "criterion.csv").exists()
    with exclusive(out):  # released on exit
        pass


def test_two_concurrent_runs_write_each_row_once(tmp_path, tiny_cfg):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "bench", "run", "--config", str(tiny_cfg), "--out", str(out),
           "--quiet"]
    procs = [subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    codes = sorted(p.wait(timeout=300) for p in procs)
    errs = " ".join(p.stderr.read() for p in procs)
    assert codes == [0, 2], errs
    assert "in use by another trajbench process" in errs or "already holds results" in errs
    keys = [r["key"] for r in read_rows(out / "results.csv")]
    assert sorted(keys) == sorted(set(keys)) and len(keys) == 3


# --- 2, 3. a damaged table is repaired on resume, never trusted -----------------------------------
@pytest.mark.parametrize("damage", ["empty", "cut header", "no header"])
def test_resume_rewrites_a_missing_or_broken_header(tiny_run, tiny_cfg, tmp_path, damage, capsys):
    out = _copy(tiny_run, tmp_path / "r")
    f = out / "results.csv"
    lines = f.read_text().splitlines(keepends=True)
    f.write_text({"empty": "", "cut header": "key,solver,fi",
                  "no header": "".join(lines[1:])}[damage])
    _resume(tiny_cfg, out)
    assert f.read_text().splitlines()[0] == ",".join(COLUMNS)
    rows = store.read_table(f, RESULTS, strict=True)
    assert sorted(r["key"] for r in rows) == sorted(r["key"] for r in read_rows(tiny_run / "results.csv"))
    if damage == "no header":  # the surviving rows were kept, not recomputed
        assert "header is missing" in capsys.readouterr().err
        assert rows == read_rows(tiny_run / "results.csv")
    assert main(["report", str(out), "--out", str(tmp_path / "rep")]) == 0


def test_resume_drops_and_recomputes_invalid_rows_naming_their_lines(tiny_run, tiny_cfg, tmp_path,
                                                                    capsys):
    out = _copy(tiny_run, tmp_path / "r")
    f = out / "results.csv"
    lines = f.read_text().splitlines(keepends=True)
    key = lines[1].split(",")[0]
    bad_number = lines[2].replace(",optimal,", ",optimal,,not-a-number,", 1)
    f.write_text(lines[0] + key + "\n" + "@@ garbage @@\n" + bad_number + lines[3]
                 + b"copp-ra,\xff\xfe\n".decode("latin-1"), encoding="latin-1")
    capsys.readouterr()  # drop what the set-up printed
    # a report leaves the bad rows out instead of carrying them in, naming each on stderr
    assert {r["key"] for r in read_rows(f)} == {lines[3].split(",")[0]}
    named = capsys.readouterr().err
    for n in (2, 3, 4, 6):
        assert f"results.csv: line {n}:" in named and "left out" in named, named
    _resume(tiny_cfg, out)
    err = capsys.readouterr().err
    for n in (2, 3, 4, 6):
        assert f"results.csv: line {n}:" in err, err
    assert "status '' is not one of" in err or "fields where the header has" in err
    rows = store.read_table(f, RESULTS, strict=True)
    want = {r["key"]: r["status"] for r in read_rows(tiny_run / "results.csv")}
    assert {r["key"]: r["status"] for r in rows} == want


def test_a_repeated_key_is_dropped(tiny_run, tmp_path, capsys):
    f = tmp_path / "dup.csv"
    lines = (tiny_run / "results.csv").read_text().splitlines(keepends=True)
    f.write_text("".join(lines + lines[1:2]))
    assert len(read_rows(f)) == len(lines) - 1
    assert f"line {len(lines) + 1}: repeats the row of line 2" in capsys.readouterr().err


def test_study_resume_repairs_its_table_and_completes_partial_paths(tmp_path, capsys):
    out = tmp_path / "s"
    f = run_study(3, 5, out_dir=out, progress=False, grids=[(20, 20)], kappas=[1.0, 0.5],
                  ref_grid=100)
    full = store.read_table(f, CRITERION, strict=True)
    lines = f.read_text().splitlines(keepends=True)
    # one path keeps only one of its two rows; the header is cut
    f.write_text("path,kappa,gr")
    run_study(3, 5, out_dir=out, progress=False, grids=[(20, 20)], kappas=[1.0, 0.5], ref_grid=100)
    assert store.read_table(f, CRITERION, strict=True) and f.read_text().startswith("path,kappa,grid,")
    f.write_text("".join(lines[:-1]))
    run_study(3, 5, out_dir=out, progress=False, grids=[(20, 20)], kappas=[1.0, 0.5], ref_grid=100)
    assert "lack some of their rows" in capsys.readouterr().err
    again = store.read_table(f, CRITERION, strict=True)
    key = CRITERION.key

    def strip(rows):  # the timing columns differ from run to run
        return {key(r): {k: v for k, v in r.items() if not k.startswith("time_")} for r in rows}

    assert strip(again) == strip(full)
    with pytest.raises(ResultsError, match="another grids"):
        run_study(3, 5, out_dir=out, progress=False, grids=[(30, 30)], kappas=[1.0, 0.5],
                  ref_grid=100)


# --- 4. reference cache entries carry their key and a checksum -----------------------------------
def test_a_damaged_or_foreign_cache_entry_is_recomputed_never_used(tmp_path, capsys):
    problem = Problem.make(__import__("robots").get_robot("delta"), get_fixture("arch"))
    good = get_reference(problem, "arch", 100, 200, cache_dir=tmp_path)
    key = reference_key(problem, 100, 200)
    f = tmp_path / f"{key}.json"
    entry = json.loads(f.read_text())
    assert entry["key"] == key and len(entry["sha256"]) == 64
    assert get_reference(problem, "arch", 100, 200, cache_dir=tmp_path)["cached"] is True
    other = get_reference(problem, "arch", 120, 240, cache_dir=tmp_path)
    edited = {**entry, "reference": {**entry["reference"], "cost": entry["reference"]["cost"] * 1.35}}
    foreign = json.loads((tmp_path / f"{other['key']}.json").read_text())
    for content in (b"", f.read_bytes()[:50], b"{}", json.dumps(edited).encode(),
                    json.dumps(foreign).encode(), b"\xff\xfe{}"):
        f.write_bytes(content)
        ref = get_reference(problem, "arch", 100, 200, cache_dir=tmp_path)
        assert ref["cached"] is False and ref["cost"] == pytest.approx(good["cost"], rel=1e-9)
        err = capsys.readouterr().err
        assert f"{f}: unusable cached reference" in err, content
        # rewritten whole
        assert get_reference(problem, "arch", 100, 200, cache_dir=tmp_path)["cached"] is True


# --- 5. compare refuses what it cannot judge ----------------------------------------------------
def test_compare_refuses_an_empty_a_bad_tolerances_and_missing_columns(tiny_run, tmp_path, capsys):
    src = tiny_run / "results.csv"
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "header.csv").write_text(",".join(COLUMNS) + "\n")
    rows = read_rows(src)
    for col in ("status", "gap"):
        with open(tmp_path / f"no-{col}.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=[c for c in COLUMNS if c != col], extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
    refused = [[str(tmp_path / "empty.csv"), str(src)], [str(tmp_path / "header.csv"), str(src)],
               [str(src), str(src), "--tol-gap", "nan"], [str(src), str(src), "--tol-gap", "-1"],
               [str(src), str(tmp_path / "no-status.csv")], [str(src), str(tmp_path / "no-gap.csv")]]
    for argv in refused:
        capsys.readouterr()
        assert main(["compare", *argv]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("trajbench: error:"), err
    capsys.readouterr()
    assert main(["compare", str(src), str(tmp_path / "header.csv")]) == 1  # B lacks A's rows
    assert "missing from B" in capsys.readouterr().out
    assert main(["compare", str(src), str(src)]) == 0


# --- 6. timeouts: refused when meaningless, held to the clock ------------------------------------
@pytest.mark.parametrize("value", ["nan", "inf", "0", "-1"])
def test_a_meaningless_timeout_is_refused(tiny_cfg, tmp_path, capsys, value):
    assert main(["run", "--config", str(tiny_cfg), "--out", str(tmp_path / "o"),
                 "--timeout", value, "--quiet"]) == 2
    assert "--timeout" in capsys.readouterr().err and not (tmp_path / "o").exists()


def answer_after(task, repeat):  # the row of a test: its answer comes after task["delay"] s
    time.sleep(task["delay"])
    return {"status": "optimal", "message": ""}, None, None, None


def _one_row(delay: float, timeout: float) -> dict:
    events = [ev for ev in local_map(answer_after, [(0, ({"delay": delay}, 1))], timeout_s=timeout)
              if not isinstance(ev, Started)]
    return events[0].value[0] if isinstance(events[0], Done) else {"status": events[0].status}


def test_the_limit_holds_to_the_clock_not_to_a_polling_period():
    # an answer ready 0.3 s after its start is over a 0.1 s limit however busy the machine is
    # (load only makes it later); the parent reads the child's own clock, so the verdict does not
    # depend on when it got round to the pipe.  The second row only guards against a hang.
    assert _one_row(0.3, 0.1)["status"] == "timeout"
    assert _one_row(0.0, 600.0)["status"] == "optimal"


# --- 7. children die with the runner; Ctrl-C stops cleanly ----------------------------------------
# a fast row beside one that outlasts any test (two workers: the runner starts the costlier row
# first): its length is the repeats' (a thousand solves of about a second each), not a guess
# about how fast the DP is (a single 1000 x 1000 solve took minutes once and takes a second now,
# and the row then ended before the signal came)
SLOW = """
fixtures = ["arch"]
kappas = [1.0]
repeat = 1000
jobs = 2
timeout_s = 36000
[reference]
grid = 200
second_grid = 400
[solvers.copp-ra]
grids = [50]
[solvers.shin]
grids = [[1000, 1000]]
"""


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start_slow_run(tmp_path):
    cfg = tmp_path / "slow.toml"
    cfg.write_text(SLOW)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", "--config", str(cfg), "--out",
                             str(out), "--quiet"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # the fast row is written and the slow one is running
        kids = _descendants(proc.pid)
        if len(read_rows(out / "results.csv")) == 1 and len(kids) >= 2:
            time.sleep(0.5)
            return proc, out, _descendants(proc.pid)
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the slow row never started")


HANG_S = 240  # a guard against a hang, not a timing: a loaded machine may take long to reap


def _all_gone(pids, within=HANG_S) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl(PR_SET_PDEATHSIG)")
def test_kill_9_of_the_runner_takes_its_children_down(tmp_path):
    proc, out, kids = _start_slow_run(tmp_path)
    proc.kill()
    proc.wait()
    assert _all_gone(kids), [p for p in kids if _alive(p)]


def test_ctrl_c_stops_with_one_line_exit_130_and_a_valid_table(tmp_path):
    proc, out, kids = _start_slow_run(tmp_path)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=HANG_S) == 130
    err = proc.stderr.read().strip()
    assert err.splitlines() == ["trajbench: interrupted; the rows finished so far are kept"], err
    assert len(store.read_table(out / "results.csv", RESULTS, strict=True)) == 1
    assert _all_gone(kids)


# --- 10. an unreachable dask scheduler ----------------------------------------------------------
def test_an_unreachable_scheduler_fails_fast_with_one_line_and_no_file(tiny_cfg, tmp_path):
    out = tmp_path / "d"
    # how fast it gives up is the connect timeout's business (the message states it), not this
    # test's: the cap only guards against a hang (dask's own default would wait on and on)
    res = subprocess.run([sys.executable, "-m", "bench", "run", "--config", str(tiny_cfg), "--out",
                          str(out), "--executor", "dask", "--scheduler", "tcp://127.0.0.1:1",
                          "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "tcp://127.0.0.1:1" in lines[0], res.stderr
    assert "--scheduler tcp://127.0.0.1:1: cannot connect" in lines[0], lines[0]
    assert not out.exists()
