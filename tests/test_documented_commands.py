"""Every command the README and docs/ show runs as the text says, on a fresh copy of the checkout
(tests/doc_commands.py has the convention; docs/testing.md#documented-commands states it), and
every file, option and make target the docs name exists."""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import pytest

from bench.cli import parser
from tests.doc_commands import DOCS, KINDS, ROOT, SHELLS, all_blocks, blocks, fresh_checkout, run

BLOCKS = all_blocks()
_CODE = re.compile(r"`([^`\n]+)`")
_LINK = re.compile(r"\]\(([^)\s]+)\)")
_OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
# programs other than trajbench whose options a doc may quote (pip, uv, pytest, scripts of tests/)
FOREIGN = ("pip", "uv", "pytest", "python", ".venv/bin/", "PYTHONPATH", "mutmut", "git", "dask",
           "ruff", "srun", "sbatch", "tests/", "examples/")


def _subparsers() -> dict[str, set[str]]:
    p = parser()
    sub = next(a for a in p._actions if a.choices and isinstance(a.choices, dict))
    return {name: {o for a in sp._actions for o in a.option_strings}
            for name, sp in sub.choices.items()}


SUB = _subparsers()
ALL_OPTIONS = set().union(*SUB.values())


def _make_targets() -> set[str]:
    text = (ROOT / "Makefile").read_text()
    var = dict(re.findall(r"^(\w+)\s*:?=\s*(\S+)", text, re.M))
    out = set()
    for t in re.findall(r"^([^\s#=:][^=:]*?):(?!=)", text, re.M):
        for _ in range(3):
            t = re.sub(r"\$\((\w+)\)", lambda m: var.get(m.group(1), m.group(0)), t)
        out.update(t.split())
    return out


MAKE = _make_targets()


def _problems_in(text: str) -> list[str]:
    """What a command or inline code names that does not exist: an option trajbench (or that
    subcommand) lacks, a make target the Makefile lacks."""
    text = text.lstrip("$ ").strip()
    words = text.replace("[", " ").replace("]", " ").replace("|", " | ").split()
    if not words:
        return []
    if words[0] in ("trajbench", ".venv/bin/trajbench") or words[:3] == ["python", "-m", "bench"]:
        rest = words[3:] if words[0] == "python" else words[1:]
        sub = next((w for w in rest if not w.startswith("-")), None)
        if sub not in SUB:
            return [f"no subcommand {sub!r}"] if sub and not rest[0].startswith("-") else []
        upto = rest.index("|") if "|" in rest else len(rest)
        return [f"`trajbench {sub}` has no option {o}" for w in rest[:upto]
                for o in _OPTION.findall(w.split("=")[0]) if o not in SUB[sub]]
    if words[0] == "make":
        targets = []
        for t in words[1:]:
            if t[0] in "<>|;&" or t[0].isdigit():  # a redirection or a pipe ends the targets
                break
            if "=" not in t and not t.startswith("-"):
                targets.append(t)
        return [f"the Makefile has no target {t!r}" for t in targets if t not in MAKE]
    if any(words[0].startswith(f) for f in FOREIGN):
        return []
    return [f"no trajbench option {o}" for o in _OPTION.findall(text) if o not in ALL_OPTIONS]


# outputs a run writes, names inside an output folder (X/meta.json), what `make` creates (.venv/),
# another project's files (copp's tests/*.rs): not files of the checkout
_OUTPUT = re.compile(r"^(results|reports)/(?!baseline\.csv$|robustness_baseline\.csv$)|<|\*|\.\.\.|…"
                     r"|^\.venv/|^[A-Z]+/|^-|^n/a$|\.rs$")
TOP = {p.name for p in ROOT.iterdir()} | {"examples"}
_PATHLIKE = re.compile(r"^[\w.-]+(/[\w.-]+)+/?$|^[\w-]+\.(md|toml|py|csv|png|lock|json)$")


def _named_files(doc: Path, text: str) -> list[tuple[str, Path]]:
    """(as written, where it should be) for every repository path a doc names in inline code or a
    relative link."""
    out = []
    for m in _CODE.finditer(text):
        for w in m.group(1).split():
            w = w.strip(",;:()")
            if ("/" in w and _PATHLIKE.match(w) and not _OUTPUT.search(w) and "=" not in w
                    and w.split("/")[0] in TOP):
                out.append((w, ROOT / w))
    for m in _LINK.finditer(text):
        target = m.group(1).split("#")[0]
        if target and not re.match(r"^[a-z]+:", target):
            out.append((m.group(1), (doc.parent / target)))
    return out


def _anchors(doc: Path) -> set[str]:
    """GitHub's heading ids: lower case, punctuation dropped, spaces as hyphens."""
    out = set()
    for line in doc.read_text().splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            out.add(re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", title)))
    return out


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d.name)
def test_every_shell_block_says_how_it_is_tested(doc):
    """A shell block is runnable, long, norun or a synopsis; a plain block showing a command must
    be a shell block, so no command escapes the test."""
    bad = []
    for b in blocks(doc):
        if b.lang in SHELLS and b.kind is None:
            bad.append(f"{doc.name}:{b.line}: ```{b.lang} without one of {', '.join(KINDS)}")
    command = re.compile(r"^\s*(\$ )?(\.venv/bin/)?(trajbench|make|python -m bench) ")
    fence = plain = False
    for n, line in enumerate(doc.read_text().splitlines(), 1):
        if line.lstrip().startswith("```"):
            fence = not fence
            plain = fence and not line.strip()[3:].split()
        elif (plain or not fence and line.startswith("    ")) and command.match(line):
            bad.append(f"{doc.name}:{n}: a command outside a ```sh block")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d.name)
def test_named_options_and_make_targets_exist(doc):
    text = doc.read_text()
    bad = [f"{c.where()}: {p}" for b in blocks(doc) for c in b.commands for p in _problems_in(c.text)]
    inline = re.sub(r"^\s*```.*?^\s*```", "", text, flags=re.M | re.S)
    for m in _CODE.finditer(inline):
        line = text[:text.find(m.group(0))].count("\n") + 1
        bad += [f"{doc.name}:{line}: {p}" for p in _problems_in(m.group(1))]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d.name)
def test_named_files_and_anchors_exist(doc):
    text = doc.read_text()
    bad = []
    for written, where in _named_files(doc, text):
        if not where.exists():
            bad.append(f"{doc.name}: {written} does not exist")
        elif "#" in written and where.suffix == ".md":
            anchor = written.split("#", 1)[1]
            if anchor not in _anchors(where):
                bad.append(f"{doc.name}: {written}: {where.name} has no heading #{anchor}")
    for m in re.finditer(r"\]\(#([\w-]+)\)", text):
        if m.group(1) not in _anchors(doc):
            bad.append(f"{doc.name}: #{m.group(1)}: no such heading")
    assert not bad, "\n".join(bad)


def _docs_with(kind: str) -> list[Path]:
    return [d for d in DOCS if any(b.kind == kind for b in blocks(d))]


def _run_blocks(doc: Path, kind: str, tmp_path: Path, timeout: float) -> None:
    """The doc's blocks of that kind, in order, on one fresh copy: each command's exit status the
    one its comment states (0 unless `(exit N)`), and no traceback."""
    root = fresh_checkout(tmp_path)
    for b in blocks(doc):
        if b.kind != kind:
            continue
        for c in b.commands:
            p = run(c, root, timeout)
            said = f"{c.where()}: {c.text}\n--- stdout\n{p.stdout[-3000:]}\n--- stderr\n{p.stderr[-3000:]}"
            assert p.returncode == c.exit_code, f"exit {p.returncode}, documented {c.exit_code}: {said}"
            assert "Traceback" not in p.stderr, said
            if c.exit_code == 2:  # bad input: one line naming what is wrong
                lines = [x for x in p.stderr.splitlines() if x.startswith("trajbench: error:")]
                assert len(lines) == 1, said


@pytest.mark.slow  # minutes per doc: every command on a fresh checkout
@pytest.mark.parametrize("doc", _docs_with("runnable"), ids=lambda d: d.name)
def test_runnable_commands_run_as_documented(doc, tmp_path):
    _run_blocks(doc, "runnable", tmp_path, timeout=900)


# The long blocks are the full runs whose times the docs state (the whole robustness suite, the
# 200-path criterion study, ...): an hour and more together, past what CI gives a run.  Their options,
# files and make targets are checked above like every block's; `make test-docs-long` runs them.
@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("TRAJBENCH_LONG_DOCS") != "1",
                    reason="the docs' long runs: `make test-docs-long` (TRAJBENCH_LONG_DOCS=1) runs them")
@pytest.mark.parametrize("doc", _docs_with("long"), ids=lambda d: d.name)
def test_long_commands_run_as_documented(doc, tmp_path):
    _run_blocks(doc, "long", tmp_path, timeout=3 * 3600)


def test_the_parser_of_this_test_reads_the_convention(tmp_path):
    """The parser finds commands, continuations, `(exit N)` and kinds as docs/testing.md says."""
    md = tmp_path / "x.md"
    md.write_text("```sh runnable\ntrajbench list   # all (exit 3)\ntrajbench solve \\\n"
                  "  --fixture arch   # one\n```\n```sh long\nmake bench\n```\n```sh\nls\n```\n")
    got = [(b.kind, [(c.line, c.text, c.exit_code) for c in b.commands]) for b in blocks(md)]
    assert got == [("runnable", [(2, "trajbench list", 3), (3, "trajbench solve --fixture arch", 0)]),
                   ("long", [(7, "make bench", 0)]), (None, [(10, "ls", 0)])]
    assert _problems_in("trajbench solve --fixture x --no-such") == [
        "`trajbench solve` has no option --no-such"]
    assert _problems_in("make bench no-target") == ["the Makefile has no target 'no-target'"]
    assert shlex.split("a 'b c'") == ["a", "b c"]
