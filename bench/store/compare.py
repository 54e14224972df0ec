"""Compare two result tables row by row; non-zero exit when B is worse than A."""

from __future__ import annotations

import math
from pathlib import Path

from bench.store.schema import RESULTS
from bench.store.table import ResultsError, read_table_with_header

BAD = {"failed", "timeout", "infeasible", "inaccurate"}  # anything but optimal or unsupported


def _f(x):
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(v) else v


NEEDED = ("key", "status", "gap", "cost", "feasible", "compute_s")


def _load(p: str | Path, which: str) -> dict:
    """The rows of a results table, every one valid: a gate must not pass on a damaged file."""
    p = Path(p)
    f = p / "results.csv" if p.is_dir() else p
    if _parquet(p) is not None:  # results.parquet, given or in place of a run's results.csv
        return _load_parquet(_parquet(p), which)
    if not f.exists():
        raise ResultsError(f"{f}: no such results file")
    rows, header = read_table_with_header(f, RESULTS, strict=True)
    lacking = [c for c in NEEDED if c not in (header or [])]
    if lacking:
        raise ResultsError(f"{f}: no column {lacking[0]!r}; not a results table")
    if which == "A" and not rows:
        raise ResultsError(f"{f}: no result rows; an empty A would let any B pass")
    return {r["key"]: r for r in rows}


def _parquet(p: Path) -> Path | None:
    from bench.store.schema import results_file

    f = results_file(p)
    return f if f.suffix == ".parquet" and f.exists() else None


def _load_parquet(f: Path, which: str) -> dict:
    from bench.store.schema import read_parquet_rows

    rows = read_parquet_rows(f)  # every row checked; a bad one is a ResultsError
    if which == "A" and not rows:
        raise ResultsError(f"{f}: no result rows; an empty A would let any B pass")
    return {r["key"]: r for r in rows}


def check_tolerance(tol: float, option: str = "--tol-gap") -> float:
    if not math.isfinite(tol) or tol < 0:
        raise ValueError(f"{option} must be a finite number >= 0, got {tol}")
    return tol


def compare(a: str | Path, b: str | Path, tol_gap: float = 0.002) -> tuple[list[dict], list[str]]:
    """Rows present in both; a list of regressions (gap grew by > tol, lost feasibility, failed)."""
    check_tolerance(tol_gap)
    A, B = _load(a, "A"), _load(b, "B")
    rows, worse = [], []
    for key in A.keys() & B.keys():
        ra, rb = A[key], B[key]
        ga, gb = _f(ra.get("gap")), _f(rb.get("gap"))
        ta, tb = _f(ra.get("compute_s")), _f(rb.get("compute_s"))
        fa, fb = ra.get("feasible") == "True", rb.get("feasible") == "True"
        row = {"key": key, "status_a": ra["status"], "status_b": rb["status"], "gap_a": ga,
               "gap_b": gb, "cost_a": _f(ra.get("cost")), "cost_b": _f(rb.get("cost")),
               "time_ratio": (tb / ta) if ta and tb else None, "feasible_a": fa, "feasible_b": fb}
        why = []
        if rb["status"] in BAD and ra["status"] not in BAD:
            why.append(f"status {ra['status']} -> {rb['status']}")
        if fa and not fb:
            why.append("became infeasible")
        if ga is not None and gb is not None and gb - ga > tol_gap:
            why.append(f"gap {ga:+.4%} -> {gb:+.4%}")
        if ga is not None and gb is None and rb["status"] not in ("unsupported",):
            why.append("gap lost")
        row["worse"] = "; ".join(why)
        if why:
            worse.append(f"{key}: {row['worse']}")
        rows.append(row)
    rows.sort(key=lambda r: r["key"])
    missing = sorted(A.keys() - B.keys())
    worse += [f"{k}: missing from B" for k in missing]
    return rows, worse


def format_table(rows: list[dict]) -> str:
    def pct(x):
        return "" if x is None else f"{x:+.3%}"

    head = f"{'row':44s} {'status A->B':24s} {'gap A':>9s} {'gap B':>9s} {'t B/A':>7s}  verdict"
    lines = [head, "-" * len(head)]
    for r in rows:
        st = r["status_a"] if r["status_a"] == r["status_b"] else f"{r['status_a']}->{r['status_b']}"
        tr = "" if r["time_ratio"] is None else f"{r['time_ratio']:.2f}"
        lines.append(f"{r['key']:44s} {st:24s} {pct(r['gap_a']):>9s} {pct(r['gap_b']):>9s} "
                     f"{tr:>7s}  {'WORSE: ' + r['worse'] if r['worse'] else 'ok'}")
    return "\n".join(lines)
