"""Compare two result tables row by row; non-zero exit when B is worse than A."""

from __future__ import annotations

import math
from pathlib import Path

from bench.store.schema import RESULTS, read_parquet_rows, results_file
from bench.store.table import ResultsError, read_table_with_header

BAD = {"failed", "timeout", "infeasible", "inaccurate"}  # anything but optimal or unsupported
# gaps and costs pass through a CSV's 17 significant digits: a rise within this of the tolerance
# is the tolerance itself, not a regression
ROUNDING = 1e-12


def _f(x):
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(v) else v


NEEDED = ("key", "status", "gap", "cost", "feasible", "compute_s")


def _load(p: str | Path, which: str) -> dict:
    """The rows of a results table, every one valid (read strictly, and, like every reader's, with
    no row that contradicts physics or its own fields): a gate must not pass on a damaged file."""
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
    return {r["key"]: r for r in rows}  # each checked by the reader: physics, keys, derived columns


def _parquet(p: Path) -> Path | None:
    f = results_file(p)
    return f if f.suffix == ".parquet" and f.exists() else None


def _load_parquet(f: Path, which: str) -> dict:
    rows = read_parquet_rows(f)  # every row checked; a bad one is a ResultsError
    if which == "A" and not rows:
        raise ResultsError(f"{f}: no result rows; an empty A would let any B pass")
    return {r["key"]: r for r in rows}


def check_tolerance(tol: float, option: str = "--tol-gap") -> float:
    if not math.isfinite(tol) or tol < 0:
        raise ValueError(f"{option} must be a finite number >= 0, got {tol}")
    return tol


def compare(a: str | Path, b: str | Path, tol_gap: float = 0.002) -> tuple[list[dict], list[str]]:
    """Rows present in both; a list of regressions.  B is worse when: an optimal row is anything
    else (whatever A's repair); a row becomes failed, timeout, infeasible or inaccurate; a feasible
    row becomes infeasible (status unchanged); the gap grows by more than tol_gap or is lost; or,
    where either gap is missing (suite rows have none), the verified cost grows by more than
    tol_gap relative, or is lost; a robustness row that was correct is not.  A row of A missing
    from B is worse too."""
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
        row["worse"] = "; ".join(_why_worse(ra, rb, row, tol_gap))
        if row["worse"]:
            worse.append(f"{key}: {row['worse']}")
        rows.append(row)
    rows.sort(key=lambda r: r["key"])
    missing = sorted(A.keys() - B.keys())
    worse += [f"{k}: missing from B" for k in missing]
    return rows, worse


def _why_worse(ra: dict, rb: dict, row: dict, tol: float) -> list[str]:
    sa, sb = ra["status"], rb["status"]
    why = []
    if (sa == "optimal" and sb != "optimal") or (sb in BAD and sa not in BAD):
        why.append(f"status {sa} -> {sb}")
    if row["feasible_a"] and not row["feasible_b"]:
        why.append("became infeasible")
    if str(ra.get("correct")) == "True" and str(rb.get("correct")) != "True":
        why.append(f"case lost ({rb.get('outcome') or 'no outcome'})")
    ga, gb, ca, cb = row["gap_a"], row["gap_b"], row["cost_a"], row["cost_b"]
    if ga is not None and gb is not None:
        if gb - ga > tol + ROUNDING:
            why.append(f"gap {ga:+.4%} -> {gb:+.4%}")
    elif ga is not None and sb != "unsupported":
        why.append("gap lost")
    elif ca is not None and cb is not None:  # no gap to read: the verified costs themselves
        if cb > ca * (1 + tol) + ROUNDING * ca:
            why.append(f"cost {ca:.6g} -> {cb:.6g} ({cb / ca - 1:+.4%})")
    elif ca is not None and sb != "unsupported":
        why.append("cost lost")
    return why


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
