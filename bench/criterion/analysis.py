"""The study's analysis: hit rates with Wilson intervals, regrets and gaps per rule, and the
sensitivity of the conclusion to the grid, kappa, vmax, level range and robot."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from bench.criterion.rules import EXACT_RANDOM, RANKINGS, RULES
from bench.criterion.study import CRITERION, SENSITIVITY_GRID
from bench.report.stats import wilson
from bench.store.table import ResultsError, read_table

SENSITIVITY_RULES = ["criterion-1", "criterion-1-strict", "largest-sum", "share", EXACT_RANDOM]


BASE_GRID = SENSITIVITY_GRID


def sensitivity_table(main_rows: list[dict], variants: dict[str, Path]) -> list[dict]:
    """Rows (variant, n, repaired share, {rule: (hit, lo, hi)}) on the verified ranking."""
    def line(name, rows, kappa=1.0, grid=BASE_GRID[0]):
        summ = {s["rule"]: s for s in summarise(rows) if s["kappa"] == kappa and s["grid"] == grid
                and s["ranking"] == "verified"}
        sub = [r for r in rows if r["kappa"] == kappa and int(r["grid"]) == grid]
        prof = sum(len(r["joint_costs"]) for r in sub)
        return {"variant": name, "n": len(sub),
                "repaired": sum(int(r["repaired"]) for r in sub) / max(prof, 1),
                **{rule: (summ[rule]["hit_rate"], summ[rule]["ci_lo"], summ[rule]["ci_hi"])
                   for rule in SENSITIVITY_RULES if rule in summ}}

    grids = sorted({int(r["grid"]) for r in main_rows})
    kappas = sorted({r["kappa"] for r in main_rows}, reverse=True)
    base_grid = BASE_GRID[0] if BASE_GRID[0] in grids else grids[len(grids) // 2]
    out = [line("base: DELTA, vmax 20 rad/s, levels on [0, vmax], 80 x 80, kappa 1", main_rows,
                grid=base_grid)]
    out += [line(f"grid {g}", main_rows, grid=g) for g in grids if g != base_grid]
    out += [line(f"kappa {k:g}", main_rows, kappa=k, grid=base_grid) for k in kappas if k != 1.0]
    out += [line(name, load_rows(f)) for name, f in variants.items()]
    return out


def load_rows(csv_file: str | Path) -> list[dict]:
    """The study's valid rows, parsed; a bad row is named on stderr and left out."""
    if not Path(csv_file).is_file():
        raise ResultsError(f"{csv_file}: no such study table")
    rows = read_table(csv_file, CRITERION)
    for r in rows:
        for col in ("joint_costs", "joint_costs_claimed"):
            r[col] = {int(k): v for k, v in json.loads(r[col]).items()}
        r["kappa"] = float(r["kappa"])
        for col in ("best_joint", "best_joint_claimed"):
            r[col] = int(r[col]) if r[col] else None
    return rows


def summarise(rows: list[dict]) -> list[dict]:
    """Per (kappa, grid, ranking, rule): hit rate + CI, regret quantiles, gap of the pick.

    ranking "verified": the best joint and the regrets by the referee's costs; "claimed": by the
    DP's own.  EXACT_RANDOM is the expectation of a uniform pick among the joints singh-all tried
    (those that move): hit 1/k where the best is among them, regret the mean over them."""
    out = []
    groups = sorted({(r["kappa"], int(r["grid"]), int(r["nv"])) for r in rows}, key=lambda g: (-g[0], g[1]))
    for kappa, grid, nv in groups:
        for ranking in RANKINGS:
            ckey, bkey = ("joint_costs", "best_joint") if ranking == "verified" else \
                ("joint_costs_claimed", "best_joint_claimed")
            sub = [r for r in rows if r["kappa"] == kappa and int(r["grid"]) == grid and r[bkey]]
            for rule in [*RULES, EXACT_RANDOM]:
                hits, regrets, gaps = 0.0, [], []
                for r in sub:
                    costs, best_j = r[ckey], r[bkey]
                    best = costs[best_j]
                    picks = list(costs) if rule == EXACT_RANDOM else [int(r[f"pick_{rule}"])]
                    ref = float(r["reference_cost"]) if r["reference_cost"] else None
                    hits += sum(j == best_j for j in picks) / len(picks)
                    reg = [math.inf if costs.get(j) is None else (costs[j] - best) / best for j in picks]
                    regrets.append(float(np.mean(reg)))
                    if ref:
                        g = [(costs[j] - ref) / ref for j in picks if costs.get(j) is not None]
                        if g:
                            gaps.append(float(np.mean(g)))
                n = len(sub)
                lo, hi = wilson(hits, n)
                reg = np.array(regrets)
                fin = reg[np.isfinite(reg)]
                out.append({"kappa": kappa, "grid": grid, "nv": nv, "ranking": ranking, "rule": rule,
                            "n": n, "hit_rate": hits / n if n else math.nan, "ci_lo": lo, "ci_hi": hi,
                            "regret_median": float(np.median(fin)) if len(fin) else math.nan,
                            "regret_p90": float(np.percentile(fin, 90)) if len(fin) else math.nan,
                            "regret_max": float(fin.max()) if len(fin) else math.nan,
                            "no_profile": int((~np.isfinite(reg)).sum()),
                            "gap_median": float(np.median(gaps)) if gaps else math.nan,
                            "regrets": fin.tolist()})
    return out

