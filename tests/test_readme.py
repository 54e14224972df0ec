"""The README tells the truth: its solver table is the registry's (and `trajbench list` and
docs/boundary_speeds.md say the same), it stays short, and docs/contributing.md's layout names
every module and config there is, and nothing that is not."""

from __future__ import annotations

import contextlib
import fnmatch
import io
import re
from types import SimpleNamespace

from bench import ROOT
from bench.cli.solve import cmd_list
from solvers import REGISTRY
from tests.solver_table import in_readme, table

README = (ROOT / "README.md").read_text()


def _readme_rows() -> dict[str, list[str]]:
    block = in_readme(README)
    assert block is not None, "README.md has lost its solver table markers"
    rows = {}
    for line in block.splitlines():
        m = re.match(r"^\| `([\w-]+)` \|(.*)\|$", line)
        if m:
            rows[m.group(1)] = [c.strip() for c in m.group(2).split("|")]
    return rows


def test_the_readme_solver_table_is_the_registrys():
    """Made from the registry: a new solver, or a changed Supports, fails here until
    `python tests/solver_table.py --write` is run."""
    assert in_readme(README) == table(), "run: python tests/solver_table.py --write"
    assert list(_readme_rows()) == list(REGISTRY)


def test_trajbench_list_says_what_the_table_says():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        cmd_list(SimpleNamespace())
    listed = {m.group(1): m.group(2).split("/") for m in
              re.finditer(r"^  ([\w-]+) +\[([^\]]+)\]", out.getvalue(), re.M)}
    for name, (_family, _, limits, objective, ends) in _readme_rows().items():
        caps = listed[name]
        assert ("boundary speeds" in caps) == (ends == "yes"), name
        assert ("J(kappa)" in caps) == objective.startswith("J(κ)"), name
        assert ("tf" in caps) == ("deadline" in objective), name
        for sym, cap in (("τ", "torque"), ("v", "velocity"), ("a", "acceleration"), ("j", "jerk")):
            assert (sym in limits.split(", ")) == (cap in caps), (name, cap)


def test_docs_boundary_speeds_agrees_with_the_registry():
    text = (ROOT / "docs" / "boundary_speeds.md").read_text()
    section = text.split("## Which solvers take it", 1)[1].split("\n## ", 1)[0]
    said = {}
    for names, yes in re.findall(r"^\| ([\w\-*, ]+) \| (yes|no) \|", section, re.M):
        for pattern in (n.strip() for n in names.split(",")):
            for name in fnmatch.filter(REGISTRY, pattern):
                said[name] = yes == "yes"
    assert said == {n: c.supports.boundary_speeds for n, c in REGISTRY.items()}


def test_the_readme_stays_short():
    assert len(README.splitlines()) < 200


def _layout_block() -> str:
    text = (ROOT / "docs" / "contributing.md").read_text()
    return text.split("## The layout", 1)[1].split("```", 2)[1]


def test_contributing_layout_names_every_module_and_config_and_only_those():
    block = _layout_block()
    named = set(re.findall(r"\b([\w]+\.(?:py|toml|csv))\b", block))
    have = {p.name for top in ("solvers", "robots", "paths", "bench") for p in
            (ROOT / top).rglob("*.py") if p.name != "__init__.py" and "__pycache__" not in p.parts}
    have |= {p.name for p in (ROOT / "bench" / "configs").glob("*.toml")}
    have |= {p.name for p in (ROOT / "examples").iterdir() if p.suffix in (".py", ".csv", ".toml")}
    assert not have - named, f"docs/contributing.md's layout misses {sorted(have - named)}"
    everything = {p.name for p in ROOT.rglob("*") if ".venv" not in p.parts}
    assert not named - everything, f"docs/contributing.md's layout names {sorted(named - everything)}"
