"""The results table: its columns, its row key, and what makes a row valid.  Every writer and
reader of results.csv and results.parquet (the sweep, report, compare, baseline, --resume) takes
the layout and the row checks from here, and reads both formats through one row check
(bench.store.table.RowCheck): a row's derived columns -- its key, its gap, a robustness row's
expected outcome, outcome and correct -- are recomputed from its own fields, and a row that
disagrees is refused, naming the row and the column."""

from __future__ import annotations

import json
import math
from pathlib import Path

from bench.judge.outcome import expected_text, outcome
from bench.store.table import (
    ResultsError,
    RowCheck,
    Table,
    check_kappa,
    check_status,
    need,
    read_table,
    write_table,
)
from bench.sweep.robustness import CASES, PREFIX

COLUMNS = ["key", "solver", "fixture", "grid", "nv", "kappa", "status", "message", "claimed_cost",
           "cost", "reference_cost", "gap", "travel_time", "feasible", "max_torque_ratio",
           "max_velocity_ratio", "max_accel_ratio", "max_jerk_ratio", "repair_scale", "compute_s", "setup_s",
           "repeats", "parallel", "ref_joint", "criterion_joint", "best_joint", "abs_diff_sums_deg",
           "joint_costs_verified", "suite", "instance", "seed", "tol", "case", "expected", "outcome",
           "correct"]
JSON_COLUMNS = {"abs_diff_sums_deg", "joint_costs_verified"}
FLOAT_COLUMNS = ["claimed_cost", "cost", "reference_cost", "gap", "travel_time", "max_torque_ratio",
                 "max_velocity_ratio", "max_accel_ratio", "max_jerk_ratio", "repair_scale", "compute_s",
                 "setup_s", "tol"]
INT_COLUMNS = ["repeats", "ref_joint", "criterion_joint", "best_joint", "instance", "seed"]
BOOL_COLUMNS = ["feasible", "parallel", "correct"]


def task_key(t: dict) -> str:
    """solver|fixture|kappa|grid|nv, and |tol=... for a row run at a listed stopping tolerance."""
    nv = "" if t.get("nv") in (None, "") else int(float(t["nv"]))
    key = f"{t['solver']}|{t['fixture']}|{float(t['kappa']):g}|{int(float(t['grid']))}|{nv}"
    return key if t.get("tol") in (None, "") else f"{key}|tol={float(t['tol']):g}"


def _check_row(row: dict) -> str | None:
    why = check_status(row) or check_kappa(row)
    if why is None and not (row["solver"] and row["fixture"]):
        why = "solver or fixture is empty"
    need(row, "grid", int)
    need(row, "nv", int, optional=True)
    for cols, kind in ((FLOAT_COLUMNS, float), (INT_COLUMNS, int), (BOOL_COLUMNS, bool),
                       (JSON_COLUMNS, json)):
        for col in cols:
            need(row, col, kind, optional=True)
    return why


# a stored gap may differ from the one its cost and reference give by this much (relative to
# 1 + |gap|): the writer computes it with the same formula from the same doubles (exact; the CSV
# round-trips a double), so only an edit moves it further
GAP_AGREES = 1e-12


def _number(row: dict, col: str) -> float | None:
    v = need(row, col, float, optional=True)
    return None if v is None or math.isnan(v) else v


def _contradiction(row: dict, present: set) -> str | None:
    """Why a row contradicts physics or itself: a cost, reference or gap no referee gives, a gap
    other than its cost and reference give, a robustness verdict other than its status, cost and
    expected give -- or None.  A derived column the file lacks (not in `present`) is filled in."""
    cost, ref, gap = _number(row, "cost"), _number(row, "reference_cost"), _number(row, "gap")
    for col, v in (("cost", cost), ("reference_cost", ref)):
        if v is not None and not (math.isfinite(v) and v > 0):
            return f"column {col} = {row[col]} is not a positive finite number"
    if gap is not None and not (math.isfinite(gap) and gap > -1):
        return f"column gap = {row['gap']} is not a finite number > -1 (a cost of zero or below)"
    want = (cost - ref) / ref if cost is not None and ref is not None else None
    if "gap" not in present:
        row["gap"], gap = ("" if want is None else repr(want)), want
    if (want is None) != (gap is None) or (
            want is not None and abs(gap - want) > GAP_AGREES * (1 + abs(want))):
        return (f"column gap = {row['gap'] or 'empty'} disagrees with cost and reference_cost, "
                f"which give {'none' if want is None else repr(want)}")
    return _verdict_contradiction(row, present, cost, ref)


def _same(a: float | None, b: float | None) -> bool:
    return a is None and b is None or (a is not None and b is not None
                                       and abs(a - b) <= GAP_AGREES * abs(b))


def _verdict_contradiction(row: dict, present: set, cost: float | None, ref: float | None
                           ) -> str | None:
    """A robustness row: its case's expected outcome, and the mark and `correct` that its status,
    feasibility, repair and cost give against it (bench.judge.outcome), recomputed."""
    name = row["case"]
    if not name:
        given = [c for c in ("expected", "outcome", "correct") if row[c]]
        return f"column {given[0]} = {row[given[0]]!r} on a row of no case" if given else None
    case = CASES.get(name)
    if case is None:
        return f"column case = {name!r} is no case of the robustness suite ({', '.join(CASES)})"
    if row["fixture"] != PREFIX + name:
        return f"column fixture = {row['fixture']!r} is not case {name}'s {PREFIX + name!r}"
    if case.expect != "reference" and not _same(ref, case.time):  # a closed form, or none
        return (f"column reference_cost = {row['reference_cost'] or 'empty'} is not case {name}'s "
                f"{'closed form ' + repr(case.time) if case.time is not None else 'none'}")
    checks = [("expected", expected_text(case.expect, ref, case.tol))]
    typed = {"status": row["status"], "feasible": row["feasible"] == "True", "cost": cost,
             "repair_scale": _number(row, "repair_scale")}
    mark, correct = outcome(typed, case.expect, ref, case.tol)
    # a crash is a `failed` row the executor wrote; the row does not say which of the two it was
    marks = (mark, "crashed") if row["status"] == "failed" else (mark,)
    checks += [("outcome", marks), ("correct", str(correct))]
    for col, want in checks:
        if col not in present:
            row[col] = want[0] if isinstance(want, tuple) else want
        if row[col] not in (want if isinstance(want, tuple) else (want,)):
            return (f"column {col} = {row[col] or 'empty'!r} disagrees with the row's status, cost "
                    f"and case, which give {want[0] if isinstance(want, tuple) else want!r}")
    return None


RESULTS = Table(COLUMNS, task_key, _check_row, _contradiction)


def read_rows(csv_file: Path) -> list[dict]:
    """The valid rows of a results table; a bad row is named on stderr and left out."""
    return read_table(csv_file, RESULTS)


def profile_file(results_dir: Path, key: str) -> Path:
    """Where a row's (s, s') profile is kept, for the plots."""
    return Path(results_dir) / "profiles" / (key.replace("|", "_") + ".npz")


# --- results.parquet: the same rows, typed ------------------------------------------------------
# results.csv stays the source of truth: it is appended and fsynced row by row, and --resume repairs
# and continues it.  results.parquet is derived from it (at the end of a run, by `report`), so
# readers get typed columns; a reader given only the parquet gets the same rows.
PARQUET_SCHEMA_VERSION = "1"
PARQUET_META_KEY = b"trajbench.schema_version"


def _arrow_type(col: str):
    import pyarrow as pa

    if col in FLOAT_COLUMNS or col == "kappa":
        return pa.float64()
    if col in INT_COLUMNS or col in ("grid", "nv"):
        return pa.int64()
    if col in BOOL_COLUMNS:
        return pa.bool_()
    return pa.string()  # names, status, message, key, and the JSON columns as their text


def _typed(text: str, col: str):
    if text == "":
        return None
    if col in BOOL_COLUMNS:
        return text == "True"
    if col in INT_COLUMNS or col in ("grid", "nv"):
        return int(float(text))
    if col in FLOAT_COLUMNS or col == "kappa":
        return float(text)
    return text


def _text(value) -> str:
    """A typed value back in the form the CSV writer gives it (str of the Python value)."""
    return "" if value is None else str(value)


def write_parquet(rows: list[dict], file: Path) -> Path:
    """Write valid result rows (CSV text, as read_rows gives them) to `file`, typed, with the
    schema version in the file's metadata; atomically, like the CSV."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = pa.schema([pa.field(c, _arrow_type(c)) for c in COLUMNS],
                       metadata={PARQUET_META_KEY: PARQUET_SCHEMA_VERSION.encode()})
    table = pa.table({c: [_typed(r.get(c, ""), c) for r in rows] for c in COLUMNS}, schema=schema)
    file = Path(file)
    tmp = file.with_name(file.name + ".tmp")
    pq.write_table(table, tmp)
    tmp.replace(file)
    return file


def read_parquet_rows(file: Path) -> list[dict]:
    """The rows of a results.parquet in the CSV's text form, checked like the CSV's: a file of
    another schema version, or a row that fails the checks, is a ResultsError naming the file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(file)
    except (OSError, pa.ArrowException) as e:
        raise ResultsError(f"{file}: not a readable parquet file ({e})") from None
    version = (table.schema.metadata or {}).get(PARQUET_META_KEY, b"").decode()
    if version != PARQUET_SCHEMA_VERSION:
        raise ResultsError(f"{file}: results schema version {version or 'missing'!r}, this "
                           f"trajbench reads {PARQUET_SCHEMA_VERSION!r}")
    lacking = [c for c in COLUMNS if c not in table.column_names]
    if lacking:
        raise ResultsError(f"{file}: no column {lacking[0]!r}; not a results table")
    def refuse(message):  # the parquet is written whole from checked rows: nothing to read around
        raise ResultsError(message)

    check, rows = RowCheck(file, RESULTS, refuse, "refused"), []
    for i, rec in enumerate(table.select(COLUMNS).to_pylist()):
        row, _ = check.row({c: _text(rec[c]) for c in COLUMNS}, f"row {i + 1}")  # all columns
        rows.append(row)
    return rows


def results_file(path: Path) -> Path:
    """A results table given as a file (.csv or .parquet) or as a run directory: its results.csv,
    else its results.parquet."""
    path = Path(path)
    if not path.is_dir():
        return path
    csv_file = path / "results.csv"
    return csv_file if csv_file.exists() or not (path / "results.parquet").exists() \
        else path / "results.parquet"


def read_results(path: Path) -> list[dict]:
    """The valid rows of a results table in either format (see results_file)."""
    f = results_file(path)
    return read_parquet_rows(f) if f.suffix == ".parquet" else read_rows(f)


def restore_csv(out_dir: Path) -> bool:
    """For --resume of a directory that holds results.parquet but no results.csv (the CSV lost or
    left out of a copy): write the CSV from the parquet, so the run goes on from its rows.
    Returns whether it did."""
    out_dir = Path(out_dir)
    if (out_dir / "results.csv").exists() or not (out_dir / "results.parquet").exists():
        return False
    write_table(out_dir / "results.csv", RESULTS, read_parquet_rows(out_dir / "results.parquet"))
    return True
