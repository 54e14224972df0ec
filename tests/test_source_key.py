"""The reference key follows the arithmetic, on the project's real files (bench/judge/source_key.py).

A comment, a docstring, the formatting or the order of the imports must leave it alone, so the
shipped references survive a clean-up; a changed model, path, limit, referee rule or reference
solver must change it, so a stale reference is never used.  Each case edits a copy of the tree."""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import pytest

from bench.judge import source_key

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def tree(tmp_path):
    for pkg in ("bench", "solvers", "robots", "paths"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.json"))
    return tmp_path


def _edit(root: Path, rel: str, change) -> None:
    f = root / rel
    f.write_text(change(f.read_text()))


def _first_float(src: str) -> tuple[int, int, int]:
    """(line, start, end) of the first float literal inside a function or at module level."""
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Constant) and type(node.value) is float and node.end_lineno == node.lineno:
            return node.lineno, node.col_offset, node.end_col_offset
    raise AssertionError("no float literal")


def _nudge_float(src: str) -> str:
    line, a, b = _first_float(src)
    lines = src.splitlines(keepends=True)
    text = lines[line - 1]
    lines[line - 1] = text[:a] + repr(float(ast.literal_eval(text[a:b])) * 1.001 + 1e-3) + text[b:]
    return "".join(lines)


def _comment(src: str) -> str:
    return src.replace("\n\n", "\n\n# a comment that changes nothing\n", 1) + "\n# trailing remark\n"


def _docstring(src: str) -> str:
    tree = ast.parse(src)
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and ast.get_docstring(node):
            line = node.body[0].lineno
            lines = src.splitlines(keepends=True)
            lines[line - 1] = lines[line - 1].replace('"""', '"""Reworded. ', 1)
            return "".join(lines)
    raise AssertionError("no function docstring")


def _swap_imports(src: str) -> str:
    lines = src.splitlines(keepends=True)
    imports = [i for i, s in enumerate(lines) if s.startswith(("import ", "from ")) and "__future__" not in s
               and s.rstrip().endswith(tuple("abcdefghijklmnopqrstuvwxyz_0123456789"))]
    i, j = imports[0], imports[-1]
    assert i != j
    lines[i], lines[j] = lines[j], lines[i]
    return "".join(lines)


def _reformat(src: str) -> str:  # blank lines doubled between definitions, trailing spaces
    return src.replace("\n\n\ndef ", "\n\n\n\n\ndef ").replace("):\n", "):   \n", 3)


def _drop_first_import(src: str) -> str:
    lines = src.splitlines(keepends=True)
    i = next(i for i, s in enumerate(lines) if s.startswith("import ") and "__future__" not in s)
    return "".join(lines[:i] + ["import this_module_is_not_there\n"] + lines[i + 1:])


SAME = [
    ("solvers/socp/conic.py", _comment), ("robots/delta.py", _docstring),
    ("bench/judge/referee.py", _swap_imports), ("solvers/problem.py", _reformat),
    ("solvers/dp/core.py", _nudge_float),  # not a reference solver: its arithmetic is not in the key
    ("bench/store/table.py", _comment),
]
CHANGED = [
    ("robots/delta.py", _nudge_float), ("paths/fixtures.py", _nudge_float),
    ("solvers/socp/conic.py", _nudge_float), ("bench/judge/referee.py", _nudge_float),
    ("solvers/problem.py", _nudge_float), ("solvers/third_order/socp3_clarabel.py", _nudge_float),
    ("solvers/phase_plane/toppra.py", _drop_first_import),
]


@pytest.mark.parametrize("rel, change", SAME, ids=[f"{r}:{c.__name__}" for r, c in SAME])
def test_a_change_that_computes_the_same_keeps_the_key(tree, rel, change):
    before = source_key.code_version(tree)
    _edit(tree, rel, change)
    assert (tree / rel).read_text() != (ROOT / rel).read_text()  # the edit happened
    assert source_key.code_version(tree) == before


@pytest.mark.parametrize("rel, change", CHANGED, ids=[f"{r}:{c.__name__}" for r, c in CHANGED])
def test_a_change_to_the_arithmetic_changes_the_key(tree, rel, change):
    before = source_key.code_version(tree)
    _edit(tree, rel, change)
    assert source_key.code_version(tree) != before


def test_a_new_model_module_is_covered_without_an_edit(tree):
    before = source_key.code_version(tree)
    (tree / "robots" / "scara.py").write_text("LINK = 0.3\n")
    assert source_key.code_version(tree) != before


def test_the_reference_solvers_and_the_referee_are_followed():
    files = {f.relative_to(ROOT).as_posix() for f in source_key.reference_sources(ROOT)}
    for rel in ("solvers/socp/conic.py", "solvers/socp/interior.py", "solvers/interior_peaks.py",
                "bench/judge/referee.py", "solvers/problem.py", "solvers/third_order/rows.py",
                "robots/delta.py", "paths/fixtures.py"):
        assert rel in files, rel
    for rel in ("solvers/dp/core.py", "bench/store/table.py", "bench/report/common.py"):
        assert rel not in files, rel  # not what a reference is computed from
