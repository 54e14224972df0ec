"""compare --time-factor's verdict on times, printed whether it passes or fails: the worst
solver's median ratio B/A, the worst single row and its ratio, and pass or FAIL against F."""

from __future__ import annotations

from pathlib import Path

from bench.store.schema import read_results
from bench.store.timing import row_times


def time_verdict(a: str | Path, b: str | Path, factor: float, table: list[dict],
                 slower: list[str]) -> str:
    """One line; `table`, `slower`: bench.store.timing.time_regressions' answer for A, B, F."""
    ta, tb = row_times(read_results(Path(a))), row_times(read_results(Path(b)))
    both = sorted(ta.keys() & tb.keys())
    if not both or not table:
        return f"times: no row timed in both A and B; nothing to compare against {factor:g}x"
    key = max(both, key=lambda k: (tb[k] / ta[k], k))
    worst = max(table, key=lambda r: (r["ratio"], r["solver"]))
    verdict = (f"FAIL: {len(slower)} solver(s) slower than {factor:g}x" if slower
               else f"pass: no solver's median grew by more than {factor:g}x")
    return (f"times (B/A, {len(both)} rows timed in both): worst solver median {worst['solver']} "
            f"{worst['ratio']:.2f}x ({worst['rows']} rows); worst row {key} {tb[key] / ta[key]:.2f}x "
            f"({ta[key] * 1e3:.3g} ms -> {tb[key] * 1e3:.3g} ms); {verdict}")
