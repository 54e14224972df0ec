"""results.parquet beside results.csv (same rows, typed columns, a schema version), both read by
compare/report/resume; and `compare --time-factor`."""

import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from bench.store.compare import compare
from bench.store.schema import (
    COLUMNS,
    FLOAT_COLUMNS,
    PARQUET_META_KEY,
    read_parquet_rows,
    read_results,
    read_rows,
    restore_csv,
    write_parquet,
)
from bench.store.table import ResultsError
from bench.store.timing import time_regressions

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "results" / "baseline.csv"  # real rows of every solver, committed


@pytest.fixture
def run_dir(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    shutil.copy(BASELINE, d / "results.csv")
    (d / "meta.json").write_text(json.dumps({"machine": {"cpu": "Test CPU 1"}}))
    return d


def test_parquet_round_trips_the_csv_rows_with_typed_columns(run_dir):
    rows = read_rows(run_dir / "results.csv")
    f = write_parquet(rows, run_dir / "results.parquet")
    assert read_parquet_rows(f) == rows  # the same rows, field for field, in the CSV's text form
    t = pq.read_table(f)
    assert t.schema.metadata[PARQUET_META_KEY] == b"1"
    assert str(t.schema.field("cost").type) == "double" and str(t.schema.field("grid").type) == "int64"
    assert str(t.schema.field("feasible").type) == "bool"
    # an independent reader of each format agrees on every value
    a = pd.read_csv(run_dir / "results.csv", keep_default_na=False, dtype=str)
    b = pd.read_parquet(f)
    assert list(b.columns) == COLUMNS and len(a) == len(b) == len(rows) > 20
    for col in FLOAT_COLUMNS:
        for x, y in zip(a[col], b[col], strict=True):
            assert (x == "" and math.isnan(y)) or float(x) == y
    assert list(b.feasible) == [x == "True" for x in a.feasible]
    assert list(b.key) == list(a.key)


def test_compare_and_the_readers_take_either_format(run_dir, tmp_path):
    rows = read_rows(run_dir / "results.csv")
    only_pq = tmp_path / "pq"
    only_pq.mkdir()
    write_parquet(rows, only_pq / "results.parquet")
    assert read_results(only_pq) == rows
    worse = [dict(r) for r in rows]
    i = next(i for i, r in enumerate(rows) if r["gap"])
    ref = float(worse[i]["reference_cost"])  # a cost 50 % of the reference higher, and its gap
    worse[i]["cost"] = repr(float(worse[i]["cost"]) + 0.5 * ref)
    worse[i]["gap"] = repr((float(worse[i]["cost"]) - ref) / ref)
    write_parquet(worse, tmp_path / "worse.parquet")
    assert compare(run_dir, only_pq)[1] == []
    bad = compare(only_pq, tmp_path / "worse.parquet")[1]
    assert len(bad) == 1 and bad[0].startswith(rows[i]["key"]) and "gap" in bad[0]
    # resume of a directory whose CSV is gone: the CSV comes back from the parquet
    assert restore_csv(only_pq) and read_rows(only_pq / "results.csv") == rows
    assert not restore_csv(only_pq)  # the CSV, once there, is the source of truth


def test_a_parquet_of_another_schema_version_is_refused(run_dir, tmp_path):
    f = write_parquet(read_rows(run_dir / "results.csv"), tmp_path / "x.parquet")
    t = pq.read_table(f)
    pq.write_table(t.replace_schema_metadata({PARQUET_META_KEY: b"0"}), f)
    with pytest.raises(ResultsError, match="schema version '0'"):
        read_parquet_rows(f)


def _slower(src: Path, dst: Path, solver: str, factor: float, cpu: str) -> Path:
    dst.mkdir()
    rows = read_rows(src / "results.csv")
    for r in rows:
        if r["solver"] == solver and r["compute_s"]:
            r["compute_s"] = repr(float(r["compute_s"]) * factor)
    with open(dst / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    (dst / "meta.json").write_text(json.dumps({"machine": {"cpu": cpu}}))
    return dst


def test_time_factor_flags_the_solver_that_got_slower(run_dir, tmp_path):
    b = _slower(run_dir, tmp_path / "b", "toppra", 3.0, "Test CPU 1")
    table, slower = time_regressions(run_dir, b, 2.0)
    assert len(slower) == 1 and slower[0].startswith("toppra:") and "3.00x" in slower[0]
    ratios = {r["solver"]: r["ratio"] for r in table}
    assert ratios["toppra"] == pytest.approx(3.0, rel=1e-12)
    assert all(v == pytest.approx(1.0, rel=1e-12) for k, v in ratios.items() if k != "toppra")
    assert time_regressions(run_dir, b, 3.5)[1] == []  # 3x is within a factor 3.5
    write_parquet(read_rows(b / "results.csv"), b / "results.parquet")
    (b / "results.csv").unlink()
    assert time_regressions(run_dir, b, 2.0)[1] == slower  # the parquet gives the same verdict


def test_time_factor_refuses_times_from_another_cpu_in_one_line(run_dir, tmp_path):
    b = _slower(run_dir, tmp_path / "b", "toppra", 1.0, "Other CPU 2")
    with pytest.raises(ValueError, match="different CPU models"):
        time_regressions(run_dir, b, 2.0)
    res = subprocess.run([sys.executable, "-m", "bench", "compare", str(run_dir), str(b),
                          "--time-factor", "2"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "Other CPU 2" in res.stderr and "Traceback" not in res.stderr


def test_compare_command_exits_1_on_a_slower_solver(run_dir, tmp_path):
    b = _slower(run_dir, tmp_path / "b", "shin", 4.0, "Test CPU 1")
    cmd = [sys.executable, "-m", "bench", "compare", str(run_dir), str(b)]
    assert subprocess.run(cmd, capture_output=True, cwd=ROOT).returncode == 0  # gaps unchanged
    res = subprocess.run(cmd + ["--time-factor", "2"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 1 and "shin: median compute time" in res.stdout
