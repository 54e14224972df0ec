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
