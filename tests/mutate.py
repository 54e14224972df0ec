"""Mutation testing (mutmut) of the modules whose bugs cost most, each against its own tests.

    python tests/mutate.py [TARGET ...]     (`make mutate`; every target when none is named)

A whole-suite run per mutant would take days on two shared cores, so each target mutates one
module and runs only the tests that judge it.  Each target works in its own scratch copy of the
tracked files (mutmut writes its mutants/ tree and its configuration there, never here) and ends
with its score: killed / (killed + survived + timeouts); a mutant no selected test reaches counts
as a survivor.  The survivors are listed by name, for `mutmut show NAME` in that copy.

mutmut skips decorated functions, so the numba kernels have targets of their own (KERNELS):
tests/mutate_kernels.py makes their mutants from the module's syntax tree and runs each with the JIT
on, as in production; the same knobs apply, and its survivors are printed with their changed line.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from mutate_kernels import copy_tracked, run_target

ROOT = Path(__file__).resolve().parent.parent
WORK = Path(os.environ.get("MUTATE_DIR", "/tmp/trajbench-mutate"))
TARGETS = {  # name: (module, the tests that judge it), each selection a few seconds a mutant
    # the referee: its hand-computed cases (the fixture-wide bisections take 20 s a mutant)
    # and the referee's cases in the boundary-speed and third-order files
    "referee": ("bench/judge/referee.py", [
        "tests/test_repair.py", "tests/test_referee.py", "tests/test_verdicts.py",
        "tests/test_boundary_speeds.py", "tests/test_third_order.py", "-k",
        "not fixture and (test_repair or test_referee or test_verdicts or by_hand or no_repair_at"
        " or referee_jerk or jerk_repair or outside_the_repr)"]),
    "compare": ("bench/store/compare.py", ["tests/test_compare.py", "-k", "not baseline_"]),
    # the exhaustive small-grid sweeps and the convergence tests (not the 8-10 s fixture sweeps)
    # (and the node-only check against the interior one, the plain scan, the boundary levels)
    "dp_core": ("solvers/dp/core.py", ["tests/test_dp_exact.py", "tests/test_dp_check.py",
                                       "tests/test_dp_rows.py", "tests/test_solvers.py",
                                       "tests/test_kernel_mutants.py",
                                       "tests/test_boundary_speeds.py", "-k",
                                       "sweep or converges or fixed_levels or test_dp_check or "
                                       "test_dp_rows or need_no_repair or first_level_search or "
                                       "kernel_mutants or for_the_dps"]),
    "idp": ("solvers/dp/idp.py", ["tests/test_idp.py", "tests/test_idp_oracles.py",
                               "tests/test_idp_mutants.py", "tests/test_idp_kernels.py", "-k",
                               "not fine_grid_optimum and not refinement_brings"]),
    # the conic builder against copp's own solvers and the one-joint closed forms
    "socp_conic": ("solvers/socp/conic.py", [
        "tests/test_socp_oracles.py", "tests/test_constraints.py", "tests/test_boundary_speeds.py",
        "tests/test_socp_conditioning.py", "tests/test_interior_rows.py",
        "-k", "socp-clarabel and (not 0.2 or deadline or trapezoid) or bind or order_one or equality"
        " or limit_rows_at_the_interior_points"]),
    # the DELTA's kinematics and dynamics against finite differences and power balance
    "path_dynamics": ("robots/delta.py", ["tests/test_robot.py", "tests/test_third_order.py",
                                          "tests/test_bad_input.py", "-k",
                                          "test_robot or delta_third or singularity_margins"]),
}
# the kernels (numba.njit, which mutmut skips) against the same tests and the kernels' own tests (first:
# their references are the quickest to fail, and pytest -x stops there), and last the kernels' tests
# again with numba's bounds checks on (an index past an array's end, which production lets through)
BOUNDS = "tests/test_bounds_checked.py"
KERNELS = {"dp_kernels": ("solvers/dp/core.py", [
    "tests/test_kernel_mutants.py", *(t for t in TARGETS["dp_core"][1][:-2] if "kernel" not in t),
    BOUNDS, "-k", TARGETS["dp_core"][1][-1] + " or bounds_checks"]),
    "idp_kernels": ("solvers/dp/idp.py", ["tests/test_idp_kernels.py",
                                       *(t for t in TARGETS["idp"][1][:-2] if "kernels" not in t),
                                       BOUNDS, *TARGETS["idp"][1][-2:]])}
NICE = os.environ.get("MUTATE_NICE", "15")  # the machine is shared: others' work comes first
CHILDREN = os.environ.get("MUTATE_CHILDREN", "2")
SAMPLE = os.environ.get("MUTATE_SAMPLE", "")  # last digits of the mutants to check; all when empty
NAMES = os.environ.get("MUTATE_NAMES", "")  # a file of mutant names to check instead
RESUME = os.environ.get("MUTATE_RESUME", "") == "1"  # kernels: keep a stopped run's outcomes
KILLED = {"killed", "timeout", "segfault"}  # a mutant that hangs or crashes a test is caught too
NOT_RUN = {"skipped", "not checked", "check was interrupted by user", "suspicious"}


def scratch(name: str, module: str, tests: list[str]) -> Path:
    """A copy of the tracked (and new, unignored) files with mutmut's configuration for one target."""
    work = WORK / name
    copy_tracked(ROOT, work)
    cfg = {"source_paths": ["bench", "solvers", "robots", "paths"], "only_mutate": [module],
           "also_copy": ["results", "tests"], "pytest_add_cli_args_test_selection": tests,
           "pytest_add_cli_args": ["-p", "no:cacheprovider", "-q"]}
    with open(work / "pyproject.toml", "a") as f:
        f.write("\n[tool.mutmut]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in cfg.items()))
    return work


def run(name: str) -> dict:
    if name in KERNELS:
        module, tests = KERNELS[name]
        return run_target(name, ROOT, WORK, module, tests, NICE, int(CHILDREN), SAMPLE, NAMES,
                          RESUME)
    module, tests = TARGETS[name]
    work = scratch(name, module, tests)
    mutmut = [sys.executable, "-m", "mutmut"]
    # a deterministic sample: the mutants whose number ends in one of these digits ("05" = 20 %)
    sample = [f"*[{SAMPLE}]"] if SAMPLE else []
    if NAMES:  # a re-run of named mutants only (one a line: the survivors of an earlier run)
        sample = Path(NAMES).read_text().split()
    subprocess.run(["nice", "-n", NICE, *mutmut, "run", "--max-children", CHILDREN, *sample], cwd=work,
                   check=False)
    out = subprocess.run([*mutmut, "results", "--all", "true"], cwd=work, capture_output=True,
                         text=True, check=True).stdout
    status = {}
    for line in out.splitlines():
        if ":" in line:
            mutant, st = line.rsplit(":", 1)
            status[mutant.strip()] = st.strip()
    killed = sorted(m for m, s in status.items() if s in KILLED)
    counted = [m for m, s in status.items() if s not in NOT_RUN]
    survived = sorted(m for m in counted if status[m] not in KILLED)
    score = len(killed) / len(counted) if counted else float("nan")
    return {"target": name, "module": module, "mutants": len(status), "killed": len(killed),
            "survived": survived, "not_run": sorted(m for m, s in status.items() if s in NOT_RUN),
            "score": score, "work": str(work)}


def main(argv: list[str]) -> int:
    names = argv or [*TARGETS, *KERNELS]
    unknown = [n for n in names if n not in TARGETS and n not in KERNELS]
    if unknown:
        print(f"mutate: unknown target {unknown[0]!r}; valid: {', '.join([*TARGETS, *KERNELS])}",
              file=sys.stderr)
        return 2
    results = [run(n) for n in names]
    for r in results:
        print(f"{r['target']:14s} {r['module']:28s} killed {r['killed']}/{r['killed'] + len(r['survived'])}"
              f" = {r['score']:.1%}  (not run: {len(r['not_run'])}; in {r['work']})")
        for m in r.get("survivors") or [{"name": m} for m in r["survived"]]:
            print(f"    survived: {m['name']}")
            if "old" in m:  # a kernel mutant: its line before and after
                print(f"        - {m['old'].strip()}\n        + {m['new'].strip()}")
    for r in results:  # one file per target, so that runs of single targets do not overwrite others
        (WORK / f"summary-{r['target']}.json").write_text(json.dumps(r, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
