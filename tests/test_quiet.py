"""Quiet where nothing happens, loud where something does: the references in one line, a solver
library's own warnings in its row, compare's verdict on times either way."""

from __future__ import annotations

from bench.sweep.config import load_config
from bench.sweep.runner import references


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
    import os
    import warnings

    from bench.judge import row as row_mod
    from bench.sweep.runner import make_problem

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
