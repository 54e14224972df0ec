"""Quiet where nothing happens, loud where something does: the references in one line, a solver
library's own warnings in its row, compare's verdict on times either way."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import warnings

from bench import ROOT
from bench.judge import row as row_mod
from bench.store.schema import COLUMNS, read_rows
from bench.sweep.config import load_config
from bench.sweep.runner import make_problem, references


def test_references_are_one_line_and_a_computation_is_announced(tmp_path, capsys):
    toml = tmp_path / "small.toml"
    toml.write_text('fixtures = ["arch"]\nkappas = [1.0, 0.5]\n[reference]\ngrid = 100\n'
                    'second_grid = 200\n[solvers.toppra]\ngrids = [50]\n')
    cfg, cache = load_config(toml), tmp_path / "cache"
    references(cfg, cache)
    first = capsys.readouterr().err.splitlines()
    assert first == ["trajbench: reference arch kappa=1: not shipped or cached, computing ...",
                     "trajbench: reference arch kappa=0.5: not shipped or cached, computing ...",
                     "trajbench: references: 0 shipped, 2 computed"]
    references(cfg, cache)
    assert capsys.readouterr().err == "trajbench: references: 0 shipped, 0 computed, 2 from the cache\n"
    references(cfg, cache, quiet=True)
    assert capsys.readouterr().err == ""


def test_a_solver_librarys_prints_go_to_its_rows_message(capfd, monkeypatch):
    """What a library writes to the file descriptors (as casadi's C++ does, past sys.stderr) and a
    Python warning land in the row's message, each line once with its count, and not on the
    terminal; the answer is the real solver's, judged as ever."""
    real = row_mod.get_solver("toppra")

    class Noisy:
        params, check_params = real.params, real.check_params

        def solve(self, problem, **kw):
            for _ in range(3):
                os.write(2, b"nlp_f failed: NaN detected for output f\n")
            os.write(1, b"banner\n")
            warnings.warn("a library's warning", stacklevel=1)
            return real.solve(problem, **kw)

    monkeypatch.setattr(row_mod, "get_solver", lambda name: Noisy())
    capfd.readouterr()
    row, sol = row_mod.solve_and_judge(make_problem("arch", 1.0), "toppra", "arch", grid=50)
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")
    assert row["message"].endswith("toppra printed: nlp_f failed: NaN detected for output f (x3); "
                                   "banner; UserWarning: a library's warning")
    assert row["status"] == "optimal" and row["cost"] > 0


def _run_with_cpu(tmp_path, name, scale=None):
    """A copy of the committed baseline rows as a run on one CPU model, the times of the rows
    `scale` names (key -> factor) scaled."""
    d = tmp_path / name
    d.mkdir()
    shutil.copy(ROOT / "results" / "baseline.csv", d / "results.csv")
    (d / "meta.json").write_text(json.dumps({"machine": {"cpu": "Test CPU"}}))
    if scale:
        rows = read_rows(d / "results.csv")
        for row in rows:
            if row["key"] in scale:
                row["compute_s"] = repr(float(row["compute_s"]) * scale[row["key"]])
        with open(d / "results.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS)
            w.writeheader()
            w.writerows(rows)
    return d


def test_compare_time_factor_prints_its_verdict_passing_or_failing(tmp_path):
    """One row 6.6x slower is named with its ratio whether the solver's median passes (its other
    rows unchanged) or fails; the verdict says which."""
    rows = read_rows(ROOT / "results" / "baseline.csv")
    timed = [r for r in rows if r["compute_s"]]
    per_solver = {}
    for r in timed:
        per_solver.setdefault(r["solver"], []).append(r)
    many = next(rs for rs in per_solver.values() if len(rs) >= 3)  # a median one row cannot move
    key = many[0]["key"]
    a = _run_with_cpu(tmp_path, "a")
    b = _run_with_cpu(tmp_path, "b", {key: 6.6})
    cmd = [sys.executable, "-m", "bench", "compare", str(a), str(b), "--time-factor"]
    ok = subprocess.run(cmd + ["2"], capture_output=True, text=True, cwd=ROOT)
    assert ok.returncode == 0, ok.stderr
    line = next(x for x in ok.stdout.splitlines() if x.startswith("times "))
    assert f"worst row {key} 6.60x" in line and line.endswith("pass: no solver's median grew by "
                                                               "more than 2x")
    # every row of one solver 6.6x slower: its median too, so the same command fails, and says so
    name = many[0]["solver"]
    b2 = _run_with_cpu(tmp_path, "b2", {r["key"]: 6.6 for r in per_solver[name]})
    bad = subprocess.run(cmd[:4] + [str(a), str(b2), "--time-factor", "2"],
                         capture_output=True, text=True, cwd=ROOT)
    line = next(x for x in bad.stdout.splitlines() if x.startswith("times "))
    assert bad.returncode == 1 and line.endswith("FAIL: 1 solver(s) slower than 2x")
    assert f"worst solver median {name} 6.60x" in line and f"worst row {name}|" in line
