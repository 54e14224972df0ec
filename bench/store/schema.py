"""The results table: its columns, its row key, and what makes a row valid.  Every writer and
reader of results.csv (the sweep, report, compare, baseline) takes the layout from here."""

from __future__ import annotations

import json
from pathlib import Path

from bench.store.table import Table, check_kappa, check_status, need, read_table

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


RESULTS = Table(COLUMNS, task_key, _check_row)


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

    from bench.store.table import ResultsError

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
    rows = []
    for i, rec in enumerate(table.select(COLUMNS).to_pylist()):
        row = {c: _text(rec[c]) for c in COLUMNS}
        try:
            why = _check_row(row) or (None if row["key"] == task_key(row) else "key does not match")
        except ValueError as e:
            why = str(e)
        if why:
            raise ResultsError(f"{file}: row {i + 1}: {why}")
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
    from bench.store.table import write_table

    out_dir = Path(out_dir)
    if (out_dir / "results.csv").exists() or not (out_dir / "results.parquet").exists():
        return False
    write_table(out_dir / "results.csv", RESULTS, read_parquet_rows(out_dir / "results.parquet"))
    return True
