"""The small things a hostile pass found, each checked where a user meets it: compare refuses a
bad option before it prints anything; the messages docs/errors.md quotes are the ones the code
gives (read from the page, so an edit of either side fails here); a reference's disagreement
flag has digits and a direction; --smooth says how far it moved the rows and warns when its
tolerance is a sizeable share of the path; no config cites a file that does not exist."""

import csv
import json
import re
import shutil
import socket
import threading
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import bench.judge.optimum as optimum
from bench.cli import main
from bench.store.schema import read_rows
from bench.sweep import cluster
from bench.sweep.cluster import dask_client
from bench.sweep.executors import ExecutorError
from paths import get_fixture, load_path

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "results" / "baseline.csv"
ERRORS = (ROOT / "docs" / "errors.md").read_text()


def quoted(section: str) -> list[str]:
    """The messages a section of docs/errors.md quotes (its **`...`** phrases)."""
    text = re.split(rf"\n##+ {re.escape(section)}[^\n]*\n", ERRORS, maxsplit=1)[1]
    text = text.split("\n## ", 1)[0]
    return re.findall(r"\*\*`([^`]+)`\*\*", text.replace("\n  ", " "))


def matches(phrase: str, message: str) -> bool:
    """A quoted phrase in a message; "..." in the phrase stands for any text."""
    pattern = re.escape(phrase).replace(re.escape("..."), ".*")
    return re.search(pattern, message) is not None


# --- compare: every option before any output ----------------------------------------------------
@pytest.fixture
def two_runs(tmp_path):
    runs = []
    for name, cpu in (("a", "CPU 1"), ("b", "CPU 1"), ("other", "CPU 2")):
        d = tmp_path / name
        d.mkdir()
        shutil.copy(BASELINE, d / "results.csv")
        (d / "meta.json").write_text(json.dumps({"machine": {"cpu": cpu}}))
        runs.append(d)
    return runs


@pytest.mark.parametrize("extra, says", [
    (["--time-factor", "nan"], "--time-factor must be a finite number > 1, got nan"),
    (["--time-factor", "inf"], "--time-factor must be a finite number > 1, got inf"),
    (["--time-factor", "1"], "--time-factor must be a finite number > 1, got 1.0"),
    (["--tol-gap", "nan"], "--tol-gap must be a finite number >= 0, got nan"),
    (["--tol-gap", "-1"], "--tol-gap must be a finite number >= 0, got -1.0"),
    (["--time-factor", "2", "other"], "--time-factor: A ran on 'CPU 1', B on 'CPU 2'"),
])
def test_compare_refuses_a_bad_option_before_printing_anything(two_runs, capsys, extra, says):
    a, b, other = two_runs
    argv = ["compare", str(a), str(other if "other" in extra else b)]
    assert main(argv + [x for x in extra if x != "other"]) == 2
    out = capsys.readouterr()
    assert out.out == "", out.out[:200]
    err = out.err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert any(matches(q, err[0]) for q in quoted("Comparing runs")), err[0]


# --- the scheduler messages of docs/errors.md, from real listeners ------------------------------
class Listener:
    """A TCP listener on a free port that, on each connection, does `act(conn)`."""

    def __init__(self, act):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.act, self.conns = act, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            self.act(conn)

    def close(self):
        self.sock.close()
        for c in self.conns:
            c.close()


def _free_port() -> int:
    with socket.create_server(("127.0.0.1", 0)) as s:
        return s.getsockname()[1]


def _scheduler_message(scheduler: str) -> str:
    with pytest.raises(ExecutorError) as e, dask_client(scheduler, 1):
        pass
    msg = str(e.value)
    assert msg.startswith(f"--scheduler {scheduler}: ") and "\n" not in msg, msg
    return msg


def test_every_scheduler_message_of_the_docs_is_what_a_listener_gets(monkeypatch):
    """Each listener the docs name, made for real; the message it gets must match a phrase
    docs/errors.md quotes, and every phrase there must be met by one of them."""
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 0.5)  # the silent listener's wait
    http = Listener(lambda c: c.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n"))
    closing = Listener(lambda c: c.close())
    silent = Listener(lambda c: None)
    try:
        got = [_scheduler_message(a) for a in (
            f"tcp://127.0.0.1:{http.port}", f"127.0.0.1:{closing.port}",
            f"tcp://127.0.0.1:{silent.port}", f"tcp://127.0.0.1:{_free_port()}",
            "tls://127.0.0.1:8786", "127.0.0.1:99999", "tcp://127.0.0.1:notaport")]
    finally:
        for listener in (http, closing, silent):
            listener.close()
    # the docs state the wait the code has; the message gave the patched one
    phrases = [q.replace(f"{10} s", "0.5 s") for q in quoted("Dask scheduler addresses")]
    assert cluster.CONNECT_TIMEOUT_S == 0.5 and "no answer within 10 s" in quoted(
        "Dask scheduler addresses")
    monkeypatch.undo()
    assert cluster.CONNECT_TIMEOUT_S == 10
    for msg in got:
        assert any(matches(p, msg) for p in phrases), msg
    for p in phrases:
        assert any(matches(p, msg) for msg in got), p


def test_the_limit_and_table_refusals_are_the_ones_the_docs_quote(capsys, tmp_path):
    assert main(["solve", "--fixture", "arch", "--solver", "toppra", "--amin=-5"]) == 2
    err = capsys.readouterr().err
    assert "**`--jmin needs --jmax`**" in ERRORS and "`--amin needs --amax`" in ERRORS
    assert "trajbench: error: --amin needs --amax:" in err
    rows = read_rows(ROOT / "results" / "robustness_baseline.csv")
    key = "toppra|robust:tiny-path|1|100|"
    for r in rows:
        if r["key"] == key:
            r.update(outcome="correct", correct="True")
    f = tmp_path / "results.csv"
    with open(f, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    assert main(["compare", str(f), str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert any(matches(q, err) for q in quoted("Result tables")), err


# --- reference flags: digits and a direction -----------------------------------------------------
def _fake(costs: dict):
    """solve_and_judge answering `costs[solver]` (a list for the ladder) as optimal rows."""
    ladder = list(costs.get("ladder", []))

    def solve(problem, name, fixture, **kw):
        cost = ladder.pop(0) if name in ("socp-clarabel", "socp3-clarabel") else costs[name]
        row = {"cost": cost, "status": "optimal", "feasible": True, "message": ""}
        return row, SimpleNamespace(has_profile=True, claimed_cost=cost)
    return solve


def test_a_third_order_flag_shows_a_disagreement_of_minus_3_8e_6_with_its_sign(monkeypatch):
    """The reported case: flagged for a -3.8e-6 disagreement shown as "-0.000%"."""
    theirs = 1.0 / (1 - 3.8e-6)  # ours 3.8e-6 below copp's claim (a relaxation's)
    monkeypatch.setattr(optimum, "solve_and_judge",
                        _fake({"ladder": [1.01, 1.002, 1.0], "copp-topp3-socp": theirs}))
    ref = optimum.compute_reference(SimpleNamespace(j_hi=np.ones(3), kappa=1.0), "arch", 40, 40)
    assert ref["flagged"] and ref["disagreement"] == pytest.approx(-3.8e-6, rel=1e-9)
    flag = ref["flags"][0]
    assert "-3.80e-06" in flag and "socp3-clarabel below copp-topp3-socp" in flag, flag
    assert "0.000%" not in flag


@pytest.mark.parametrize("second, side", [(1.002, "below"), (0.997, "above")])
def test_a_second_order_flag_says_which_side_the_reference_lies_on(monkeypatch, second, side):
    monkeypatch.setattr(optimum, "solve_and_judge",
                        _fake({"ladder": [1.01, 1.002, 1.0], "toppra": second, "ra-certified": 1.0}))
    ref = optimum.compute_reference(SimpleNamespace(j_hi=None, kappa=1.0), "arch", 40, 80)
    flag = ref["flags"][0]
    d = (1.0 - second) / 1.0
    assert f"{d:+.2e}" in flag and f"the SOCP {side} toppra" in flag, flag


# --- --smooth: how far the rows moved, and a warning past 1 % of the path ------------------------
@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """The arch at 1000 rows written to 1 um (too coarse for its spacing without --smooth)."""
    f = tmp_path_factory.mktemp("smooth") / "um.csv"
    pts = get_fixture("arch")(np.linspace(0, 1, 1000))
    f.write_text("x,y,z\n" + "".join(",".join(f"{v:.6f}" for v in p) + "\n" for p in pts))
    return f


def test_smoothing_reports_the_rms_and_largest_move_of_the_rows(coarse):
    given = np.loadtxt(coarse, delimiter=",", skiprows=1)
    path = load_path(csv=str(coarse), smooth=1e-6)
    d = np.linalg.norm(path.points - given, axis=1)  # measured here, from the file itself
    m = path.smoothing
    assert m["rms"] == pytest.approx(np.sqrt(np.mean(d**2)), rel=1e-12)
    assert m["max"] == pytest.approx(d.max(), rel=1e-12) and m["line"] == 2 + int(np.argmax(d))
    assert m["rms"] <= 1e-6 * (1 + 1e-6)  # FITPACK's bound: sum of squares <= N tol^2
    assert m["length"] == pytest.approx(np.linalg.norm(np.diff(given, axis=0), axis=1).sum())
    assert m["warning"] is None


def test_a_tolerance_above_1_percent_of_the_path_length_warns(coarse, capsys):
    length = load_path(csv=str(coarse), smooth=1e-6).smoothing["length"]  # 0.29 m
    assert load_path(csv=str(coarse), smooth=0.009 * length).smoothing["warning"] is None
    big = load_path(csv=str(coarse), smooth=0.011 * length).smoothing
    assert big["warning"].startswith(f"--smooth {0.011 * length:g} exceeds 1% of the path's "
                                     f"length ({length:.3g} m)")
    main(["solve", "--path-csv", str(coarse), "--solver", "toppra", "--grid", "50", "--json",
          "--smooth", "10"])
    err = capsys.readouterr().err
    assert f"trajbench: warning: --smooth 10 exceeds 1% of the path's length ({length:.3g} m)" \
        in err, err
    assert any(matches(q, err) for q in quoted("Inputs and solver statuses")), err


def test_solve_smooth_tells_how_far_the_rows_moved_on_stderr_leaving_stdout_json(coarse, capsys):
    assert main(["solve", "--path-csv", str(coarse), "--solver", "toppra", "--grid", "50",
                 "--json", "--smooth", "1e-6"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["status"] == "optimal"
    line = next(x for x in out.err.splitlines() if "--smooth 1e-06" in x)
    assert re.search(r"the rows moved \S+ m \(root mean square\), \S+ m at most \(line \d+\), "
                     r"on a path 0.29\d m long", line), line
    assert "warning" not in out.err


# --- configs cite only files that exist ---------------------------------------------------------
def test_no_config_cites_a_file_that_is_not_in_the_repository():
    for f in sorted((ROOT / "bench" / "configs").glob("*.toml")):
        for name in re.findall(r"[\w/.-]+\.(?:md|py|toml)\b", f.read_text()):
            assert (ROOT / name).exists() or any(ROOT.glob(f"**/{name}")), f"{f.name}: {name}"
