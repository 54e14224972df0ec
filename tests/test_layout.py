"""The house rules a reader relies on: imports run one way (bench -> solvers -> paths -> robots),
modules and functions stay small, a missing backend disables only its own solver, a solver is one
file plus one registry line, and provenance and plot styles cover whatever is installed."""

import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from backends import MISSING

from bench.cli import main
from bench.report.common import solver_styles
from bench.store import provenance
from solvers import REGISTRY

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ["bench", "solvers", "paths", "robots"]  # each may import only the ones after it
MAX_FILE_LINES, MAX_FUNCTION_LINES = 400, 80


def _sources(package: str):
    return sorted((ROOT / package).rglob("*.py"))


def _imported(tree: ast.AST) -> set[str]:
    """Top-level package names a module imports, wherever the import stands (inside functions too)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("package", LAYERS[1:])
def test_imports_run_one_way(package):
    above = set(LAYERS[: LAYERS.index(package)])
    bad = {f.relative_to(ROOT).as_posix(): sorted(_imported(ast.parse(f.read_text())) & above)
           for f in _sources(package)}
    assert not {f: b for f, b in bad.items() if b}, f"{package} imports a layer above it"


def test_the_import_walk_sees_an_upward_import():  # the check above could not fail without this
    tree = ast.parse("def f():\n    from bench.judge import referee\n")
    assert "bench" in _imported(tree)


def test_modules_and_functions_stay_small():
    long_files, long_functions = [], []
    for package in LAYERS:
        for f in _sources(package):
            text = f.read_text()
            if len(text.splitlines()) > MAX_FILE_LINES:
                long_files.append(f.relative_to(ROOT).as_posix())
            for node in ast.walk(ast.parse(text)):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    n = node.end_lineno - node.lineno + 1
                    if n > MAX_FUNCTION_LINES:
                        long_functions.append(f"{f.relative_to(ROOT)}:{node.name} ({n} lines)")
    assert not long_files and not long_functions


HIDE = """
import sys
for name in {hidden!r}:
    sys.modules[name] = None  # an import of it now fails, as on a machine without the package
from bench.cli import main
sys.exit(main({argv!r}))
"""


def _run_hidden(hidden: list[str], argv: list[str]):
    return subprocess.run([sys.executable, "-c", HIDE.format(hidden=hidden, argv=argv)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("package,solver", [("casadi", "socp-casadi"), ("copp_py", "copp-ra")])
def test_a_hidden_backend_disables_only_its_own_solver(package, solver):
    listing = _run_hidden([package], ["list"])
    assert listing.returncode == 0, listing.stderr
    # what this machine lacks already (an optional backend not installed) is flagged anyway
    flagged = [line for line in listing.stdout.splitlines()
               if "UNAVAILABLE" in line and line.split("UNAVAILABLE: ")[1].split()[0] not in MISSING]
    assert flagged and all(package in line for line in flagged)
    assert len(flagged) == sum(package in c.backends for c in REGISTRY.values())
    res = _run_hidden([package], ["solve", "--fixture", "arch", "--solver", solver, "--grid", "40",
                                  "--json"])
    row = json.loads(res.stdout)
    assert res.returncode == 0 and row["status"] == "unsupported" and package in row["message"]
    other = _run_hidden([package], ["solve", "--fixture", "arch", "--solver", "toppra", "--grid",
                                    "40", "--json"])
    assert json.loads(other.stdout)["status"] == "optimal"


def test_a_solver_is_one_file_and_one_registry_line(tmp_path, monkeypatch, capsys):
    # the toy: constant path speed at 90 % of the tightest velocity limit, which the referee must
    # then judge like any other answer (torque limits on the DELTA are far from binding there)
    (tmp_path / "toy_solver.py").write_text(textwrap.dedent('''
        import numpy as np
        from solvers.base import Solver, Supports
        from solvers.problem import Solution

        class Toy(Solver):
            name = "toy"
            family = "toy"
            supports = Supports(mixed_cost=False)
            params = {"grid": 50}

            def _solve(self, problem, dyn, grid):
                sd = np.full(len(dyn.s), 0.9 * problem.speed_limit(dyn).min())
                sd[0] = sd[-1] = 0.0
                return Solution(self.name, "optimal", s=dyn.s, sd=sd)
        '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    from toy_solver import Toy

    monkeypatch.setitem(REGISTRY, "toy", Toy)  # the one registry line
    assert main(["solve", "--fixture", "line", "--solver", "toy", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["solver"] == "toy" and row["cost"] > 0 and row["max_velocity_ratio"] <= 0.9 + 1e-9
    assert "toy" in solver_styles([*REGISTRY, "toy"])


def test_styles_differ_for_any_number_of_solvers():
    for n in (3, 11, 12, 40):
        names = [f"s{i}" for i in range(n)]
        styles = solver_styles(names)
        pairs = {(tuple(s["color"]), s["marker"]) for s in styles.values()}
        assert len(styles) == n and len(pairs) == n and all(s["color"] is not None for s in styles.values())


def test_provenance_names_every_locked_package():
    locked = provenance.locked_packages()
    assert {"numpy", "pin", "example-robot-data", "copp-py"} <= set(locked)
    v = provenance.versions()
    assert len(locked) == len(set(locked))
    # each installed locked distribution is at a version the lock pins (a universal lock pins
    # some packages once per Python version)
    pins: dict[str, set] = {}
    for line in provenance.LOCK.read_text().splitlines():
        if "==" in line and not line.startswith((" ", "#")):
            name, version = line.split(" ")[0].split("==")
            pins.setdefault(name, set()).add(version)
    assert all(v[p] in pins[p] for p in locked if v[p] is not None)
    assert v["numpy"] is not None and v["pin"] is not None


# -- the import graph and the call shapes ---------------------------------------------------------
# A module's name from its file, and the project modules it imports (at any depth: an import inside
# a function is still an edge, so a cycle cannot hide behind one).
def _module_name(f: Path) -> str:
    rel = f.relative_to(ROOT).with_suffix("")
    return ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)


MODULES = {_module_name(f): f for pkg in LAYERS for f in _sources(pkg)}


def _edges(name: str, f: Path, top_level_only: bool = False) -> set[str]:
    tree = ast.parse(f.read_text())
    package = name if f.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in (tree.body if top_level_only else ast.walk(tree)):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            found |= {base} | {f"{base}.{a.name}" for a in node.names}
    out = set()
    for m in found:
        while m and m not in MODULES:
            m = m.rpartition(".")[0]
        if m and m != name:
            out.add(m)
    return out


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    found, state, stack = [], {}, []

    def visit(u):
        state[u] = "open"
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == "open":
                found.append(stack[stack.index(v):] + [v])
            elif v not in state:
                visit(v)
        stack.pop()
        state[u] = "done"

    for u in sorted(graph):
        if u not in state:
            visit(u)
    return found


@pytest.mark.parametrize("package", LAYERS)
def test_no_import_cycle_inside_a_package(package):
    graph = {m: {d for d in _edges(m, f) if d.split(".")[0] == package}
             for m, f in MODULES.items() if m.split(".")[0] == package}
    assert not _cycles(graph), " ; ".join(" -> ".join(c) for c in _cycles(graph))


def test_the_cycle_search_finds_one():  # the check above could not fail without this
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == [["a", "b", "c", "a"]]
    assert not _cycles({"a": {"b"}, "b": set()})


LAZY_WORDS = ("lazily", "lazy", "on first use", "start-up", "startup")


def _function_imports(f: Path):
    """The project imports that stand inside a function: (line, end line) each."""
    for fn in ast.walk(ast.parse(f.read_text())):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    mod = node.module
                elif isinstance(node, ast.Import):
                    mod = node.names[0].name
                else:
                    continue
                if mod.split(".")[0] in LAYERS:
                    yield node.lineno, node.end_lineno


def test_an_import_inside_a_function_says_why():
    """An import of the project's own module inside a function is a deliberate lazy load (a heavy
    import the command line or a child must not pay up front), never a cycle in disguise (the test
    above): the line, or one of the two above its block of imports, says so."""
    unexplained = []
    for f in MODULES.values():
        lines = f.read_text().splitlines()
        for start, end in sorted(set(_function_imports(f))):
            first = start - 1  # a block of imports under one comment: the comment above the block
            while first > 0 and lines[first - 1].lstrip().startswith(("from ", "import ")):
                first -= 1
            near = " ".join(lines[max(0, first - 2):end]).lower()
            if not any(w in near for w in LAZY_WORDS):
                unexplained.append(f"{f.relative_to(ROOT)}:{start}")
    assert not unexplained, "function-level imports without a reason: " + ", ".join(unexplained)


# Past six parameters a call is read by its names: at most MAX_POSITIONAL may be positional (the
# problem, its dynamics and the like, which every caller passes the same way).  numba kernels are
# the exception: nopython mode compiles positional parameters only, and each has one Python
# caller (solvers/dp/core.py's bellman, idp's reach), which passes them by name.
MAX_PARAMS, MAX_POSITIONAL = 6, 4


def _too_positional(f: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(f.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if any("njit" in ast.unparse(d) or "numba" in ast.unparse(d) for d in node.decorator_list):
                continue
            a = node.args
            pos = [x for x in a.posonlyargs + a.args if x.arg not in ("self", "cls")]
            if len(pos) + len(a.kwonlyargs) > MAX_PARAMS and len(pos) > MAX_POSITIONAL:
                out.append(f"{f.relative_to(ROOT)}:{node.lineno} {node.name}")
    return out


def test_many_parameters_are_taken_by_keyword():
    bad = [x for f in MODULES.values() for x in _too_positional(f)]
    assert not bad, "more than 6 parameters, passed by position: " + ", ".join(bad)


def test_the_dataclasses_of_the_contract_take_keywords():
    from solvers.problem import LimitRows, Problem

    for cls in (Problem, LimitRows):
        with pytest.raises(TypeError):
            cls(*([None] * 8))
