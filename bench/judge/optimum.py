"""The reference optimum a gap is measured against, cached on disk.

For each (fixture, kappa, limits): the fine-grid SOCP (socp-clarabel with certified rows: every limit
holds at every s of each segment, so the referee and its audit find it feasible) is the reference;
it is cross-checked by a second method (TOPP-RA on a finer grid for kappa = 1, the casadi/IPOPT
model of the same problem otherwise) and by a Richardson estimate from grids N/4, N/2, N; at
kappa = 1 also by a third, ra-certified on the reference's own grid (an exact 2-D LP per stage,
certified too).  A reference that the second method disagrees with beyond 0.1 %, or that lies
more than 0.1 % above ra-certified's certified answer, is flagged, not silently used.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import warnings
from pathlib import Path

from bench import ROOT
from bench.judge import source_key
from bench.judge.row import solve_and_judge
from bench.store.table import warn
from paths.textfile import InputFileError, read_text
from solvers.problem import Problem

AGREEMENT = 1e-3
# references shipped with the code for the default sweep (`make references` writes them): entries
# like the cache's, found by the same key, so a changed model, path, limit or reference solver
# misses them and the reference is recomputed
SHIPPED = ROOT / "bench" / "references"


def code_version() -> str:
    """The digest of the code a reference depends on (bench/judge/source_key.py: its syntax, not
    its comments, docstrings, formatting or import order)."""
    return source_key.code_version(ROOT)


def reference_key(problem: Problem, grid: int, second_grid: int) -> str:
    blob = json.dumps({**problem.key(), "grid": grid, "second_grid": second_grid,
                       "code": code_version()}, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


# below this observed order a ladder is not converging at a rate worth extrapolating: the
# correction d2 / (2^p - 1) grows without bound as p -> 0 (equal steps 0.1, 0.1 that rounding made
# 1 + 1e-15 apart gave an estimate of -4.5e13), and at p = 0.25 it is already 5.3 last steps
MIN_ORDER = 0.25


def richardson(c1: float, c2: float, c3: float) -> tuple[float, float | None]:
    """Extrapolate costs on grids h, h/2, h/4; returns (estimate, observed order or None)."""
    d1, d2 = c1 - c2, c2 - c3
    if d1 == 0 or d2 == 0 or d1 / d2 < 2**MIN_ORDER:
        return c3, None
    p = math.log2(d1 / d2)
    return c3 - d2 / (2**p - 1), p


def disagreement_flag(second: str, ours: str, d: float | None, allowed: str) -> str:
    """A reference's flag for a second method that disagrees with it by `d` (relative, signed:
    > 0 when ours is the higher), in digits that show it (-3.80e-06, not "-0.000%") and with the
    side it lies on."""
    if d is None:
        return f"{second} disagrees with {ours} by n/a (no cost to compare)"
    return (f"{second} disagrees with {ours} by {d:+.2e}: {ours} {'above' if d > 0 else 'below'} "
            f"{second} (allowed {allowed})")


def _record(problem: Problem, fixture: str, *, fine: list[dict], method: str, second_name: str,
            second_method: str, second_cost: float | None, check,
            third: tuple[str, float | None] | None = None) -> dict:
    """A reference entry from the fine ladder (grids N/4, N/2, N: the last is the reference) and a
    second method's cost.  check(cost, second) -> (the disagreement kept in the entry, the signed
    one a flag shows, whether they agree, our name in the flag, the allowed range as text).
    `third`: (its method as "name N=grid", its cost) of a certified answer, which the reference
    may not lie above (_certified_check)."""
    main = fine[-1]
    cost = main["cost"]
    ok = main["status"] == "optimal" and main["feasible"] and cost is not None
    rich, order = richardson(*(r["cost"] or math.nan for r in fine)) if ok else (None, None)
    sc = second_cost
    kept, shown, agree, ours, allowed = check(cost, sc) if ok and sc else (None, None, False, "", "")
    flags = []
    if not ok:
        flags.append(f"fine {method.split()[0]} not usable: {main['status']} {main.get('message', '')}")
    if not agree:
        flags.append(disagreement_flag(second_name, ours or method.split()[0], shown, allowed))
    tc = third[1] if third else None
    kept3 = None
    if third:
        kept3, shown3, agree3, ours3, allowed3 = (_certified_check(cost, tc) if ok and tc
                                                   else (None,) * 5)
        if not agree3:
            flags.append(disagreement_flag(third[0].split()[0], ours3 or method.split()[0], shown3,
                                           allowed3 or "n/a"))
    values = [v for v in (cost, sc, tc, rich) if v is not None]
    return {
        "fixture": fixture, "kappa": problem.kappa, "cost": cost if ok else None,
        "method": method, "status": main["status"], "feasible": main["feasible"],
        "second_method": second_method, "second_cost": sc, "disagreement": kept,
        **({"third_method": third[0], "third_cost": tc, "third_disagreement": kept3} if third else {}),
        "richardson": rich, "richardson_order": order, "ladder": [r["cost"] for r in fine],
        "spread": (max(values) - min(values)) / min(values) if values else None,
        "flagged": bool(flags), "flags": flags,
    }


def _second_order_check(cost: float, sc: float):
    """Either side of the SOCP by more than AGREEMENT (relative to the SOCP) is flagged."""
    d = (cost - sc) / cost
    return abs(d), d, abs(d) <= AGREEMENT, "the SOCP", f"+-{AGREEMENT:.0e}"


def _certified_check(cost: float, tc: float):
    """ra-certified's answer holds every limit at every s, so the reference may not lie above it by
    more than AGREEMENT; below it is no fault of the reference (the greedy pass is not optimal
    where a row outside the lattice binds and its exact step does not apply: docs/solvers.md)."""
    d = (cost - tc) / cost
    return d, d, d <= AGREEMENT, "the SOCP", f"at most {AGREEMENT:+.0e}"


def _third_order_check(cost: float, sc: float):
    """copp's claim is a relaxation's: ours may lie up to AGREEMENT3 above it, 1e-6 below."""
    d = (cost - sc) / sc
    return d, d, -1e-6 <= d <= AGREEMENT3, "socp3-clarabel", f"-1e-06 to {AGREEMENT3:+.0e}"


THIRD = "ra-certified"  # kappa = 1's third method, on the reference's grid


def compute_reference(problem: Problem, fixture: str, grid: int, second_grid: int) -> dict:
    if problem.j_hi is not None:
        return compute_jerk_reference(problem, fixture, grid)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy's "may be inaccurate": the status is recorded
        # certified rows (every limit at every s): without them the fine SOCP broke a torque
        # limit between the referee's points by 0.4-10 % on the DELTA's turning point and cusp
        fine = [solve_and_judge(problem, "socp-clarabel", fixture, grid=g, warmup=False,
                                certify=True)[0] for g in (grid // 4, grid // 2, grid)]
        if problem.kappa == 1:
            second_name, second_at = "toppra", second_grid
        else:
            second_name, second_at = "socp-casadi", grid
        second = solve_and_judge(problem, second_name, fixture, grid=second_at, warmup=False)[0]
        # the same discretisation as the SOCP's, solved by exact LPs: agreed to 3e-8 - 4e-7 on
        # the six shipped kappa = 1 references, where toppra on the finer grid differs by 1e-5 - 4e-4
        third = (solve_and_judge(problem, THIRD, fixture, grid=grid, warmup=False)[0]
                 if problem.kappa == 1 else None)
    return _record(problem, fixture, fine=fine, method=f"socp-clarabel N={grid}",
                   second_name=second_name, second_method=f"{second_name} N={second_at}",
                   second_cost=second["cost"], check=_second_order_check,
                   third=None if third is None else (f"{THIRD} N={grid}", third["cost"]))


# The jerk reference.  Our socp3-clarabel imposes every row at the referee's points, copp's
# TOPP3/COPP3 at the stations only, so copp's claimed cost is a relaxation's (below ours, by
# 0.085 % at 1000 segments and 0.43 % at 400 on copp-spline3, 3e-6 on the DELTA arch at 40): a
# reference more than AGREEMENT3 above copp's claim, or more than 1e-6 below it, is flagged.
AGREEMENT3 = 1e-2


def compute_jerk_reference(problem: Problem, fixture: str, grid: int) -> dict:
    """The reference optimum of a jerk-limited problem: socp3-clarabel at `grid` (certified by the
    referee: every row at its points), its ladder at grid / 4 and grid / 2, cross-checked against
    copp's own claim on the same grid (copp-topp3-socp at kappa = 1, copp-copp3-socp's verified J
    otherwise: its claim is a surrogate objective, 1-30 % off)."""
    fine = [solve_and_judge(problem, "socp3-clarabel", fixture, grid=g, warmup=False)[0]
            for g in (grid // 4, grid // 2, grid)]
    kappa1 = problem.kappa == 1
    second_name = "copp-topp3-socp" if kappa1 else "copp-copp3-socp"
    row2, sol2 = solve_and_judge(problem, second_name, fixture, grid=grid, warmup=False)
    sc = (sol2.claimed_cost if kappa1 else row2["cost"]) if sol2.has_profile else None
    return _record(problem, fixture, fine=fine, method=f"socp3-clarabel N={grid}",
                   second_name=second_name, second_method=f"{second_name} N={grid}",
                   second_cost=sc, check=_third_order_check)


def _digest(ref: dict) -> str:
    return hashlib.sha256(json.dumps(ref, sort_keys=True).encode()).hexdigest()


def _cached(f: Path, key: str) -> dict | None:
    """The reference stored in `f` if it is whole, carries `key` and matches its checksum; else a
    warning naming the file, and None (the reference is recomputed, never used)."""
    try:
        entry = json.loads(read_text(f))
        if not isinstance(entry, dict) or not isinstance(entry.get("reference"), dict):
            raise ValueError("not a reference entry")
        if entry.get("key") != key or entry["reference"].get("key") != key:
            raise ValueError(f"holds key {entry.get('key')!r}, not {key!r}")
        if entry.get("sha256") != _digest(entry["reference"]):
            raise ValueError("checksum mismatch (edited or damaged)")
    except (InputFileError, ValueError) as e:  # JSONDecodeError is a ValueError
        warn(f"{f}: unusable cached reference ({e}); recomputed")
        return None
    return entry["reference"]


def get_reference(problem: Problem, fixture: str, grid: int, second_grid: int, *,
                  cache_dir: str | Path | None, shipped: str | Path | None = SHIPPED,
                  announce=None) -> dict:
    """The reference from the shipped entries, else from the cache, else computed (and cached).
    `source` says which: "shipped", "cache" or "computed"; `announce()` is called before a
    computation (seconds to minutes), so a caller can say what the wait is for."""
    key = reference_key(problem, grid, second_grid)
    f = Path(cache_dir) / f"{key}.json" if cache_dir is not None else None
    for where, folder in (("shipped", shipped), ("cache", cache_dir)):
        entry = Path(folder) / f"{key}.json" if folder is not None else None
        if entry is not None and entry.exists():
            ref = _cached(entry, key)
            if ref is not None:
                return {**ref, "cached": True, "source": where}
    if shipped is not None:
        _say_why_not_shipped(Path(shipped), fixture, problem.kappa, grid, key)
    if announce is not None:
        announce()
    ref = compute_reference(problem, fixture, grid, second_grid)
    ref["key"] = key
    if f is not None:
        f.parent.mkdir(parents=True, exist_ok=True)
        # one writer per entry name at a time (the pid), and a whole file or none (the rename)
        tmp = f.with_name(f"{f.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"key": key, "sha256": _digest(ref), "reference": ref}, indent=1))
        tmp.replace(f)
    return {**ref, "cached": False, "source": "computed"}


def _say_why_not_shipped(shipped: Path, fixture: str, kappa: float, grid: int, key: str) -> None:
    """A shipped entry for the same fixture, kappa and grid under another key means the code or the
    limits changed since it was made: said once, so a slow first run is not a mystery."""
    for f in sorted(shipped.glob("*.json")) if shipped.is_dir() else ():
        try:
            ref = json.loads(f.read_text()).get("reference", {})
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(ref, dict) and ref.get("fixture") == fixture and ref.get("kappa") == kappa \
                and ref.get("method") == f"socp-clarabel N={grid}":
            warn(f"{fixture} kappa={kappa:g}: the shipped reference {f.name} was made from other "
                 f"code or limits (key {ref.get('key')}, now {key}); recomputed (run `make "
                 "references` to ship the new one)")
            return
