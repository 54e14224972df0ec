"""A small sweep like the default one (2 fixtures x 3 solver families, kappa 1 and 0.5), run once per
test session and shared by the report tests."""

from pathlib import Path

from bench.report.sweep_report import write_report
from bench.sweep.config import load_config
from bench.sweep.runner import run_sweep

SMALL = """
fixtures = ["arch", "spring"]
kappas = [1.0, 0.5]
repeat = 1
[reference]
grid = 400
second_grid = 400
[solvers.shin]
grids = [[20, 20]]
[solvers.toppra]
grids = [50]
[solvers.socp-clarabel]
grids = [50, 100]
"""
_RUNS: dict[str, tuple[Path, Path]] = {}


def small_run(tmp_path_factory) -> tuple[Path, Path]:
    """(results directory, report directory) of the small sweep, with profiles and reports."""
    if "run" not in _RUNS:
        base = tmp_path_factory.mktemp("small-sweep")
        (base / "small.toml").write_text(SMALL)
        out = run_sweep(load_config(base / "small.toml"), base / "run", quiet=True)
        write_report(out, base / "report")
        _RUNS["run"] = (out, base / "report")
    return _RUNS["run"]
