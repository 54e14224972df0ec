"""Compute time in `compare --time-factor F`: a solver whose median compute time over the rows
both runs hold grew by more than F times is flagged.  Times are compared only between runs on the
same CPU model (meta.json's machine.cpu): across machines a ratio says more about the machines."""

from __future__ import annotations

import math
import statistics
from pathlib import Path

from bench.store.provenance import read_json
from bench.store.schema import read_results, results_file


def check_factor(factor: float) -> float:
    if not math.isfinite(factor) or factor <= 1:
        raise ValueError(f"--time-factor must be a finite number > 1, got {factor}")
    return factor


def _cpu(path: Path) -> str:
    f = results_file(path)
    meta_file = f.parent / "meta.json"
    meta = read_json(meta_file, dict)  # unreadable: a ValueError naming the file
    cpu = ((meta or {}).get("machine") or {}).get("cpu")
    if not cpu:
        raise ValueError(f"{meta_file}: no machine.cpu; --time-factor compares times of runs on "
                         "a known CPU model only")
    return cpu


def row_times(rows: list[dict]) -> dict[str, float]:
    """key -> compute_s of every row timed (finite and > 0)."""
    out = {}
    for r in rows:
        try:
            t = float(r.get("compute_s") or "nan")
        except ValueError:
            continue
        if math.isfinite(t) and t > 0:
            out[r["key"]] = t
    return out


def time_regressions(a: str | Path, b: str | Path, factor: float) -> tuple[list[dict], list[str]]:
    """Per solver, the median compute time in A and in B over the rows timed in both, and their
    ratio; the solvers whose ratio exceeds `factor`, one line each."""
    check_factor(factor)
    cpu_a, cpu_b = _cpu(Path(a)), _cpu(Path(b))
    if cpu_a != cpu_b:
        raise ValueError(f"--time-factor: A ran on {cpu_a!r}, B on {cpu_b!r}; compute times from "
                         "different CPU models are not compared")
    rows_a, rows_b = read_results(Path(a)), read_results(Path(b))
    solver = {r["key"]: r["solver"] for r in rows_a}
    ta, tb = row_times(rows_a), row_times(rows_b)
    per: dict[str, tuple[list, list]] = {}
    for key in sorted(ta.keys() & tb.keys()):
        xa, xb = per.setdefault(solver[key], ([], []))
        xa.append(ta[key])
        xb.append(tb[key])
    table, slower = [], []
    for name, (xa, xb) in sorted(per.items()):
        ma, mb = statistics.median(xa), statistics.median(xb)
        table.append({"solver": name, "rows": len(xa), "median_a": ma, "median_b": mb,
                      "ratio": mb / ma})
        if mb / ma > factor:
            slower.append(f"{name}: median compute time {ma * 1e3:.3g} ms -> {mb * 1e3:.3g} ms "
                          f"({mb / ma:.2f}x > {factor:g}x, {len(xa)} rows)")
    return table, slower
