"""The reference optimum a gap is measured against, cached on disk.

For each (fixture, kappa, limits): the fine-grid SOCP (socp-clarabel: torque rows scaled by tau_max,
each segment's s'' imposed at both ends, so the referee finds it feasible) is the reference; it is
cross-checked by a second method (TOPP-RA on a finer grid for kappa = 1, the casadi/IPOPT model of
the same problem otherwise) and by a Richardson estimate from grids N/4, N/2, N.  A reference whose
two methods disagree beyond 0.1 % is flagged, not silently used.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import warnings
from pathlib import Path

from bench import ROOT
from bench.judge.row import solve_and_judge
from bench.store.table import warn
from paths.textfile import InputFileError, read_text
from solvers.problem import Problem

AGREEMENT = 1e-3
# references shipped with the code for the default sweep (`make references` writes them): entries
# like the cache's, found by the same key, so a changed model, path, limit or reference solver
# misses them and the reference is recomputed
SHIPPED = ROOT / "bench" / "references"
# what a reference depends on: every model and path (a new robot or path module is covered without
# an edit here), the contract and its pre-check, the referee, and the solvers the reference uses
_SOURCES = ["robots/*.py", "paths/*.py", "solvers/problem.py", "solvers/base.py",
            "solvers/feasibility.py", "bench/judge/referee.py", "bench/judge/third.py",
            "solvers/socp/*.py", "solvers/third_order/*.py", "solvers/interior_peaks.py",
            "solvers/phase_plane/toppra.py", "solvers/phase_plane/copp_ra.py", "solvers/copp_backend.py"]


def code_version() -> str:
    h = hashlib.sha1()
    for pattern in _SOURCES:
        for f in sorted(ROOT.glob(pattern)):
            h.update(f.relative_to(ROOT).as_posix().encode() + f.read_bytes())
    return h.hexdigest()[:12]


def reference_key(problem: Problem, grid: int, second_grid: int) -> str:
    blob = json.dumps({**problem.key(), "grid": grid, "second_grid": second_grid,
                       "code": code_version()}, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def richardson(c1: float, c2: float, c3: float) -> tuple[float, float | None]:
    """Extrapolate costs on grids h, h/2, h/4; returns (estimate, observed order or None)."""
    d1, d2 = c1 - c2, c2 - c3
    if d1 == 0 or d2 == 0 or d1 / d2 <= 1:
        return c3, None
    p = math.log2(d1 / d2)
    return c3 - d2 / (2**p - 1), p


def compute_reference(problem: Problem, fixture: str, grid: int, second_grid: int) -> dict:
    if problem.j_hi is not None:  # third order: socp3-clarabel, cross-checked against copp
        from bench.judge.third import compute_jerk_reference

        return compute_jerk_reference(problem, fixture, grid)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy's "may be inaccurate": the status is recorded
        fine = [solve_and_judge(problem, "socp-clarabel", fixture, grid=g, warmup=False)[0]
                for g in (grid // 4, grid // 2, grid)]
        if problem.kappa == 1:
            second_name, second = "toppra", solve_and_judge(problem, "toppra", fixture,
                                                            grid=second_grid, warmup=False)[0]
        else:
            second_name, second = "socp-casadi", solve_and_judge(problem, "socp-casadi", fixture,
                                                                 grid=grid, warmup=False)[0]
    main = fine[-1]
    cost = main["cost"]
    ok = main["status"] == "optimal" and main["feasible"] and cost is not None
    rich, order = richardson(*(r["cost"] or math.nan for r in fine)) if ok else (None, None)
    sc = second["cost"]
    disagreement = abs(sc - cost) / cost if ok and sc is not None else None
    flags = []
    if not ok:
        flags.append(f"fine SOCP not usable: {main['status']} {main.get('message', '')}")
    if disagreement is None or disagreement > AGREEMENT:
        flags.append(f"{second_name} disagrees with the SOCP by "
                     f"{'n/a' if disagreement is None else f'{disagreement:.3%}'}")
    values = [v for v in (cost, sc, rich) if v is not None]
    return {
        "fixture": fixture, "kappa": problem.kappa, "cost": cost if ok else None,
        "method": f"socp-clarabel N={grid}", "status": main["status"], "feasible": main["feasible"],
        "second_method": f"{second_name} N={second_grid if problem.kappa == 1 else grid}",
        "second_cost": sc, "disagreement": disagreement, "richardson": rich,
        "richardson_order": order, "ladder": [r["cost"] for r in fine],
        "spread": (max(values) - min(values)) / min(values) if values else None,
        "flagged": bool(flags), "flags": flags,
    }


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


def get_reference(problem: Problem, fixture: str, grid: int, second_grid: int,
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
