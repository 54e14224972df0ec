"""The few lines a reader wants first: per fixture and kappa, the best verified cost among the rows
that claim optimality, who reached it, and the fastest solver within 0.1 % of it."""

from __future__ import annotations

import pandas as pd

WITHIN = 1e-3  # "as good as the best": within 0.1 % of its verified cost


def best_and_fastest(df: pd.DataFrame) -> list[dict]:
    """One dict per (fixture, kappa) in the table's order: best (row), fastest (row within 0.1 %
    of the best with the least compute time), or None where no row is optimal."""
    out = []
    for fx in df.fixture.unique():
        for kappa in sorted(df[df.fixture == fx].kappa.unique(), reverse=True):
            sub = df[(df.fixture == fx) & (df.kappa == kappa)]
            ok = sub[sub.status.eq("optimal") & sub.cost.notna()]
            if ok.empty:
                out.append({"fixture": fx, "kappa": kappa, "best": None, "fastest": None})
                continue
            best = ok.loc[ok.cost.idxmin()]
            near = ok[(ok.cost <= best.cost * (1 + WITHIN)) & ok.compute_s.notna()]
            fastest = near.loc[near.compute_s.idxmin()] if len(near) else None
            out.append({"fixture": fx, "kappa": kappa, "best": best, "fastest": fastest})
    return out


def _who(r) -> str:
    return f"{r.solver} {r.grid_label}"


def summary_md(df: pd.DataFrame) -> list[str]:
    """The report's opening lines: one per fixture (its kappas side by side)."""
    lines = ["Summary (verified cost J in s among rows with status `optimal`; fastest: least compute "
             "time within 0.1 % of the best):", ""]
    per: dict[str, list[str]] = {}
    for b in best_and_fastest(df):
        if b["best"] is None:
            text = f"kappa {b['kappa']:g}: no optimal row"
        else:
            f = b["fastest"]
            text = (f"kappa {b['kappa']:g}: best J {b['best'].cost:.6f} ({_who(b['best'])}), "
                    f"fastest within 0.1 %: {_who(f)} ({f.compute_s * 1e3:.3g} ms)")
        per.setdefault(b["fixture"], []).append(text)
    lines += [f"- **{fx}**: " + "; ".join(parts) for fx, parts in per.items()]
    return lines + [""]
