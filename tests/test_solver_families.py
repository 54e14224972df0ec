"""solvers/ by family: the contract at the top, one subpackage per family, and no family reaching
into another's modules -- only through what that family's __init__ exports.  A class is named for
its registry name in CamelCase, so a reader finds `socp3-clarabel` as `Socp3Clarabel`."""

from __future__ import annotations

import ast
import pathlib

import pytest

from solvers import REGISTRY

ROOT = pathlib.Path(__file__).resolve().parents[1]
SOLVERS = ROOT / "solvers"
FAMILIES = sorted(p.name for p in SOLVERS.iterdir() if (p / "__init__.py").exists())


def _imports(path: pathlib.Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.append(node.module)
        elif isinstance(node, ast.Import):
            out.extend(a.name for a in node.names)
    return out


def test_the_families_are_there():
    assert {"dp", "socp", "phase_plane", "third_order"} <= set(FAMILIES)


@pytest.mark.parametrize("family", FAMILIES)
def test_a_family_uses_another_only_through_its_exports(family):
    for f in sorted((SOLVERS / family).rglob("*.py")):
        for mod in _imports(f):
            parts = mod.split(".")
            if parts[0] != "solvers" or len(parts) < 3:
                continue  # the contract (solvers.problem, ...) or a family's package itself
            assert parts[1] == family, \
                f"{f.relative_to(ROOT)} imports {mod}: use solvers.{parts[1]}'s exports"


def test_the_contract_imports_no_family():
    for f in sorted(SOLVERS.glob("*.py")):
        if f.name == "__init__.py":  # the registry imports every solver, by design
            continue
        for mod in _imports(f):
            parts = mod.split(".")
            assert not (parts[0] == "solvers" and len(parts) > 1 and parts[1] in FAMILIES), \
                f"{f.relative_to(ROOT)} imports the family module {mod}"


def _camel(name: str) -> str:
    return "".join(w[:1].upper() + w[1:] for w in name.split("-"))


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_a_class_is_named_for_its_registry_name(name):
    cls = REGISTRY[name]
    assert cls.__name__ == _camel(name), f"{name}: class {cls.__name__}, expected {_camel(name)}"
    family_dir = cls.__module__.split(".")[1]
    assert family_dir in FAMILIES, f"{name} lives in {cls.__module__}, outside a family"


def test_the_camel_rule_itself():  # the rule is what the docs say, not whatever the classes are
    assert _camel("socp3-clarabel") == "Socp3Clarabel"
    assert _camel("copp-topp3-lp") == "CoppTopp3Lp"
    assert _camel("idp") == "Idp"
