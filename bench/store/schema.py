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
           "joint_costs_verified", "suite", "instance", "seed", "tol"]
JSON_COLUMNS = {"abs_diff_sums_deg", "joint_costs_verified"}
FLOAT_COLUMNS = ["claimed_cost", "cost", "reference_cost", "gap", "travel_time", "max_torque_ratio",
                 "max_velocity_ratio", "max_accel_ratio", "max_jerk_ratio", "repair_scale", "compute_s",
                 "setup_s", "tol"]
INT_COLUMNS = ["repeats", "ref_joint", "criterion_joint", "best_joint", "instance", "seed"]
BOOL_COLUMNS = ["feasible", "parallel"]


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
