"""What a reference optimum's numbers depend on, as one digest that changes when they can change.

A reference is recomputed whenever its key changes, so the key must follow the arithmetic and
nothing else: a comment, a docstring, the formatting or the order of the imports leaves it alone,
while a changed model, path, limit, referee rule or reference solver changes it.

It hashes each module's syntax tree, not its bytes: comments and formatting are not in the tree,
docstrings are removed from it, and the module's import statements are reduced to a sorted set of
(module, name, alias) triples, so reordering them changes nothing and adding or dropping one
does.  The modules are found, not listed: every model and path module (a fixture may use any of
them), plus the reference code and the modules it imports from solvers/, robots/, paths/ and
bench/judge/, transitively.  The versions of the reference backends (Clarabel, toppra, casadi,
copp-py) enter too: their arithmetic is part of the reference.
"""

from __future__ import annotations

import ast
import hashlib
from functools import lru_cache
from importlib import metadata
from pathlib import Path

# the modules whose code computes a reference (bench/judge/optimum.py's solvers, the referee that
# certifies them, and the row they go through)
ROOTS = ("bench.judge.optimum", "bench.judge.row", "bench.judge.referee", "bench.judge.third",
         "solvers.socp.clarabel", "solvers.socp.casadi", "solvers.phase_plane.toppra",
         "solvers.phase_plane.ra_certified",
         "solvers.third_order.socp3_clarabel", "solvers.third_order.copp3")
# only these packages' modules are followed: what the numbers are made of, not how they are stored
FOLLOWED = ("solvers", "robots", "paths", "bench.judge")
ALWAYS = ("robots/*.py", "paths/*.py")
# the registry is hashed but not followed: it imports every solver, and the reference uses only
# those named in ROOTS
NOT_FOLLOWED = ("solvers",)
BACKENDS = ("clarabel", "toppra", "casadi", "copp-py")


def _docstring_free(tree: ast.AST) -> None:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]


def _imports(node: ast.stmt) -> list[tuple[str, str, str]]:
    if isinstance(node, ast.Import):
        return [(a.name, "", a.asname or "") for a in node.names]
    return [("." * node.level + (node.module or ""), a.name, a.asname or "") for a in node.names]


def module_digest(source: str) -> str:
    """The digest of one module's code: its tree without docstrings, its imports as a set."""
    tree = ast.parse(source)
    _docstring_free(tree)
    imports = sorted({t for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))
                      for t in _imports(n)})
    tree.body = [n for n in tree.body if not isinstance(n, (ast.Import, ast.ImportFrom))]
    return hashlib.sha1((repr(imports) + ast.dump(tree)).encode()).hexdigest()


def _module_file(root: Path, module: str) -> Path | None:
    base = root.joinpath(*module.split("."))
    for f in (base.with_suffix(".py"), base / "__init__.py"):
        if f.is_file():
            return f
    return None


@lru_cache(maxsize=1024)
def _project_imports(source: str, module: str) -> frozenset[str]:
    """Every project module `source` imports, at any depth of its body (a lazy import counts)."""
    out = set()
    package = module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1]
                                + ([base] if base else []))
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)  # `from pkg import module`
    return frozenset(m for m in out if m.startswith(FOLLOWED))


def reference_sources(root: Path) -> list[Path]:
    """The files a reference depends on, found from ROOTS by their imports, plus ALWAYS."""
    seen: dict[str, Path] = {}
    todo = list(ROOTS)
    while todo:
        m = todo.pop()
        f = _module_file(root, m)
        if m in seen or f is None:
            continue
        seen[m] = f
        for parent in range(1, m.count(".") + 1):  # a package's __init__ runs before its module
            todo.append(m.rsplit(".", parent)[0])
        if m not in NOT_FOLLOWED:
            todo.extend(_project_imports(_read(f)[1], m))
    files = set(seen.values()) | {f for p in ALWAYS for f in root.glob(p)}
    return sorted(files, key=lambda f: f.relative_to(root).as_posix())


@lru_cache(maxsize=1024)
def _file_digest(path: Path, mtime_ns: int, size: int) -> tuple[str, str]:
    """(digest, source) of a file, parsed once per version of it (a sweep asks per row)."""
    src = path.read_text()
    return module_digest(src), src


def _read(f: Path) -> tuple[str, str]:
    st = f.stat()
    return _file_digest(f, st.st_mtime_ns, st.st_size)


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "absent"


def code_version(root: Path) -> str:
    h = hashlib.sha1()
    for f in reference_sources(root):
        h.update(f.relative_to(root).as_posix().encode() + _read(f)[0].encode())
    h.update(repr([(d, _version(d)) for d in BACKENDS]).encode())
    return h.hexdigest()[:12]
