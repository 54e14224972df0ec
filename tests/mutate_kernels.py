"""Mutation testing of the numba kernels, which mutmut leaves alone (it skips decorated functions).

`mutants(source)` parses a module, finds the functions decorated with numba.njit and yields one-token
changes inside them: comparison flips, arithmetic swaps, constants, `and`/`or`, range bounds off by
one, `max`/`min`, a `break`/`continue` dropped.  Each mutant is the whole module's text with that one
change made at the node's position, so the rest is byte-identical.  `run_target` checks them against
the target's tests with the JIT on, as in production: each in one of MUTATE_CHILDREN copies of the
tracked files (mutants of one copy run one after the other), with its own NUMBA_CACHE_DIR seeded only
with the other modules' machine code, so a mutant never loads the original's compiled kernels.
"""

from __future__ import annotations

import ast
import io
import json
import os
import queue
import shutil
import subprocess
import sys
import tempfile
import time
import tokenize
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

CMP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq,
       ast.NotEq: ast.Eq}
ARITH = {ast.Add: "-", ast.Sub: "+", ast.Mult: "/", ast.Div: "*"}
TEXT = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}


@dataclass(frozen=True)
class Mutant:
    number: int  # 1, 2, ... in source order: the sample knob reads its last digit
    name: str  # function:line:col:what
    line: int
    old: str  # the mutated source line, before and after
    new: str
    text: str  # the whole module


def is_kernel(fn: ast.FunctionDef) -> bool:
    """Decorated with numba.njit / njit, called or not."""
    for d in fn.decorator_list:
        d = d.func if isinstance(d, ast.Call) else d
        name = d.attr if isinstance(d, ast.Attribute) else getattr(d, "id", "")
        if name == "njit":
            return True
    return False


class _Source:
    """Positions in a module's text: ast's (line, byte column) to string offsets, and its tokens."""

    def __init__(self, text: str):
        self.text = text
        self.lines = text.splitlines(keepends=True)
        self.starts = [0]
        for ln in self.lines:
            self.starts.append(self.starts[-1] + len(ln))
        self.tokens = [t for t in tokenize.generate_tokens(io.StringIO(text).readline)
                       if t.type == tokenize.OP or t.string in ("and", "or")]

    def offset(self, line: int, col: int, chars: bool = False) -> int:
        """The string offset of (line, col): col in UTF-8 bytes (ast) unless `chars` (tokenize)."""
        ln = self.lines[line - 1]
        return self.starts[line - 1] + (col if chars else len(ln.encode()[:col].decode()))

    def span(self, node: ast.AST) -> tuple[int, int]:
        return (self.offset(node.lineno, node.col_offset),
                self.offset(node.end_lineno, node.end_col_offset))

    def op_between(self, left: ast.AST, right: ast.AST, texts: set[str]) -> tuple[int, int] | None:
        """The span of the one operator token (or and/or) in `texts` between two nodes, so that
        parentheses, line continuations and comments between them are skipped."""
        lo, hi = self.span(left)[1], self.span(right)[0]
        found = []
        for t in self.tokens:
            a = self.offset(t.start[0], t.start[1], chars=True)
            if lo <= a < hi and t.string in texts:
                found.append((a, a + len(t.string)))
        return found[0] if len(found) == 1 else None



def _number(node: ast.Constant, literal: str) -> list[tuple[str, str]]:
    """A numeric literal's mutants: 0 <-> 1, 1e-x -> 1e-(x-1), otherwise n -> n + 1."""
    v = node.value
    if isinstance(v, bool):
        return [(str(not v), f"{v}to{not v}")]
    low = literal.lower()
    if "e-" in low:
        mant, exp = low.split("e-")
        new = f"{mant}e-{int(exp) - 1}"
    elif v == 0:
        new = "1" if isinstance(v, int) else "1.0"
    elif v == 1:
        new = "0" if isinstance(v, int) else "0.0"
    else:
        new = repr(v + 1)
    return [(new, f"{literal}to{new}")]


def _range_bounds(src: _Source, call: ast.Call) -> list[tuple[tuple[int, int], str, str]]:
    """One fewer iteration at either end: the stop moved towards the start, the start away from it."""
    args = call.args
    if not args or len(args) > 3 or any(isinstance(a, ast.Starred) for a in args):
        return []
    step = args[2] if len(args) == 3 else None
    down = isinstance(step, ast.UnaryOp) and isinstance(step.op, ast.USub)  # range(a, b, -1)
    inward = "+ 1" if down else "- 1"
    out = []
    stop = args[0] if len(args) == 1 else args[1]
    seg = ast.get_source_segment(src.text, stop)
    out.append((src.span(stop), f"({seg}) {inward}", "stop" + inward.replace(" ", "")))
    if len(args) >= 2:
        outward = "- 1" if down else "+ 1"
        seg = ast.get_source_segment(src.text, args[0])
        out.append((src.span(args[0]), f"({seg}) {outward}", "start" + outward.replace(" ", "")))
    return out


def _edits(src: _Source, node: ast.AST) -> list[tuple[tuple[int, int], str, str]]:
    """(span, replacement, what) for one node."""
    out = []
    if isinstance(node, ast.Compare):
        for left, op, right in zip([node.left, *node.comparators], node.ops, node.comparators,
                                   strict=False):
            sp = src.op_between(left, right, {TEXT[type(op)]}) if type(op) in CMP else None
            if sp:
                new = TEXT[CMP[type(op)]]
                out.append((sp, new, f"{TEXT[type(op)]}to{new}"))
    elif isinstance(node, (ast.BinOp, ast.AugAssign)) and type(node.op) in ARITH:
        left, right = (node.left, node.right) if isinstance(node, ast.BinOp) else (node.target,
                                                                                     node.value)
        sym = {"-": "+", "+": "-", "/": "*", "*": "/"}[ARITH[type(node.op)]]
        aug = isinstance(node, ast.AugAssign)
        sp = src.op_between(left, right, {sym + "=" if aug else sym})
        if sp:
            new = ARITH[type(node.op)] + ("=" if aug else "")
            out.append((sp, new, f"{sym}to{ARITH[type(node.op)]}"))
    elif isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
        sp = src.span(node)
        out += [(sp, new, what) for new, what in _number(node, src.text[sp[0]:sp[1]])]
    elif isinstance(node, ast.BoolOp):
        word, other = ("and", "or") if isinstance(node.op, ast.And) else ("or", "and")
        for left, right in zip(node.values, node.values[1:], strict=False):
            sp = src.op_between(left, right, {word})
            if sp:
                out.append((sp, other, f"{word}to{other}"))
    elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        if node.func.id in ("max", "min"):
            other = "min" if node.func.id == "max" else "max"
            out.append((src.span(node.func), other, f"{node.func.id}to{other}"))
        elif node.func.id == "range":
            out += _range_bounds(src, node)
    elif isinstance(node, (ast.Break, ast.Continue)):
        word = "break" if isinstance(node, ast.Break) else "continue"
        out.append((src.span(node), "pass", f"no-{word}"))
    return out


def mutants(text: str):
    """Every kernel mutant of a module's source text, in source order."""
    src = _Source(text)
    edits = []
    for fn in ast.walk(ast.parse(text)):
        if isinstance(fn, ast.FunctionDef) and is_kernel(fn):
            body = ast.Module(body=fn.body, type_ignores=[])  # not the decorator or the signature
            edits += [(fn.name, e) for n in ast.walk(body) for e in _edits(src, n)]
    edits.sort(key=lambda x: x[1][0])
    seen: set[str] = set()
    for i, (fname, ((a, b), new, what)) in enumerate(edits, 1):
        line = text.count("\n", 0, a) + 1
        start, end = src.starts[line - 1], text.find("\n", b)
        end = len(text) if end < 0 else end
        name = f"{fname}:{line}:{a - start}:{what}"
        name = name if name not in seen else f"{name}#{i}"
        seen.add(name)
        yield Mutant(i, name, line, text[start:end], text[start:a] + new + text[b:end],
                     text[:a] + new + text[b:])


def copy_tracked(root: Path, work: Path) -> None:
    """A copy of the tracked (and new, unignored) files of `root` at `work` (emptied first)."""
    if work.exists():
        shutil.rmtree(work)
    ls = ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"]
    files = subprocess.run(ls, cwd=root, capture_output=True, check=True, text=True).stdout.split("\0")
    for f in filter(None, files):
        src, dst = root / f, work / f
        if src.is_file():
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)


class Runner:
    """The selected tests of one target in copies of the repository, one copy per child."""

    def __init__(self, root: Path, work: Path, module: str, tests: list[str], nice: str,
                 children: int):
        self.module, self.tests, self.nice = module, tests, nice
        self.stem = Path(module).stem
        self.slots: queue.Queue = queue.Queue()
        self.copies = [work / f"copy{i}" for i in range(children)]
        for c in self.copies:
            copy_tracked(root, c)
            self.slots.put(c)
        self.original = (root / module).read_text()
        self.timeout = 600.0

    def pytest(self, copy: Path, cache: Path, timeout: float) -> tuple[str, float, str]:
        """(outcome, seconds, output tail): survived, killed, timeout or crashed (a signal)."""
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}  # the JIT on
        env.update(NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(copy))  # this copy's code wins
        cmd = ["nice", "-n", self.nice, sys.executable, "-m", "pytest", "-x", "-q",
               "-p", "no:cacheprovider", *self.tests]
        t0 = time.monotonic()
        p = subprocess.Popen(cmd, cwd=copy, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            out, _ = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, 9)  # the whole group: a hung kernel is a killed mutant
            out, _ = p.communicate()
            return "timeout", time.monotonic() - t0, out[-2000:]
        dt = time.monotonic() - t0
        if p.returncode == 0:
            return "survived", dt, out[-2000:]
        if p.returncode == 5:
            return "no tests", dt, out[-2000:]
        kind = "crashed" if p.returncode < 0 else "killed"
        if "numba.core.errors" in out or "TypingError" in out:
            kind = "typing"  # numba refused to compile the mutant: killed by the compiler
        return kind, dt, out[-2000:]

    def baseline(self) -> float:
        """The unmutated tests in every copy (each must pass), leaving each copy's base cache."""
        def one(copy):
            out, dt, tail = self.pytest(copy, copy.parent / f"{copy.name}-cache", 1800.0)
            if out != "survived":
                raise SystemExit(f"mutate: the unmutated tests fail in {copy}:\n{tail}")
            return dt
        with ThreadPoolExecutor(len(self.copies)) as ex:
            times = list(ex.map(one, self.copies))
        self.timeout = max(120.0, 3.0 * max(times))
        return max(times)

    def check(self, m: Mutant) -> dict:
        copy = self.slots.get()
        path = copy / self.module
        cache = Path(tempfile.mkdtemp(prefix=f"nb-{self.stem}-", dir=copy.parent))
        try:
            # the other modules' machine code, never this module's (its files start with the stem)
            shutil.copytree(copy.parent / f"{copy.name}-cache", cache, dirs_exist_ok=True,
                            ignore=lambda d, names: [n for n in names
                                                     if n.startswith(self.stem + ".")])
            for pyc in (path.parent / "__pycache__").glob(self.stem + ".*.pyc"):
                pyc.unlink()  # pyc stamps have a one-second resolution: never a stale one
            path.write_text(m.text)
            outcome, dt, tail = self.pytest(copy, cache, self.timeout)
        finally:
            path.write_text(self.original)
            for pyc in (path.parent / "__pycache__").glob(self.stem + ".*.pyc"):
                pyc.unlink()
            shutil.rmtree(cache, ignore_errors=True)
            self.slots.put(copy)
        failed = [ln.split(" - ")[0] for ln in tail.splitlines() if ln.startswith(("FAILED", "ERROR"))]
        return {"name": m.name, "number": m.number, "outcome": outcome, "seconds": round(dt, 1),
                "old": m.old, "new": m.new, "failed": failed}  # the test that killed it


def select(all_mutants: list[Mutant], sample: str, names_file: str) -> list[Mutant]:
    """The sample knob (last digits of the mutant number) or a file of names, else every mutant."""
    if names_file:
        names = set(Path(names_file).read_text().split())
        return [m for m in all_mutants if m.name in names]
    if sample:
        return [m for m in all_mutants if str(m.number)[-1] in sample]
    return all_mutants


def run_target(name: str, root: Path, work_dir: Path, module: str, tests: list[str], nice: str,
               children: int, sample: str = "", names_file: str = "", resume: bool = False) -> dict:
    work = work_dir / name
    every = list(mutants((root / module).read_text()))
    chosen = select(every, sample, names_file)
    log = work / "progress.jsonl"
    results = []
    if resume and log.exists():  # a stopped run's outcomes stand (the same source and tests)
        done = {r["name"]: r for r in map(json.loads, log.read_text().splitlines())}
        results = [done[m.name] for m in chosen if m.name in done]
        chosen = [m for m in chosen if m.name not in done]
    elif log.exists():
        log.unlink()
    runner = Runner(root, work, module, tests, nice, children)
    base = runner.baseline()
    print(f"{name}: {len(chosen)} of {len(every)} mutants to check ({len(results)} from the last "
          f"run); the unmutated tests take {base:.0f} s, timeout {runner.timeout:.0f} s", flush=True)
    with ThreadPoolExecutor(children) as ex:
        for r in ex.map(runner.check, chosen):
            results.append(r)
            print(f"  [{len(results)}/{len(chosen)}] {r['outcome']:8s} {r['seconds']:6.1f} s "
                  f"{r['name']}", flush=True)
            with open(log, "a") as f:
                f.write(json.dumps(r) + "\n")
    killed = [r for r in results if r["outcome"] in ("killed", "timeout", "crashed", "typing")]
    survived = [r for r in results if r["outcome"] == "survived"]
    counted = len(killed) + len(survived)
    return {"target": name, "module": module + " (numba kernels)", "mutants": len(every),
            "checked": len(results), "killed": len(killed),
            "by_outcome": {o: sum(r["outcome"] == o for r in results)
                           for o in sorted({r["outcome"] for r in results})},
            "survived": [r["name"] for r in survived],
            "survivors": [{k: r[k] for k in ("name", "old", "new")} for r in survived],
            "not_run": [r["name"] for r in results if r["outcome"] == "no tests"],
            "score": len(killed) / counted if counted else float("nan"), "work": str(work)}
